"""Grid-search calibration of the centralized controller's gains.

Objective: the number of successful calibration trials first, then the mean
completion time of the successful ones (lower is better); ties keep the earlier grid
point.  Calibration trials use base seeds 1000 (default setting) and 1001 (short
distance, 2 body lengths), disjoint from the evaluation seeds (0 and up to 999) that
the studies and the documentation use.  The result is written as JSON together with
the grid, the objective, the seeds, every grid point's score and the command.
"""
from __future__ import annotations

import itertools
import time

import numpy as np

from mhpsim import __version__
from mhpsim.controllers.centralized import CentralizedController
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.trials import run_trials

GRID = {"lam": [3.0, 10.0, 30.0, 100.0], "tau_t": [0.0, 5.0], "tau_r": [0.0, 2.0, 5.0, 10.0]}
SETS = [
    {"name": "default (8 body lengths)", "seed": 1000, "distance": 85.5, "duration": 1200.0},
    {"name": "short (2 body lengths)", "seed": 1001, "distance": 25.5, "duration": 300.0},
]


def calibrate(trials: int = 20, size=(10, 10, 10), grid: dict | None = None, progress=print) -> dict:
    grid = grid or GRID
    robot = box(tuple(size))
    points = []
    t0 = time.perf_counter()
    for lam, tau_t, tau_r in itertools.product(grid["lam"], grid["tau_t"], grid["tau_r"]):
        gains = {"lam": lam, "tau_t": tau_t, "tau_r": tau_r}
        ctl = CentralizedController(dim=robot.dim, gains=gains)
        ok, times = 0, []
        for s in SETS:
            rows = run_trials(robot, ctl, Params(distance=s["distance"], duration=s["duration"]),
                              trials=trials, seed=s["seed"])
            ok += sum(r["success"] for r in rows)
            times += [r["time"] for r in rows if r["success"]]
        mean_t = float(np.mean(times)) if times else float("inf")
        points.append({"gains": gains, "success": ok, "of": trials * len(SETS), "mean_time": mean_t})
        if progress:
            progress(f"lam={lam:g} tau_t={tau_t:g} tau_r={tau_r:g}: {ok}/{trials * len(SETS)} successful, "
                     f"mean time {mean_t:.1f} s")
    best = min(points, key=lambda p: (-p["success"], p["mean_time"]))
    return {
        "gains": best["gains"],
        "score": {"success": best["success"], "of": best["of"], "mean_time": best["mean_time"]},
        "objective": "maximise successful calibration trials, then minimise their mean completion time",
        "grid": grid, "calibration_sets": SETS, "trials_per_set": trials, "robot": list(size),
        "scaling": "the rotation command is multiplied by the robot's body length L (cm), so the gains carry over "
                   "to other robot sizes; lam is dimensionless, tau_t and tau_r are in seconds",
        "points": points, "version": __version__, "wall_s": round(time.perf_counter() - t0, 1),
        "command": f"mhpsim calibrate centralized --trials {trials} --out src/mhpsim/controllers/data/centralized.json",
    }
