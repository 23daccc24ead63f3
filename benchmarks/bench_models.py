"""Engine speed under each noise model, and the learning environments' throughput.

CPU time per trial-step on one thread (``time.process_time`` around a single-threaded
engine call), medians of ``--repeats`` interleaved runs, the load average before and
after, and ratios against the replace model in the same run.  Then ``PoseControl-v0``
(one Python call per step) and the vector environment with the compiled table policy
(robot-steps per second, wall; CPU time per robot-step).  Usage::

    python benchmarks/bench_models.py [--repeats 3] [--json out.json]
"""
from __future__ import annotations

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


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3, trials=20)
    load0 = os.getloadavg()
    rows, res = [], {}
    box = mhpsim.box((10, 10, 10))
    for ctl_name, kind in (("3d-2sp", "actuation_noise"), ("3d-0sp", "sensor_noise")):
        ctl = mhpsim.controller(ctl_name)
        plans = {}
        for model in ("replace", "flip", "held", "burst"):
            p = mhpsim.Params(**{kind: 0.1}, noise_model=model, noise_hold=10.0 if model == "burst" else 0.0)
            plans[model] = plan_for(box, ctl, p)
        idx = np.arange(a.trials)
        q0 = initial_quaternions(box, 0, idx)
        for pl in plans.values():
            pl.run(0, idx[:1], q0[:1], threads=1)
        cpu, steps = {m: [] for m in plans}, {}
        for _ in range(a.repeats):
            for m, pl in plans.items():
                c0 = time.process_time()
                out, _ = pl.run(0, idx, q0, threads=1)
                cpu[m].append(time.process_time() - c0)
                steps[m] = int(out.done_step.sum())
        base = statistics.median(cpu["replace"]) / steps["replace"] * 1e9
        for m in plans:
            ns = statistics.median(cpu[m]) / steps[m] * 1e9
            key = f"box 10^3 {ctl_name} {kind.replace('_', ' ')} P=0.1 {m}"
            res[key] = {"cpu_ns_per_trial_step": ns, "ratio_to_replace": ns / base}
            rows.append(f"{key:52s} {ns:8.0f} ns/trial-step  {ns / base:5.2f}x replace")
    try:
        import gymnasium as gym
        import mhpsim.envs as envs
    except ImportError:
        rows.append("learning environments: gymnasium not installed (pip install '.[rl]')")
    else:
        env = gym.make(envs.ENV_ID, size=(10, 10, 10)).unwrapped
        env.reset(seed=0)
        acts = (np.random.default_rng(0).random((3000, env.sim.F)) < 0.5).astype(np.int8)
        env.step(acts[0])
        t, c = time.perf_counter(), time.process_time()
        for x in acts:
            r = env.step(x)
            if r[2] or r[3]:
                env.reset()
        w, cp = time.perf_counter() - t, time.process_time() - c
        res["PoseControl-v0 10^3 steps/s"] = len(acts) / w
        rows.append(f"{'PoseControl-v0, 10^3 box, random actions':52s} {len(acts) / w:8.0f} steps/s wall, "
                    f"{cp / len(acts) * 1e6:.1f} us CPU per step")
        ctl = mhpsim.controller("3d-2sp")
        for n in (100, 1000):
            ve = envs.vector_env(n, size=(10, 10, 10))
            pol = envs.table_policy(ctl, ve.robot)
            obs, _ = ve.reset(seed=0)
            obs, *_ = ve.step(pol(obs))
            reps = max(5, 20000 // n)
            t, c, tp = time.perf_counter(), time.process_time(), 0.0
            for _ in range(reps):
                t1 = time.perf_counter()
                act = pol(obs)
                tp += time.perf_counter() - t1
                obs, *_ = ve.step(act)
            w, cp = time.perf_counter() - t, time.process_time() - c
            res[f"vector env {n} x 10^3 robot-steps/s"] = reps * n / w
            rows.append(f"{'vector env ' + str(n) + ' x 10^3 box, 3d-2sp table policy':52s} {reps * n / w:8.0f} "
                        f"robot-steps/s wall, {cp / (reps * n) * 1e6:.2f} us CPU per robot-step "
                        f"(policy {100 * tp / w:.0f}% of wall)")
    finish("noise-model and environment benchmark", f"{a.trials} trials, medians of {a.repeats} interleaved runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
