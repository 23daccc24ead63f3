"""Controllers with state and quorum lines against the memoryless ones, on the same engine and cases.

Issue #12's speed target: a controller with state runs at >= 1/3 of the memoryless
controllers' speed (CPU time per trial-step on one thread).  Each row pairs 3D-robust
(15 state bits, five quorum lines; the stateful kernel) with 3D-5SP (the same pumps,
reactive; the class-table kernel) on one case, and prints the ratio; the last rows pair
3D-nonconvex (four state bits) with 3D-5SP on the 10^3 box and on bench_engine.py's
1,000-module random polycube.  Usage::

    python benchmarks/bench_stateful.py [--repeats 3] [--quick] [--json out.json]
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402
from bench_engine import per_step, random_polycube  # noqa: E402

import mhpsim  # noqa: E402


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3, quick=True)
    load0 = os.getloadavg()
    T = 8 if a.quick else 24
    P = mhpsim.Params
    box10 = mhpsim.box((10, 10, 10))
    cup = mhpsim.shape("cup")
    tree = random_polycube(1000, 7)
    memoryless = mhpsim.controller("3d-5sp")
    cases = [("box 10^3 noise-free", box10, P(), T, "3d-robust"),
             ("box 10^3 actuation P=0.1", box10, P(actuation_noise=0.1), T, "3d-robust"),
             ("box 10^3 sensor P=0.01", box10, P(sensor_noise=0.01), T // 2, "3d-robust"),
             ("box 10^3 sensor P=0.1", box10, P(sensor_noise=0.1), T // 2, "3d-robust"),
             ("box 10^3 sensor P=0.5", box10, P(sensor_noise=0.5), T // 2, "3d-robust"),
             ("box 10^3 sensor P=0.1, held model", box10, P(sensor_noise=0.1, noise_model="held"), T // 2, "3d-robust"),
             ("box 10^3 sensor P=1", box10, P(sensor_noise=1.0), T // 4, "3d-robust"),
             ("box 10^3 actuation P=0.9", box10, P(actuation_noise=0.9), T // 4, "3d-robust"),
             ("box 10^3 actuation burst P=0.5", box10, P(actuation_noise=0.5, noise_model="burst", noise_hold=10.0),
              T // 4, "3d-robust"),
             ("cup (shape library) noise-free", cup, P(distance=60.0), T, "3d-robust"),
             ("cup (shape library) sensor P=0.1", cup, P(distance=60.0, sensor_noise=0.1), T, "3d-robust"),
             ("box 10^3 noise-free", box10, P(), T, "3d-nonconvex"),
             ("tree polycube 1000 noise-free", tree, P(distance=8 * 2 * tree.bounding_radius, duration=600.0),
              max(T // 5, 2), "3d-nonconvex")]
    res, rows = {}, []
    for label, robot, params, trials, name in cases:
        m, _, _ = per_step(robot, memoryless, params, trials, a.repeats)
        s, _, steps = per_step(robot, mhpsim.controller(name), params, trials, a.repeats)
        res[f"{label} {name}"] = {"3d-5sp_ns": m, f"{name}_ns": s, "speed_ratio": m / s, "trial_steps": steps}
        rows.append(f"{label:38s} 3d-5sp {m:9.0f} ns  {name:12s} {s:9.0f} ns  (CPU per trial-step, 1 thread)  "
                    f"speed ratio {m / s:5.2f}" + (" (target >= 0.33)" if name == "3d-robust" else ""))
    finish("stateful-controller benchmark", f"medians of {a.repeats} runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
