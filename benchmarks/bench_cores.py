"""What a second busy core costs: the same engine work in one process alone, then in two processes at once.

A study runs its chunks in one worker process per core.  On a machine whose cores share their
execution units (two hardware threads of one physical core, which a virtual machine may present
as two cores), two busy workers each run slower than one alone, and the study's wall time is set
by the throughput of both together, not by twice the throughput of one.  For each case this
benchmark reports

* ``alone``: the CPU time of one thread per trial-step (median of ``--repeats`` runs) in one
  process, with the other core idle;
* ``together``: the same in each of two processes that start the same run at the same moment
  (the median over both processes and the repeats);
* ``throughput``: 2 x alone / together, the work of two busy cores in units of one core alone
  (2.0 for two independent cores, 1.0 for none gained).

Every run computes the same trials (same seed and trial indices), so the two processes do equal
work.  Usage::

    python benchmarks/bench_cores.py [--repeats 3] [--json out.json] [CASE ...]

CASE: substrings of the case labels to run (default: all).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402

#: (label, shape or box size, controller, Params overrides, trials)
CASES = [("box 10^3 3d-2sp noise-free", (10, 10, 10), "3d-2sp", {}, 100),
         ("box 10^3 3d-2sp actuation P=0.1", (10, 10, 10), "3d-2sp", {"actuation_noise": 0.1}, 40),
         ("box 10^3 3d-0sp sensor P=0.5", (10, 10, 10), "3d-0sp", {"sensor_noise": 0.5}, 25),
         ("random-1000-s10 3d-0sp", "random-1000-s10", "3d-0sp", None, 3)]


def _setup(case):
    import numpy as np

    import mhpsim
    from mhpsim.engine.trials import initial_quaternions, plan_for
    from mhpsim.studies import catalog
    _, where, name, kw, trials = case
    if isinstance(where, str):
        robot, params = catalog.resolve(catalog.shape_setting(where))
    else:
        robot, params = mhpsim.box(where), mhpsim.Params(**kw)
    plan = plan_for(robot, mhpsim.controller(name), params)
    idx = np.arange(trials)
    q0 = initial_quaternions(robot, 0, idx)
    plan.run(0, idx[:1], q0[:1], threads=1)          # compile / warm
    return plan, idx, q0


def _timed(plan, idx, q0) -> float:
    """CPU ns of this thread per trial-step of one run."""
    c0 = time.process_time()
    out, _ = plan.run(0, idx, q0, threads=1)
    return (time.process_time() - c0) / int(out.done_step.sum()) * 1e9


def _worker(case, repeats, ready, go, results):
    plan, idx, q0 = _setup(case)
    for _ in range(repeats):
        ready.wait()
        go.wait()
        results.put(_timed(plan, idx, q0))


def measure(case, repeats: int) -> dict:
    """{"alone": ns, "together": ns, "throughput": ratio} for one case (see the module docstring)."""
    plan, idx, q0 = _setup(case)
    alone = statistics.median(_timed(plan, idx, q0) for _ in range(repeats))
    del plan
    ctx = mp.get_context("spawn")
    ready, go, results = ctx.Barrier(3), ctx.Barrier(3), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(case, repeats, ready, go, results)) for _ in range(2)]
    for p in procs:
        p.start()
    together = []
    for _ in range(repeats):
        ready.wait()                # both workers set up and idle
        go.wait()                   # start together
        together += [results.get(), results.get()]
    for p in procs:
        p.join()
    tog = statistics.median(together)
    return {"alone": alone, "together": tog, "throughput": 2 * alone / tog}


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3, cases=True)
    load0 = os.getloadavg()
    rows, res = [], {}
    for case in CASES:
        label = case[0]
        if a.cases and not any(c in label for c in a.cases):
            continue
        r = measure(case, a.repeats)
        res[label] = r
        rows.append(f"{label:36s} alone {r['alone']:8.0f} ns/trial-step   together {r['together']:8.0f} ns/trial-step"
                    f"   throughput of two busy cores {r['throughput']:.2f} x one")
        print(rows[-1], file=sys.stderr, flush=True)
    finish("cores benchmark", f"{os.cpu_count()} cores; CPU of one thread, medians of {a.repeats} runs", load0,
           rows, res, a.json)


if __name__ == "__main__":
    main()
