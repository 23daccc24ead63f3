"""Core simulator speed: trial-steps per second, reference path and default path.

A trial-step is one trial advanced by one control period dt.  Each configuration runs
a batch of trials for a fixed number of steps (the goal is too far to be reached in
that time, so every trial stays in the batch), is repeated, and the median is quoted.
The reference path evaluates every module (mhpsim.trials path="reference"); the
default path ("auto") aggregates box robots with noise-free sensors by contact class
(mhpsim.fastpath) and otherwise uses the per-module path (reference sensing, moment-form drag).  The ratio column is
default / reference from the same run.  Peak memory is the tracemalloc peak of one
run (NumPy allocations included).

    python benchmarks/bench_core.py [--repeats 3] [--steps 200]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc

from mhpsim import controllers
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.trials import run_trials


def measure(size, controller, noise, trials, steps, repeats, module_size=1.0, path="auto"):
    robot = box(size, module_size=module_size)
    ctl = controllers.get(controller)
    p = Params(duration=steps * 0.1, actuation_noise=noise, sensor_noise=noise)
    rates, peak = [], 0
    for i in range(repeats):
        if i == 0:
            tracemalloc.start()
        t0 = time.perf_counter()
        rows = run_trials(robot, ctl, p, trials=trials, seed=0, path=path)
        wall = time.perf_counter() - t0
        if i == 0:
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        assert not any(r["reached"] for r in rows)       # every trial ran all steps
        rates.append(trials * steps / wall)
    return statistics.median(rates), trials * steps / statistics.median(rates), peak, rows[0]["path"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    a = ap.parse_args(argv)
    configs = [
        ((10, 10, 10), "3d-0sp", 0.0, 100),
        ((10, 10, 10), "3d-2sp", 0.0, 100),
        ((10, 10, 10), "3d-0sp", 0.1, 100),
        ((10, 10, 10), "3d-2sp", 0.1, 100),
        ((32, 32, 32), "3d-2sp", 0.0, 10),
        ((32, 32, 32), "3d-0sp", 0.0, 10),
    ]
    print(f"{a.steps} steps per run, median of {a.repeats} runs")
    print(f"{'robot':>10} {'controller':>10} {'noise P':>8} {'trials':>6} | {'reference':>10} {'wall s':>7} {'MiB':>6} |"
          f" {'default':>10} {'path':>10} {'wall s':>7} {'MiB':>6} | {'ratio':>6}")
    for size, ctl, noise, trials in configs:
        ref = measure(size, ctl, noise, trials, a.steps, a.repeats, path="reference")
        dflt = measure(size, ctl, noise, trials, a.steps, a.repeats, path="auto")
        print(f"{'x'.join(map(str, size)):>10} {ctl:>10} {noise:>8g} {trials:>6} | {ref[0]:>10,.0f} {ref[1]:>7.2f} {ref[2] / 2**20:>6.1f} |"
              f" {dflt[0]:>10,.0f} {dflt[3]:>10} {dflt[1]:>7.2f} {dflt[2] / 2**20:>6.1f} | {dflt[0] / ref[0]:>6.2f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
