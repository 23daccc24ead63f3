"""Compile the engine's kernels ahead of their first use (``mhpsim compile``).

Numba compiles each kernel the first time it is called and keeps the machine code in its on-disk
cache (docs/performance.md "A first run's compile time"), so a fresh install pays for every kernel
mode once, at the start of the first run that needs it.  This module compiles them all now: one
small call (a 3x3x3 box or the ``cup`` shape, a few steps) of each mode, in ``jobs`` processes,
the longest first.  Useful before timing a first run, in
an image build, or before a test run in which several processes would otherwise compile the same
kernel at once (each compiling it for itself: Numba's cache has no lock).

Nothing here changes a result: the calls are ordinary runs whose outputs are dropped, and a kernel
already in the cache is only loaded.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
import time

import numpy as np


def _box():
    from mhpsim.model.robot import box
    return box((3, 3, 3))


def _params(**kw):
    from mhpsim.model.params import Params
    return Params(**{"distance": 4.0, "duration": 1.0, **kw})


def _run(robot, name, params, **kw):
    from mhpsim import controllers
    from mhpsim.engine.trials import run_trials
    run_trials(robot, controllers.get(name), params, trials=1, seed=0, **kw)


def table():
    """The noise-free table kernel of a static goal (the box's drag)."""
    _run(_box(), "3d-2sp", _params())


def table_moving():
    """The table kernel of a moving goal."""
    _run(_box(), "3d-2sp", _params(goal_motion="linear:0.1"))


def boolean():
    """The Boolean kernel: noise, sight lines of a shape, quasi-static motion, recordings."""
    from mhpsim import controllers
    from mhpsim.engine.trials import rollout
    from mhpsim.model.library import load
    _run(_box(), "3d-2sp", _params(sensor_noise=0.1, actuation_noise=0.1))
    _run(load("cup"), "3d-0sp", _params(distance=10.0, quasi_static=True))
    rollout(_box(), controllers.get("3d-2sp"), _params(), trials=1, seed=0, stride=1)


def central():
    """The centralized controller's kernel."""
    _run(_box(), "centralized", _params(actuation_noise=0.1))


def stateful():
    """The kernel of controllers with state or quorum lines."""
    _run(_box(), "3d-robust", _params(sensor_noise=0.1))


def probes():
    """One control step at given goals (analysis): Boolean, centralized, with state."""
    from mhpsim import controllers
    from mhpsim.engine.probe import control_at
    g = np.array([[0.5, -30.0, 2.0]])
    for name in ("3d-0sp", "centralized", "3d-robust"):
        control_at(_box(), controllers.get(name), g)


def graph():
    """The sensing-graph follower (docs/analysis.md)."""
    from mhpsim import controllers
    from mhpsim.analysis.graph import sensing_graph
    sensing_graph(controllers.get("3d-2sp"), _box(), samples=2)


def envs():
    """The learning environments' step kernels (needs the ``rl`` extra)."""
    try:
        import mhpsim.envs as envs
    except ImportError:
        return "skipped: Gymnasium/PettingZoo not installed (pip install 'mhpsim[rl]')"
    import gymnasium
    env = gymnasium.make(envs.ENV_ID)
    obs, _ = env.reset(seed=0)
    env.step(env.action_space.sample())
    vec = envs.vector_env(num_envs=2)
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    return None


#: every mode, the longest to compile first (measured cold, docs/performance.md)
MODES = {"boolean": boolean, "stateful": stateful, "probes": probes, "central": central, "envs": envs,
         "table": table, "table_moving": table_moving, "graph": graph}


def _compile_one(name: str):
    t = time.perf_counter()
    note = MODES[name]()
    return name, time.perf_counter() - t, note


def compile_all(jobs: int = 1, modes=None, quiet: bool = False) -> dict:
    """Compile ``modes`` (a name or names of :data:`MODES`; default: every one), ``jobs``
    processes at a time; returns {mode: seconds}.  ``jobs`` >= 1."""
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        from mhpsim.errors import MhpsimError
        raise MhpsimError(f"jobs must be an integer >= 1, got {jobs!r}")
    names = list(MODES) if modes is None else [modes] if isinstance(modes, str) else list(modes)
    for n in names:
        if n not in MODES:
            from mhpsim.errors import MhpsimError
            raise MhpsimError(f"unknown mode {n!r} (modes: {', '.join(MODES)})")
    out = {}
    if not names:
        return out
    ctx = multiprocessing.get_context("spawn")     # fresh interpreters: no forked Numba state
    with ctx.Pool(min(jobs, len(names))) as pool:
        for name, secs, note in pool.imap_unordered(_compile_one, names, chunksize=1):
            out[name] = secs
            if not quiet:
                print(f"{name:14s} {secs:6.1f} s" + (f"  ({note})" if note else ""), file=sys.stderr, flush=True)
    return out


def cold_kernels() -> list:
    """The names of the longest-compiling kernels (the Boolean, stateful and centralized trial
    kernels) that have no machine code cached for their present source: their cache indexes are
    read, nothing is compiled or loaded.  Empty where this Numba's cache cannot be read so (the
    kernels then compile at first use, as without this check)."""
    try:
        from mhpsim.engine import kernels, stateful
        found = []
        for name, fn in (("run_boolean", kernels.run_boolean), ("run_stateful", stateful.run_stateful),
                         ("run_central", kernels.run_central)):
            if not fn._cache._cache_file._load_index():
                found.append(name)
        return found
    except Exception:           # another Numba's cache layout, or no cache: no opinion
        return []


#: the modes a reproduction runs (the learning environments are not among them)
REPRODUCE_MODES = tuple(m for m in MODES if m != "envs")


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m mhpsim.engine.warm", description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args(argv)
    compile_all(a.jobs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
