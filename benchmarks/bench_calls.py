"""Small robots, the 10^3 box and the centralized controller: min and median CPU per trial-step, with digests.

The cases of docs/performance.md "Calls" (the A/B comparisons of 2026-12-22): the example shapes
(D = 10 cm, T = 200 s, 200 trials) beside a 2x2x2 box, the 10^3 box (3D-2SP, noise-free and with
actuation-noise bursts P = 0.5 held 10 s, and 3D-robust under those bursts; the centralized
controller without noise and with actuation noise P = 0.1 under the flip and burst models) and
the 10^3 box minus one corner module (3D-2SP, 3D-0SP), in the paper's setting otherwise, and two
large non-convex shapes (the engine benchmark's 1,000-module tree, 3D-0SP; the shapes study's
random-1000-s10 in its setting, 3D-0SP and 3D-nonconvex).  Each
case: one warm-up trial, then ``--repeats`` single-threaded runs of all its trials; the minimum and
the median of CPU time / trial-steps (this shared machine's timings move by up to 10% from one
process to the next for the same code, while min and median within a process agree to a percent
or two: compare two checkouts by running this script in each in turn, several rounds), and a
digest of every per-trial output array (the same digest: the same trials bit for bit)::

    python benchmarks/bench_calls.py [--repeats 9] [--json out.json] [CASE ...]

CASE: substrings of the case labels to run (default: all).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402
from bench_noise import digest  # noqa: E402

import numpy as np  # noqa: E402

import mhpsim  # noqa: E402
from mhpsim.engine.trials import initial_quaternions, plan_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def cases():
    """(label, robot, controller, params, trials)."""
    P = mhpsim.Params
    small = P(distance=10.0, duration=200.0)
    out = []
    for name in ("plus3d.json", "l3d.txt", "u.txt"):
        r = mhpsim.shape(ROOT / "examples" / "shapes" / name)
        out.append((f"shape {name}", r, mhpsim.controller("3d-0sp" if r.dim == 3 else "2d-0sp"), small, 200))
    out.append(("box 2x2x2 3d-0sp", mhpsim.box((2, 2, 2)), mhpsim.controller("3d-0sp"), small, 200))
    box10 = mhpsim.box((10, 10, 10))
    out.append(("box 10^3 3d-2sp", box10, mhpsim.controller("3d-2sp"), P(), 20))
    # the actuation-noise-burst study's hold, actuation noise alone (the pumps' bursts, _float_pumps)
    out.append(("box 10^3 3d-2sp burst a P=0.5", box10, mhpsim.controller("3d-2sp"),
                P(actuation_noise=0.5, noise_model="burst", noise_hold=10.0), 8))
    out.append(("box 10^3 3d-robust burst a P=0.5", box10, mhpsim.controller("3d-robust"),
                P(actuation_noise=0.5, noise_model="burst", noise_hold=10.0), 8))
    cent = mhpsim.controller("centralized")
    out.append(("box 10^3 centralized", box10, cent, P(), 6))
    out.append(("box 10^3 centralized flip P=0.1", box10, cent, P(actuation_noise=0.1, noise_model="flip"), 6))
    out.append(("box 10^3 centralized burst P=0.1", box10, cent,
                P(actuation_noise=0.1, noise_model="burst", noise_hold=5.0), 6))
    corner = mhpsim.shape([c for c in box10.cells.tolist() if c != [0, 0, 0]])
    out.append(("10^3 minus corner 3d-2sp", corner, mhpsim.controller("3d-2sp"), P(), 20))
    out.append(("10^3 minus corner 3d-0sp", corner, mhpsim.controller("3d-0sp"), P(), 20))
    # large non-convex shapes (docs/performance.md "The last blocker's slab test"): the engine
    # benchmark's tree and the shapes study's largest shape in their settings
    from bench_engine import random_polycube
    from mhpsim.studies.catalog import shape_distance_duration
    tree = random_polycube(1000, 7)
    out.append(("tree 1000 3d-0sp", tree, mhpsim.controller("3d-0sp"),
                P(distance=8 * 2 * tree.bounding_radius, duration=600.0), 20))
    big = mhpsim.shape("random-1000-s10")
    d_big, t_big = shape_distance_duration(big)
    for name in ("3d-0sp", "3d-nonconvex"):
        out.append((f"random-1000-s10 {name}", big, mhpsim.controller(name), P(distance=d_big, duration=t_big), 10))
    return out


def min_median(robot, ctl, params, trials: int, repeats: int):
    """(min, median) CPU ns per trial-step over ``repeats`` one-thread runs, and the outputs."""
    plan = plan_for(robot, ctl, params)
    idx = np.arange(trials)
    q0 = initial_quaternions(robot, 0, idx)
    plan.run(0, idx[:1], q0[:1], threads=1)               # compile / warm
    cpu = []
    for _ in range(repeats):
        c0 = time.process_time()
        out, _ = plan.run(0, idx, q0, threads=1)
        cpu.append(time.process_time() - c0)
    steps = int(out.done_step.sum())
    cpu.sort()
    return cpu[0] / steps * 1e9, cpu[len(cpu) // 2] / steps * 1e9, out


def main(argv=None):
    a = arguments(__doc__, argv, repeats=9, cases=True)
    load0 = os.getloadavg()
    rows, res = [], {}
    for label, robot, ctl, params, trials in cases():
        if a.cases and not any(c in label for c in a.cases):
            continue
        lo, med, out = min_median(robot, ctl, params, trials, a.repeats)
        d = digest(out)
        res[label] = {"min_cpu_ns_per_trial_step": lo, "median_cpu_ns_per_trial_step": med, "digest": d}
        rows.append(f"{label:34s} min {lo:7.0f}  median {med:7.0f} ns/trial-step (CPU, 1 thread)  digest {d}")
        print(rows[-1], file=sys.stderr, flush=True)
    finish("calls benchmark", f"min and median of {a.repeats} runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
