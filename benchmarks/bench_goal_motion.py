"""Engine speed with a moving goal against the static goal, in the same run (issue target: <= 1.2x).

CPU time per trial-step on one thread (``time.process_time`` around a single-threaded
engine call), median of ``--repeats`` runs, the runs of all motions interleaved so that
machine load hits them alike; ratios against the static goal of the same robot and
controller.  Two kinds of rows:

* *same trajectory*: ``linear:0``, ``random-walk:0:0`` and a circle of radius 1e-9 cm
  do all of a moving goal's per-step work (closed form, or normals drawn and the heading
  turned) while the trials stay the static ones: the ratio is the engine's overhead alone;
* *moving*: linear at 0.5 v_inf, a circle of radius 2 body lengths at 0.5 v_inf, a
  random walk at 0.5 v_inf, the 5-waypoint course: what users run (trials differ, so the
  per-step cost also differs through the robot's motion: a rotating step costs more drag
  work than a translating one, so each row also reports the fraction of rotating steps).

Usage::

    python benchmarks/bench_goal_motion.py [--repeats 5] [--trials 40] [--json out.json]
"""
from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402

import numpy as np

import mhpsim
from mhpsim.engine.trials import initial_quaternions, plan_for
from mhpsim.studies.catalog import COURSE


def _rotating_fraction(robot, ctl, params, trials):
    """Fraction of control steps with |omega| > 1e-3 rad/s (rotating steps cost more drag work)."""
    ro = mhpsim.rollout(robot, ctl, params, trials=trials, stride=1)
    w = np.linalg.norm(ro.omega, axis=2)[ro.valid]
    return float((w > 1e-3).mean())


def main(argv=None):
    a = arguments(__doc__, argv, repeats=5, trials=40)
    load0 = os.getloadavg()
    v = 20 ** -0.5
    motions = {
        "static": "static",
        "linear:0 (same trajectory)": "linear:0",
        "random-walk:0:0 (same trajectory)": "random-walk:0:0",
        "circle r=1e-9 (same trajectory)": f"circle:1e-9:{1e3!r}",
        "linear 0.5 v_inf": f"linear:{0.5 * v!r}",
        "circle r=20 cm, 0.5 v_inf": f"circle:20.0:{2 * math.pi * 20 / (0.5 * v)!r}",
        "random-walk 0.5 v_inf, turn 0.1": f"random-walk:{0.5 * v!r}:0.1",
        "5 waypoints (T 3000 s)": "waypoints:" + json.dumps([list(p) for p in COURSE]),
    }
    b10 = mhpsim.box((10, 10, 10))
    cases = [("box 10^3", b10, "3d-2sp"), ("box 10^3", b10, "3d-0sp"), ("box 10^3", b10, "3d-5sp"),
             ("box 10^3", b10, "centralized")]
    res, rows = {}, []
    for rname, robot, cname in cases:
        ctl = mhpsim.controller(cname)
        plans = {}
        for label, spec in motions.items():
            dur = 3000.0 if spec.startswith("waypoints") else 1200.0
            plans[label] = plan_for(robot, ctl, mhpsim.Params(goal_motion=spec, duration=dur))
        idx = np.arange(a.trials)
        q0 = initial_quaternions(robot, 0, idx)
        for p in plans.values():
            p.run(0, idx[:1], q0[:1], threads=1)            # compile / warm
        cpu = {k: [] for k in plans}
        steps = {}
        for _ in range(a.repeats):
            for label, p in plans.items():                  # interleaved
                c0 = time.process_time()
                out, _ = p.run(0, idx, q0, threads=1)
                cpu[label].append(time.process_time() - c0)
                steps[label] = int(out.done_step.sum())
        base = statistics.median(cpu["static"]) / steps["static"] * 1e9
        for label in plans:
            rotating = _rotating_fraction(robot, ctl, plans[label].params, min(a.trials, 10))
            ns = statistics.median(cpu[label]) / steps[label] * 1e9
            key = f"{rname} {cname}: {label}"
            res[key] = {"cpu_ns_per_trial_step": ns, "ratio_to_static": ns / base, "trial_steps": steps[label],
                        "rotating_fraction": rotating}
            rows.append(f"{key:62s} {ns:7.0f} ns/trial-step  {ns / base:5.2f}x static  {steps[label]:>9,} trial-steps"
                        f"  rotating {100 * rotating:3.0f}% of steps")
    finish("moving-goal benchmark", f"{a.trials} trials per case, medians of {a.repeats} interleaved runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
