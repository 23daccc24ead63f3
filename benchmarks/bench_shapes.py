"""CPU time per trial-step of the shapes study's controllers on some of its shapes, in its setting.

Each (shape, controller) runs ``--trials`` trials (seed 3) after one warm-up trial, on one thread,
at the shapes study's distance and time limit for that shape (``catalog.shape_setting``); the
figure is the median over ``--repeats`` runs of CPU time / trial-steps (a trial's steps: its
completion time or time limit over dt).  ``box:AxBxC`` is a box in the paper's setting (the drag
study's default: D = 85.5 cm, T = 1200 s).  The digest of each run's outcomes (success, reached,
time, pump-seconds, final distance) is printed beside it, so that two checkouts can be compared
for identical trials as well as for speed (run the same command with ``PYTHONPATH`` set to the
other checkout's ``src``).

Usage::

    python benchmarks/bench_shapes.py [--shapes random-1000-s10,hollow-box,box:10x10x10] [--controllers 3d-0sp,3d-5sp]
                                      [--trials 4] [--repeats 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import finish  # noqa: E402

import numpy as np

import mhpsim
from mhpsim.errors import MhpsimError
from mhpsim.model.library import load
from mhpsim.studies import catalog

SHAPES = "random-1000-s10,random-200-s2-oc,hollow-box"
CONTROLLERS = "3d-0sp,3d-2sp,3d-5sp,3d-nonconvex,centralized"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default=SHAPES)
    ap.add_argument("--controllers", default=CONTROLLERS)
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    if a.trials < 1 or a.repeats < 1:
        ap.error(f"--trials and --repeats must be >= 1, got {a.trials} and {a.repeats}")
    load0 = os.getloadavg()
    rows, res = [], {}
    for name in a.shapes.split(","):
        try:
            if name.startswith("box:"):         # a box in the paper's setting (D 85.5 cm, T 1200 s)
                robot = mhpsim.box(tuple(int(k) for k in name[4:].split("x")))
                p = mhpsim.Params()
            else:
                st = catalog.shape_setting(name)
                robot = load(name)
                p = mhpsim.Params(distance=st["distance"], duration=st["duration"])
            ctls = [mhpsim.controller(c) for c in a.controllers.split(",")]
        except (ValueError, MhpsimError) as e:
            ap.error(f"--shapes/--controllers: {name!r}: {e}")
        for c, ctl in zip(a.controllers.split(","), ctls):
            mhpsim.run(robot, ctl, p, trials=1, seed=0, threads=1)
            per, digest = [], None
            for _ in range(a.repeats):
                t0 = time.process_time()
                df = mhpsim.run(robot, ctl, p, trials=a.trials, seed=3, threads=1)
                cpu = time.process_time() - t0
                steps = float((np.where(df.reached, df.time, df.duration) / p.dt).sum())
                per.append(cpu / steps * 1e9)
                cols = df[["success", "reached", "time", "pump_seconds", "final_distance"]].to_numpy(float)
                digest = hashlib.sha256(cols.tobytes()).hexdigest()[:12]
            ns = statistics.median(per)
            res[f"{name} {c}"] = {"ns_per_trial_step": ns, "success": float(df.success.mean()), "digest": digest}
            rows.append(f"{name:20s} {c:14s} {ns:8.0f} ns/trial-step  success {df.success.mean():.2f}  outcomes {digest}")
    finish("shapes benchmark", f"medians of {a.repeats} runs of {a.trials} trials, one thread, CPU time", load0, rows,
           res, a.json)


if __name__ == "__main__":
    main()
