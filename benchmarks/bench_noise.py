"""The noisy box cases alone, with a digest of every output array: for before/after comparisons.

For each case (10x10x10 box, c_d 20, D 85.5 cm, T 1200 s): the median CPU time of one thread per
trial-step over ``--repeats`` runs (as bench_engine.py), and a SHA-256 digest of the engine's
per-trial outputs (done step, reached, final distance, pump count, final goal, status, ...): two
checkouts that give the same digest computed the same trials bit for bit.  To compare two
versions on a shared machine, run this script in both checkouts in turn, several rounds, and
compare the medians of the rounds (benchmarks/results-noise-ab.txt)::

    python benchmarks/bench_noise.py [--repeats 3] [--json out.json] [CASE ...]

CASE: substrings of the case labels to run (default: all).
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402
from bench_engine import per_step  # noqa: E402

import numpy as np  # noqa: E402

import mhpsim  # noqa: E402
from mhpsim.engine.trials import initial_quaternions, plan_for  # noqa: E402

P = mhpsim.Params
CASES = [("P=0.1 s+a 3d-2sp", "3d-2sp", dict(sensor_noise=0.1, actuation_noise=0.1), 50),
         ("P=0.5 s 3d-0sp", "3d-0sp", dict(sensor_noise=0.5), 25),
         ("P=0.1 s 3d-5sp", "3d-5sp", dict(sensor_noise=0.1), 25),
         ("P=0.1 a 3d-2sp", "3d-2sp", dict(actuation_noise=0.1), 25),
         ("P=0.05 s flip 3d-2sp", "3d-2sp", dict(sensor_noise=0.05, noise_model="flip"), 25),
         ("P=0.05 s held 3d-2sp", "3d-2sp", dict(sensor_noise=0.05, noise_model="held"), 25),
         ("P=0.1 burst 3d-0sp", "3d-0sp", dict(sensor_noise=0.1, actuation_noise=0.1, noise_model="burst",
                                                noise_hold=5.0), 25),
         ("P=0.1 a centralized", "centralized", dict(actuation_noise=0.1), 10),
         ("P=0.9 a 3d-2sp", "3d-2sp", dict(actuation_noise=0.9), 10),
         ("P=0.9 a centralized", "centralized", dict(actuation_noise=0.9), 10),
         ("P=0.5 a burst 3d-5sp", "3d-5sp", dict(actuation_noise=0.5, noise_model="burst", noise_hold=10.0), 10),
         ("P=0.9 a 3d-robust", "3d-robust", dict(actuation_noise=0.9), 10),
         ("noise-free centralized", "centralized", dict(), 10),
         ("P=0.5 a held 3d-2sp", "3d-2sp", dict(actuation_noise=0.5, noise_model="held"), 25),
         ("P=0.5 a held centralized", "centralized", dict(actuation_noise=0.5, noise_model="held"), 10),
         ("P=0.5 a held 3d-robust", "3d-robust", dict(actuation_noise=0.5, noise_model="held"), 10),
         ("P=0.3 s held 3d-0sp", "3d-0sp", dict(sensor_noise=0.3, noise_model="held"), 25),
         ("P=0.1 s 3d-robust", "3d-robust", dict(sensor_noise=0.1), 10)]


def digest(out) -> str:
    h = hashlib.sha256()
    for name in sorted(out._fields):
        v = getattr(out, name)
        if isinstance(v, np.ndarray):
            h.update(np.ascontiguousarray(v).tobytes())
    return h.hexdigest()[:12]


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3, cases=True)
    load0 = os.getloadavg()
    box = mhpsim.box((10, 10, 10))
    rows, res = [], {}
    for label, name, kw, trials in CASES:
        if a.cases and not any(c in label for c in a.cases):
            continue
        ctl, params = mhpsim.controller(name), P(**kw)
        ns, wall, steps = per_step(box, ctl, params, trials, a.repeats)
        plan = plan_for(box, ctl, params)
        idx = np.arange(trials)
        out, _ = plan.run(0, idx, initial_quaternions(box, 0, idx), threads=1)
        d = digest(out)
        res[label] = {"cpu_ns_per_trial_step": ns, "wall_s": wall, "trial_steps": steps, "digest": d}
        rows.append(f"{label:28s} {ns:8.0f} ns/trial-step (CPU, 1 thread)  {steps:8d} trial-steps  digest {d}")
        print(rows[-1], file=sys.stderr, flush=True)
    finish("noise benchmark", f"medians of {a.repeats} runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
