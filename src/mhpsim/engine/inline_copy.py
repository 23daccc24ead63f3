"""Numba's IR inliner without its quadratic copy, for mhpsim's kernels (compile time only).

The engine's kernels inline their helpers at the IR level (``@njit(inline="always")``), so the trial
loop is one function (docs/performance.md "Calls").  Numba's inliner
(``numba.core.inline_closurecall.InlineWorker.inline_ir``) first copies the callee's IR, and it
copies it block by block, each block with a ``copy.deepcopy`` of its own; every block refers to the
function's variable scope, which holds every variable of the function, so each block's copy copies
the whole scope again: the work grows as blocks x variables.  For the Boolean control step (about
two thousand blocks once its own helpers are inlined) that copy was 16-18 s of the 77 s that
compiling :func:`mhpsim.engine.kernels.run_boolean` took on this project's 2-core machine, and as
much again in :data:`mhpsim.engine.kernels.boolean_control` (docs/performance.md "Compile time").

:func:`install` makes the blocks of one copy share one copy of their scope (as the blocks of the IR
being copied share one scope), and changes nothing else: each block is still a deep copy of its own,
the copied IR is the same IR, and the inliner then moves every block to the caller's scope and
renames every variable into it, as before.  So the compiled code is the same: the tests' trials are
bit-identical with and without it (``tests/test_inline_copy.py`` compiles a kernel both ways).  It
applies only to callees defined in the ``mhpsim`` package; where Numba's inliner is not as expected
(another Numba version) it changes nothing.  ``MHPSIM_NUMBA_INLINE_COPY=0`` turns it off
(:func:`_wanted`).
"""
from __future__ import annotations

import contextlib
import copy as _copy
import os
import sys
import threading

_STATE = threading.local()
_installed = False
_enabled = True
#: blocks copied with a shared scope copy so far in this process (for the tests)
shared_copies = 0


class _ScopeSharingCopy:
    """Stands in for the ``copy`` module inside Numba's inliner: during :func:`_inline_ir` for an
    mhpsim callee, ``deepcopy(block)`` copies the block with its scope's copy made once per scope;
    every other use is ``copy``'s own."""

    def __init__(self, block_type):
        self._block = block_type

    def __getattr__(self, name):
        return getattr(_copy, name)

    def deepcopy(self, x, memo=None):
        global shared_copies
        scopes = getattr(_STATE, "scopes", None)
        if memo is None and scopes is not None and isinstance(x, self._block):
            shared_copies += 1
            scope = x.scope
            kept = scopes.get(id(scope))
            if kept is None:
                kept = (scope, _copy.deepcopy(scope))      # the original kept alive with its copy
                scopes[id(scope)] = kept
            return _copy.deepcopy(x, {id(scope): kept[1]})
        return _copy.deepcopy(x, memo)


def _from_mhpsim(callee_ir) -> bool:
    modname = getattr(getattr(callee_ir, "func_id", None), "modname", "") or ""
    return modname == "mhpsim" or modname.startswith("mhpsim.")


def _wanted(value: str) -> bool:
    """``MHPSIM_NUMBA_INLINE_COPY``: 0/false/no/off switch the shared copy off; empty, 1/true/yes/on
    leave it on; any other value leaves it on and says so on stderr (the compiled code is the same
    either way: only the compile time differs)."""
    v = value.strip().lower()
    if v in ("0", "false", "no", "off"):
        return False
    if v not in ("", "1", "true", "yes", "on"):
        print(f"mhpsim: MHPSIM_NUMBA_INLINE_COPY must be 0 or 1, got {value!r}; leaving it on", file=sys.stderr)
    return True


def install() -> bool:
    """Install the scope-sharing copy into Numba's inliner (once); returns whether it is active."""
    global _installed
    if _installed:
        return True
    if not _wanted(os.environ.get("MHPSIM_NUMBA_INLINE_COPY", "")):
        return False
    try:
        from numba.core import inline_closurecall as ic
        from numba.core import ir
        original = ic.InlineWorker.inline_ir
        if ic.copy is not _copy or not callable(original):
            return False
    except (ImportError, AttributeError):
        return False

    def _inline_ir(self, caller_ir, block, i, callee_ir, *args, **kwargs):
        if not (_enabled and _from_mhpsim(callee_ir)):
            return original(self, caller_ir, block, i, callee_ir, *args, **kwargs)
        before = getattr(_STATE, "scopes", None)
        _STATE.scopes = {}
        try:
            return original(self, caller_ir, block, i, callee_ir, *args, **kwargs)
        finally:
            _STATE.scopes = before

    _inline_ir.__wrapped__ = original
    ic.InlineWorker.inline_ir = _inline_ir
    ic.copy = _ScopeSharingCopy(ir.Block)
    _installed = True
    return True


def active() -> bool:
    """Whether :func:`install` has taken effect in this process (and is not switched off)."""
    return _installed and _enabled


@contextlib.contextmanager
def disabled():
    """Numba's own copy inside the ``with`` block (for the test that both give the same compiled code)."""
    global _enabled
    before, _enabled = _enabled, False
    try:
        yield
    finally:
        _enabled = before
