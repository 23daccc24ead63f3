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


# ---------------------------------------------------------------- bit casts
from llvmlite import ir as _ir  # noqa: E402
from numba.core import types as _types  # noqa: E402
from numba.extending import intrinsic as _intrinsic  # noqa: E402


@_intrinsic
def float_bits(typingctx, x):
    """The IEEE 754 bits of the float64 ``x`` as an int64 (a bit cast: no arithmetic).  For
    non-negative floats their order is the integers' order, so a minimum of them can be an integer
    reduction, which LLVM vectorizes without reordering any float operation."""
    if not isinstance(x, _types.Float):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(context.cast(builder, args[0], sig.args[0], _types.float64), _ir.IntType(64))
    return _types.int64(x), codegen


@_intrinsic
def bits_float(typingctx, b):
    """The float64 whose IEEE 754 bits are the int64 ``b`` (the inverse of :func:`float_bits`)."""
    if not isinstance(b, _types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(context.cast(builder, args[0], sig.args[0], _types.int64), _ir.DoubleType())
    return _types.float64(b), codegen


@_intrinsic
def trailing_zeros(typingctx, w):
    """The index of the lowest set bit of the uint64 ``w`` (``w`` != 0; LLVM's ``cttz``)."""
    if not isinstance(w, _types.Integer):
        return None

    def codegen(context, builder, sig, args):
        v = context.cast(builder, args[0], sig.args[0], _types.uint64)
        return builder.cttz(v, _ir.Constant(_ir.IntType(1), 0))
    return _types.uint64(w), codegen
