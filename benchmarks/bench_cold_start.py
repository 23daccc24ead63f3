"""Cold start: ``mhpsim run --trials 1`` with an empty Numba cache, and what it compiles.

Each repeat runs ``python -m mhpsim run --controller 3d-2sp --size 10 10 10 --trials 1`` (the issue's
command, the 10^3 box's paper setting) in a fresh process with ``NUMBA_CACHE_DIR`` set to a new empty
directory, and reports its wall time and CPU time (the child's user + system time); then one more
run of the same job inside a process that listens to Numba's ``numba:compile`` events lists every
function compiled, its time with and without the functions it compiled in turn
(docs/performance.md "A first run's compile time").  The same cold start with a warm cache is the
last row::

    python benchmarks/bench_cold_start.py [--repeats 3] [--json out.json]

This shared machine's speed drifts by a quarter from one hour to the next: compare two checkouts by
running this script in each in turn, several rounds.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import arguments, finish  # noqa: E402

COMMAND = ["-m", "mhpsim", "run", "--controller", "3d-2sp", "--size", "10", "10", "10", "--trials", "1"]

LISTENER = r'''
import json, sys, time
from numba.core import event
incl, excl, stack = {}, {}, []
class L(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f.__module__ + ":" + f.__qualname__, time.perf_counter(), 0.0])
    def on_end(self, ev):
        name, t0, child = stack.pop()
        d = time.perf_counter() - t0
        incl[name] = incl.get(name, 0.0) + d
        excl[name] = excl.get(name, 0.0) + d - child
        if stack:
            stack[-1][2] += d
event.register("numba:compile", L())
from mhpsim.cli import main
sys.argv = ["mhpsim"] + ARGS
try:
    main(ARGS)
except SystemExit:
    pass
print("COMPILED " + json.dumps({k: [incl[k], excl[k]] for k in incl}))
'''


def timed(env: dict, args: list[str]) -> tuple[float, float, str]:
    """(wall s, CPU s, stdout) of ``python *args`` in a fresh process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"bench_cold_start: the run failed: {r.stderr.strip().splitlines()[-1:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), r.stdout


def main(argv=None):
    a = arguments(__doc__, argv, repeats=3)
    load0 = os.getloadavg()
    rows, res = [], {"cold": [], "warm": None, "compiled": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.repeats):
            env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / f"cold{i}")}
            wall, cpu, _ = timed(env, COMMAND)
            res["cold"].append({"wall_s": wall, "cpu_s": cpu})
            rows.append(f"cold run {i + 1}: {wall:6.2f} s wall, {cpu:6.2f} s CPU")
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "listened")}
        script = f"ARGS = {COMMAND[2:]!r}\n" + LISTENER
        wall, cpu, out = timed(env, ["-c", script])
        comp = json.loads(out.split("COMPILED ", 1)[1])
        res["compiled"] = {k: {"inclusive_s": v[0], "exclusive_s": v[1]} for k, v in comp.items()}
        rows.append(f"listened cold run: {wall:6.2f} s wall, {cpu:6.2f} s CPU, "
                    f"{sum(v[1] for v in comp.values()):.2f} s compiling; per function (exclusive / inclusive s):")
        for k, (inc, exc) in sorted(comp.items(), key=lambda kv: -kv[1][1]):
            if exc >= 0.05:
                rows.append(f"  {exc:6.2f} {inc:6.2f}  {k}")
        wall, cpu, _ = timed(env, COMMAND)        # the cache the listened run filled
        res["warm"] = {"wall_s": wall, "cpu_s": cpu}
        rows.append(f"warm run: {wall:6.2f} s wall, {cpu:6.2f} s CPU")
    walls = sorted(r["wall_s"] for r in res["cold"])
    rows.insert(0, f"cold start median {walls[len(walls) // 2]:.2f} s wall (min {walls[0]:.2f}, max {walls[-1]:.2f})")
    finish("cold-start benchmark", f"`python {' '.join(COMMAND)}`, {a.repeats} cold runs", load0, rows, res, a.json)


if __name__ == "__main__":
    main()
