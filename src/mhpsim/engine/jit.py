"""The engine's ``njit``: Numba's, without the wrappers a kernel is never called through.

Numba compiles, beside each function's machine code, a wrapper that C code can call (``cfunc``)
and one that Python can call (unboxing every array of every namedtuple argument); for the
engine's kernels, whose arguments are namedtuples of up to 60 arrays, the two wrappers were about
a third of a kernel's compile time (docs/performance.md "A first run's compile time").  No kernel is called
from C, so ``no_cfunc_wrapper`` is always set; ``internal=True`` marks a function that only
compiled code calls (it then has no Python wrapper either and cannot be called from Python).
Neither changes the machine code of the function itself.
"""
from __future__ import annotations

import numba


def njit(*args, internal: bool = False, **options):
    """``numba.njit(*args, no_cfunc_wrapper=True, **options)``, and ``no_cpython_wrapper=True``
    with ``internal``."""
    options.setdefault("no_cfunc_wrapper", True)
    if internal:
        options["no_cpython_wrapper"] = True
    return numba.njit(*args, **options)
