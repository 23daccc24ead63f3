"""Where the full reproduction's CPU goes: every (study, controller) of ``mhpsim reproduce`` run on one thread.

For each study of the full reproduction (``mhpsim.studies.report.studies``), each setting and each
controller, ``--trials`` trials (seed 7, after one warm-up trial) run through the engine on one thread;
the CPU time and the trial-steps are scaled to the study's 100 trials.  Printed: each study's total, then
the ``--top`` most costly (study, controller) pairs with their trial-steps and CPU per trial-step.  A
sample of a few trials estimates each setting's cost only roughly (trials differ in length), and the
run's copies of shared trials (docs/studies.md "The same trials once") are not subtracted.  It takes
about one thirtieth of the full run's CPU at 3 trials.  Usage::

    python scripts/study_costs.py [--trials 3] [--top 30] [STUDY ...]
"""
from __future__ import annotations

import argparse
import collections
import os
import time

import numpy as np

import mhpsim
from mhpsim.engine.trials import initial_quaternions, plan_for
from mhpsim.studies import catalog, report


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("studies", nargs="*", help="study names (default: every study of the full reproduction)")
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error(f"--trials must be >= 1, got {a.trials}")
    known = [st.name for st in report.studies(False)]
    for name in a.studies:
        if name not in known:
            ap.error(f"unknown study {name!r} (the full reproduction's: {', '.join(known)})")
    load0 = os.getloadavg()
    cpu, steps = collections.Counter(), collections.Counter()
    scale = 100.0 / a.trials
    for st in report.studies(False):
        if a.studies and st.name not in a.studies:
            continue
        for s in st.settings:
            robot, params = catalog.resolve(s)
            for name in s.get("controllers", st.controllers):
                plan = plan_for(robot, mhpsim.controller(name), params)
                idx = np.arange(a.trials)
                q0 = initial_quaternions(robot, 7, idx)
                plan.run(7, idx[:1], q0[:1], threads=1)
                c0 = time.process_time()
                out, _ = plan.run(7, idx, q0, threads=1)
                cpu[(st.name, name)] += (time.process_time() - c0) * scale
                steps[(st.name, name)] += int(out.done_step.sum()) * scale
        total = sum(v for k, v in cpu.items() if k[0] == st.name)
        print(f"{st.name:24s} {total:8.1f} s CPU (one thread, {a.trials} trials a setting scaled to 100)", flush=True)
    for k, v in sorted(cpu.items(), key=lambda kv: -kv[1])[:a.top]:
        print(f"{k[0]:24s} {k[1]:14s} {v:8.1f} s  {steps[k] / 1e6:7.1f} M trial-steps  "
              f"{v / max(steps[k], 1) * 1e9:6.0f} ns/trial-step")
    load1 = os.getloadavg()
    print(f"total {sum(cpu.values()):.1f} s; mhpsim {mhpsim.__version__}, {os.cpu_count()} cores; load average before "
          f"{load0[0]:.2f}, after {load1[0]:.2f}")


if __name__ == "__main__":
    main()
