"""Two source trees case by case in the same minutes: the noisy box cases of bench_noise.py, each run
in turn by a worker process of each tree, for before/after ratios on a machine whose speed changes.

This machine's speed changes by up to 2x from one spell of seconds or minutes to the next, so two
runs of bench_noise.py minutes apart compare the machine's states as much as the trees.  Here each
tree has a worker process (this checkout's ``src`` and the ``--old`` one, e.g. ``git archive COMMIT
src | tar -x -C /tmp/old`` compiled with ``PYTHONPATH=/tmp/old/src python -m mhpsim compile``); for
each case both workers build the plan and run it once (warm-up), then ``--rounds`` pairs, the order
within a pair alternating, each run one fifth of the case's trials (at least 4) on one thread.
Printed per case: the median CPU time per trial-step of each tree, the median of the pairs' ratios
(new / old), and whether every run gave the same digest of the engine's outputs (bench_noise.py's):
the same trials bit for bit.  Usage::

    python benchmarks/bench_ab.py --old /tmp/old/src [--new SRC] [--rounds 7] [--shape-trials 4] [CASE ...]

CASE: substrings of bench_noise.py's case labels (default: all), or ``shape:LABEL:CONTROLLER``: a setting
of the shapes study (``catalog.shape_setting``: its distance and time limit) and one controller, e.g.
``shape:random-1000-s10:3d-0sp`` (``--shape-trials`` trials a run, seed 7).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _case_plan(label: str, shape_trials: int):
    """(plan, trial indices) of a case label: bench_noise.py's (its 10^3 box, B // 5 trials, at least 4)
    or ``shape:LABEL:CONTROLLER`` (``shape_trials`` trials)."""
    import numpy as np

    import mhpsim
    from mhpsim.engine.trials import plan_for
    if label.startswith("shape:"):
        from mhpsim.studies import catalog
        _, name, ctl = label.split(":")
        robot, params = catalog.resolve(dict(catalog.shape_setting(name), controllers=[ctl]))
        return plan_for(robot, mhpsim.controller(ctl), params), np.arange(shape_trials)
    from bench_noise import CASES
    _, ctl, kw, B = next(c for c in CASES if c[0] == label)
    plan = plan_for(mhpsim.box((10, 10, 10)), mhpsim.controller(ctl), mhpsim.Params(**kw))
    return plan, np.arange(max(4, B // 5))


def serve(shape_trials: int) -> None:
    """The worker: reads case labels, one a line; runs each (:func:`_case_plan`) and prints
    'ns_per_trial_step digest'."""
    import time

    import numpy as np

    from mhpsim.engine.trials import initial_quaternions
    sys.path.insert(0, str(HERE))
    from bench_noise import digest
    plans = {}
    for line in sys.stdin:
        label = line.strip()
        if label not in plans:
            plan, idx = _case_plan(label, shape_trials)
            q0 = initial_quaternions(plan.robot, 7, idx)
            plan.run(7, idx[:1], q0[:1], threads=1)
            plans[label] = (plan, idx, q0)
        plan, idx, q0 = plans[label]
        c0 = time.process_time()
        out, _ = plan.run(7, idx, q0, threads=1)
        dt = time.process_time() - c0
        print(f"{dt / out.done_step.sum() * 1e9:.1f} {digest(out)}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="the other tree's src directory (its kernels compiled)")
    ap.add_argument("--new", default=str(HERE.parent / "src"), help="the tree to compare (default: this checkout's src)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--shape-trials", type=int, default=4, help="trials a run of a shape: case (default 4)")
    ap.add_argument("cases", nargs="*")
    a = ap.parse_args(argv)
    if a.rounds < 1 or a.shape_trials < 1:
        ap.error(f"--rounds and --shape-trials must be >= 1, got {a.rounds} and {a.shape_trials}")
    for flag, src in (("--old", a.old), ("--new", a.new)):
        if not (Path(src) / "mhpsim" / "__init__.py").is_file():
            ap.error(f"{flag} {src!r} is not a source tree (no mhpsim/__init__.py in it)")
    sys.path.insert(0, str(HERE))
    from bench_noise import CASES
    labels = [c[0] for c in CASES if not a.cases or any(w in c[0] for w in a.cases if not w.startswith("shape:"))]
    shapes = [w for w in a.cases if w.startswith("shape:")]
    if shapes and not [w for w in a.cases if not w.startswith("shape:")]:
        labels = []
    for w in shapes:
        parts = w.split(":")
        if len(parts) != 3:
            ap.error(f"case {w!r}: a shape case is shape:LABEL:CONTROLLER")
        from mhpsim.studies import catalog
        try:
            catalog.shape_setting(parts[1])
        except Exception as e:      # noqa: BLE001 (the library's one-line reason)
            ap.error(f"case {w!r}: {e}")
        labels.append(w)
    if not labels:
        ap.error(f"no case matches {a.cases}")
    import numpy as np

    def start(src):
        env = dict(os.environ, PYTHONPATH=str(src))
        return subprocess.Popen([sys.executable, __file__, "--serve", str(a.shape_trials)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, env=env)

    old, new = start(Path(a.old).resolve()), start(Path(a.new).resolve())

    def ask(p, label):
        p.stdin.write(label + "\n")
        p.stdin.flush()
        t, d = p.stdout.readline().split()
        return float(t), d

    print(f"load average before {' '.join(f'{x:.2f}' for x in os.getloadavg())}; old {a.old}, new {a.new}")
    for label in labels:
        d0 = {ask(old, label)[1], ask(new, label)[1]}
        to, tn = [], []
        for r in range(a.rounds):
            if r % 2 == 0:
                (x, dx), (y, dy) = ask(old, label), ask(new, label)
            else:
                (y, dy), (x, dx) = ask(new, label), ask(old, label)
            to.append(x)
            tn.append(y)
            d0 |= {dx, dy}
        ratio = float(np.median(np.array(tn) / np.array(to)))
        print(f"{label:36s} old {np.median(to):7.0f}  new {np.median(tn):7.0f} ns/trial-step  ratio {ratio:.3f}  "
              f"{'same trials' if len(d0) == 1 else 'DIFFERENT TRIALS'}", flush=True)
    print(f"load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for p in (old, new):
        p.stdin.close()
        p.wait()
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--serve"]:
        serve(int(sys.argv[2]))
    else:
        sys.exit(main())
