"""Core simulator speed: trial-steps per second of the reference (per-module NumPy) path.

A trial-step is one trial advanced by one control period dt.  Each configuration runs
a batch of trials for a fixed number of steps (the goal is too far to be reached in
that time, so every trial stays in the batch), is repeated, and the median is quoted.
Peak memory is the tracemalloc peak of one run (NumPy allocations included).

    python benchmarks/bench_core.py [--repeats 3] [--steps 200]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc

from mhpsim import controllers
from mhpsim.lattice import box
from mhpsim.params import Params
from mhpsim.trials import run_trials


def measure(size, controller, noise, trials, steps, repeats, module_size=1.0):
    robot = box(size, module_size=module_size)
    ctl = controllers.get(controller)
    p = Params(duration=steps * 0.1, actuation_noise=noise, sensor_noise=noise)
    rates, peak = [], 0
    for i in range(repeats):
        if i == 0:
            tracemalloc.start()
        t0 = time.perf_counter()
        rows = run_trials(robot, ctl, p, trials=trials, seed=0)
        wall = time.perf_counter() - t0
        if i == 0:
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        assert not any(r["reached"] for r in rows)       # every trial ran all steps
        rates.append(trials * steps / wall)
    return statistics.median(rates), trials * steps / statistics.median(rates), peak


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
    print(f"reference path, {a.steps} steps per run, median of {a.repeats} runs")
    print(f"{'robot':>10} {'controller':>10} {'noise P':>8} {'trials':>6} {'trial-steps/s':>14} {'wall s':>8} {'peak MiB':>9}")
    for size, ctl, noise, trials in configs:
        rate, wall, peak = measure(size, ctl, noise, trials, a.steps, a.repeats)
        print(f"{'x'.join(map(str, size)):>10} {ctl:>10} {noise:>8g} {trials:>6} {rate:>14,.0f} {wall:>8.2f} {peak / 2**20:>9.1f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
