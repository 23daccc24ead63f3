"""One control step alone under sensor noise, at a fixed goal: the Boolean kernel's dense path and the
stateful kernel's bit-sliced path on the 10x10x10 box (docs/performance.md).

For each case, ``--calls`` calls of the engine's control step (``kernels._boolean_control`` or
``stateful._stateful_control`` with its bit-sliced evaluation), each with a new step's noise keys, at
the body-frame goal (85.5, 3, -2) cm, compiled like the engine (no reference counting) and timed on
one thread; printed: the median CPU time per call over ``--repeats`` passes, and a checksum of the
pump counts (two trees that print the same checksum computed the same pumps).  With 3D-robust, also
its line drivers alone (``stateful._word_drivers``).  The functions called have the same signatures
since 2026-12-24, so this file can time an older tree too: ``PYTHONPATH=/tmp/old/src python
benchmarks/bench_control_step.py`` (the timed functions are compiled on every run, about a minute:
a cached copy would not notice that the kernels it inlines changed).  Usage::

    python benchmarks/bench_control_step.py [--calls 200000] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numba
import numpy as np

import mhpsim
from mhpsim.engine import kernels as K
from mhpsim.engine import stateful as ST
from mhpsim.engine.trials import plan_for

CASES = (("3d-2sp", 0.1), ("3d-0sp", 0.5), ("3d-5sp", 0.1), ("3d-robust", 0.1))


@numba.njit(_nrt=False)
def _boolean_calls(sense, geom, ctl, noise, work, g, calls, thrust, rp, rd):
    acc = 0
    for r in range(calls):
        n, _ = K._boolean_control(sense, geom, ctl, noise, g, np.uint64(r * 7919 + 1), np.uint64(r * 31 + 5),
                                  work, thrust, False, rp, rd)
        acc = acc * 31 + n
    return acc


@numba.njit(_nrt=False)
def _stateful_calls(sense, geom, prog, noise, work, sw, g, calls, thrust, rp, rd):
    acc = 0
    for r in range(calls):
        n, _ = ST._stateful_control(sense, geom, prog, noise, g, np.uint64(r * 7919 + 1), np.uint64(r * 31 + 5),
                                    work, sw, thrust, False, rp, rd, True)
        acc = acc * 31 + n
    return acc


@numba.njit(_nrt=False)
def _driver_calls(prog, sw, calls):
    acc = 0
    for r in range(calls):
        sw.wd[0, 0] = r                 # new goal bits in the first word each call
        ST._word_drivers(prog, sw)
        acc = acc * 31 + sw.drivers[0]
    return acc


def _median_ns(fn, calls, repeats):
    fn(10)
    ts = []
    out = None
    for _ in range(repeats):
        c0 = time.process_time()
        out = fn(calls)
        ts.append(time.process_time() - c0)
    return statistics.median(ts) / calls * 1e9, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200000)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    if a.calls < 1 or a.repeats < 1:
        ap.error(f"--calls and --repeats must be >= 1, got {a.calls} and {a.repeats}")
    print(f"mhpsim {mhpsim.__version__} ({os.path.dirname(mhpsim.__file__)}); load average before "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    g = np.array([85.5, 3.0, -2.0])
    thrust, rp, rd = np.zeros(6), np.zeros(1, np.bool_), np.zeros(1, np.bool_)
    for name, p in CASES:
        plan = plan_for(mhpsim.box((10, 10, 10)), mhpsim.controller(name), mhpsim.Params(sensor_noise=p))
        works = plan.new_works()
        if plan.kind == "stateful":
            work, sw = works
            ns, chk = _median_ns(lambda c: _stateful_calls(plan.sense, plan.geometry, plan.control, plan.noise, work, sw,
                                                           g, c, thrust, rp, rd), a.calls, a.repeats)
            dn, _ = _median_ns(lambda c: _driver_calls(plan.control, sw, c), a.calls, a.repeats)
            extra = f"; line drivers {dn:6.0f} ns"
        else:
            work = works[0]
            ns, chk = _median_ns(lambda c: _boolean_calls(plan.sense, plan.geometry, plan.control, plan.noise, work,
                                                          g, c, thrust, rp, rd), a.calls, a.repeats)
            extra = ""
        print(f"sensor P={p:g} {name:10s} control step {ns:6.0f} ns (CPU, one thread){extra}  "
              f"checksum {chk & 0xFFFFFFFF:08x}", flush=True)
    print(f"load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
