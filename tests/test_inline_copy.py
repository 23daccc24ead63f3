"""engine compile time: Numba's inliner with one copy of the scope per copied IR (engine.inline_copy)
compiles mhpsim's kernels to the same machine code as Numba's own copy, and the control step is
compiled once for all its callers."""
import re

import numpy as np
from numba import njit, types

from mhpsim import controllers
from mhpsim.engine import inline_copy, kernels
from mhpsim.engine.plan import Plan
from mhpsim.model.params import Params
from mhpsim.model.robot import parse_shape_text

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")


def _canonical(llvm: str) -> str:
    """LLVM IR text without what differs from one compile to the next of the same code: the
    dispatcher's serial number in the mangled names, the block labels (numbered by a counter that
    runs across compiles; renumbered here by first appearance), the spaces that align comments, and
    the lengths of byte strings (an error message holds a mangled name, whose serial number can grow by
    a digit between two compiles)."""
    llvm = re.sub(r"B\d+v\d+", "B_v_", llvm)
    llvm = re.sub(r"\[\d+ x i8\]", "[_ x i8]", llvm)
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
             (kernels.sight_blocked, (pl.geometry.grid, np.array([1, 1, 0]), 5, np.array([1.2, 1.4, 9.0])))]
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


def test_the_control_step_is_compiled_once_for_all_its_callers():
    """A literal argument is a type of its own: the probe, the tests' sampler and the Python-callable
    step must reach ``boolean_control`` (and it ``gated_lines``) with the same types, so that it is
    compiled once (about 28 s cold), not once per caller."""
    from mhpsim.engine.plan import memory_init, new_work
    from mhpsim.engine.probe import control_at

    ctl = controllers.get("3d-0sp")
    pl = Plan(CUP, ctl, Params(distance=20.0))
    g = np.array([0.5, -30.0, 2.0])
    control_at(CUP, ctl, g[None])                                           # kernels.boolean_at
    work = new_work(CUP, pl.sense, 0, memory_init(ctl))
    count, lines, wrench = np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 6))
    kernels.sample_boolean_control(pl.sense, pl.geometry, pl.control, pl.noise, work, g, np.uint64(0),
                                   np.zeros(1, np.int64), 0, count, lines, wrench, False)
    rp, rd = np.zeros(pl.n_faces, bool), np.zeros(pl.n_faces, bool)
    kernels.boolean_control_call(pl.sense, pl.geometry, pl.control, pl.noise, g, np.uint64(0), np.uint64(0),
                                 work, np.zeros(6), False, rp, rd)
    for kernel in (kernels.boolean_control, kernels.gated_lines):
        sigs = set(_signatures(kernel))
        assert len(sigs) <= 1 and not any(isinstance(t, types.Literal) for sig in sigs for t in sig), sigs
    assert _signatures(kernels.boolean_control)


def _signatures(kernel):
    """The argument types a kernel is compiled for: in this process, and in its on-disk cache (a caller
    that loaded its own compiled code from the cache never compiles the kernel it calls here)."""
    sigs = list(kernel.overloads)
    cache = getattr(kernel, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is not None:
        sigs += [key[0] for key in cache_file._load_index()]
    return sigs


def test_the_switch_takes_0_or_1_and_says_so_otherwise(capsys):
    assert inline_copy._wanted("") and inline_copy._wanted("1") and inline_copy._wanted(" On ")
    assert not inline_copy._wanted("0") and not inline_copy._wanted("off") and not inline_copy._wanted("False")
    assert capsys.readouterr().err == ""
    assert inline_copy._wanted("maybe")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "MHPSIM_NUMBA_INLINE_COPY" in err and "'maybe'" in err
