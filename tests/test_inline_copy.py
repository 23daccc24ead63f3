"""engine.inline_copy: Numba's inliner with one copy of the scope per copied IR compiles mhpsim's
kernels to the same machine code as Numba's own copy, and it is in use."""
import re

import numpy as np
from numba import njit

from mhpsim import controllers
from mhpsim.engine import inline_copy, kernels
from mhpsim.engine.plan import Plan
from mhpsim.model.params import Params
from mhpsim.model.robot import parse_shape_text

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")


def _canonical(llvm: str) -> str:
    """LLVM IR text without what differs from one compile to the next of the same code: the
    dispatcher's serial number in the mangled names, the block labels (numbered by a counter that
    runs across compiles; renumbered here by first appearance) and the spaces that align comments."""
    llvm = re.sub(r"B\d+v\d+", "B_v_", llvm)
    labels: dict = {}
    llvm = re.sub(r"\bB\d+\b", lambda m: labels.setdefault(m.group(0), f"L{len(labels)}"), llvm)
    return re.sub(r" +", " ", llvm)


def _llvm(fn, *args):
    """A fresh (uncached) compile of kernel ``fn``'s Python function: its LLVM IR and its result."""
    d = njit(_nrt=False)(fn.py_func)
    out = d(*args)
    return _canonical(d.inspect_llvm(d.signatures[0])), out


def test_kernels_compile_to_the_same_code_with_numbas_own_copy():
    assert inline_copy.active()
    pl = Plan(CUP, controllers.get("3d-0sp"), Params(distance=20.0))
    cases = [(kernels.face1_touches, (pl.geometry, np.array([3.0, 1.0, 0.5]), 2.0)),
             (kernels.sight_blocked, (pl.geometry, np.array([1, 1, 0]), 5, np.array([1.2, 1.4, 9.0])))]
    for fn, args in cases:
        n0 = inline_copy.shared_copies
        ours, out = _llvm(fn, *args)
        assert inline_copy.shared_copies > n0, fn       # the shared scope copy was used
        with inline_copy.disabled():
            n1 = inline_copy.shared_copies
            theirs, out2 = _llvm(fn, *args)
            assert inline_copy.shared_copies == n1
        assert out == out2
        assert ours == theirs, fn


def test_functions_outside_mhpsim_are_left_to_numba():
    @njit(inline="always")
    def helper(x):
        if x > 0:
            return x + 1
        return x - 1

    @njit
    def outer(x):
        return helper(x) + helper(-x)

    n0 = inline_copy.shared_copies
    assert outer(3) == 4 + (-4)
    assert inline_copy.shared_copies == n0
