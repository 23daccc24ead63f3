"""Trials (docs/model.md "Trials"): start, run to contact or timeout, record.

``run_trials(robot, controller, params, trials=N, seed=S)`` runs trials
``first_trial .. first_trial + N - 1`` on the engine and returns one flat record (a
dict) per trial; :func:`rollout` also returns the strided trajectory.  Each trial's
randomness comes from (seed, trial index) only (:mod:`mhpsim.engine.rng`) and each
trial's arithmetic is its own, so the records are identical whatever the batch size,
chunking, thread count or order, and whether the run is recorded.

One control step, for every unfinished trial:

1. contact check at t = k dt (a finished trial stops);
2. sense (contact bits, goal visibility, noise), wired-OR lines, pumps (noise);
3. pump wrench; drag and integration.
"""
from __future__ import annotations

import math

import numpy as np

from mhpsim import __version__
from mhpsim.engine import oracle, rng
from mhpsim.engine.plan import Plan
from mhpsim.errors import MhpsimError
from mhpsim.memo import remember
from mhpsim.model import rotation as rot
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot
from mhpsim.physics.contact import contact_faces, region

PATHS = ("engine", "oracle")
#: Most trials one call may run (each trial's record takes a few KB as a Python dict).
MAX_TRIALS = 1_000_000
#: Most (trial, waypoint) entries one call may hold (the per-waypoint times of a course).
MAX_WAYPOINT_ENTRIES = 10_000_000


def initial_quaternions(robot: Robot, seed: int, trials: np.ndarray) -> np.ndarray:
    """(B, 4) initial orientations: uniform on SO(3) (2D: uniform heading about X3)."""
    if robot.dim == 3:
        return rot.from_uniforms(rng.uniforms(seed, trials, 0, rng.INIT, 3))
    u = rng.uniforms(seed, trials, 0, rng.INIT, 1)[:, 0]
    return rot.from_heading(2 * np.pi * u - np.pi)


def check_orientations(robot: Robot, orientations) -> np.ndarray:
    """Validate user orientations: quaternions (3D) or headings in radians (2D)."""
    try:
        arr = np.asarray(orientations, dtype=float)
    except (TypeError, ValueError):
        raise MhpsimError(f"orientations must be numbers, got {orientations!r}") from None
    if robot.dim == 2:
        arr = arr.reshape(-1)
        if not np.all(np.isfinite(arr)):
            raise MhpsimError(f"orientation heading must be finite, got {arr[~np.isfinite(arr)][0]!r}")
        return rot.from_heading(arr)
    if arr.size % 4 or arr.size == 0:
        raise MhpsimError(f"3D orientations are quaternions w,x,y,z (4 numbers each), got {arr.size} numbers")
    arr = arr.reshape(-1, 4)
    for q in arr:
        if not np.all(np.isfinite(q)):
            raise MhpsimError(f"orientation {','.join(f'{v:g}' for v in q)} has non-finite components")
        scale = np.abs(q).max()
        if scale < 1e-150 or not np.isfinite(np.linalg.norm(q / scale)):
            raise MhpsimError(f"orientation {','.join(f'{v:g}' for v in q)} is not a rotation (zero quaternion)")
    arr = arr / np.abs(arr).max(axis=1, keepdims=True)
    return rot.normalise(arr)


def _count(name, v, lo=1):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= int(v) <= MAX_TRIALS:
        raise MhpsimError(f"{name} must be an integer in [{lo}, {MAX_TRIALS}], got {v!r}")
    return int(v)


def check_threads(threads):
    """``threads`` as given (None: all cores) or a one-line error naming it."""
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= 1024:
        raise MhpsimError(f"threads must be None or an integer in [1, 1024], got {threads!r}")
    return int(threads)


def _start(robot, params, seed, trials, orientations, first_trial):
    if not isinstance(robot, Robot):
        raise MhpsimError(f"robot must be a mhpsim robot (mhpsim.box or mhpsim.shape), got {type(robot).__name__}")
    seed = rng.check_seed(seed)
    if isinstance(first_trial, bool) or not isinstance(first_trial, (int, np.integer)) or not 0 <= first_trial < 2**62:
        raise MhpsimError(f"first trial index must be a non-negative integer, got {first_trial!r}")
    if orientations is not None:
        q0 = check_orientations(robot, orientations)
        n = len(q0)
        _count("number of orientations", n)
        idx = np.arange(first_trial, first_trial + n, dtype=np.int64)
    else:
        n = _count("trials", trials)
        idx = np.arange(first_trial, first_trial + n, dtype=np.int64)
        q0 = initial_quaternions(robot, seed, idx)
    W = len(params.goal_motion.waypoints)
    if n * W > MAX_WAYPOINT_ENTRIES:
        raise MhpsimError(f"{n} trials x {W} waypoints = {n * W:,} waypoint times exceed the {MAX_WAYPOINT_ENTRIES:,} "
                          "one call may hold; run fewer trials per call (first_trial=...)")
    return seed, idx, q0


_PLANS: dict = {}


def plan_for(robot: Robot, controller, params: Params) -> Plan:
    """The engine plan for (robot, controller, params), cached for the last few triples."""
    key = (id(robot), id(controller), params)
    hit = _PLANS.get(key)
    if hit is not None and hit.robot is robot and hit.controller is controller:
        return hit
    return remember(_PLANS, key, Plan(robot, controller, params), 16)


def _which_path(params: Params, path: str) -> str:
    if path not in PATHS:
        raise MhpsimError(f"path must be one of {', '.join(PATHS)}, got {path!r}")
    return path


def simulate(robot: Robot, controller, params: Params, seed: int, idx: np.ndarray, q0: np.ndarray,
             threads: int | None = None, stride: int = 0, path: str = "engine", faces: bool = True):
    """(outcome arrays dict, recording or None, path used) for trials ``idx`` from ``q0``; a
    recording (``stride`` > 0) has each face's pump and reading only with ``faces``."""
    path = _which_path(params, path)
    if path == "oracle":
        if stride:
            raise MhpsimError("recordings come from the engine (path 'engine')")
        return oracle.run(robot, controller, params, seed, idx, q0), None, path
    plan = plan_for(robot, controller, params)
    out, rec = plan.run(seed, idx, q0, threads, stride, faces)
    if (out.status == 2).any():
        raise MhpsimError("quasi-static motion: the terminal twist did not converge")
    if out.status.any():
        raise MhpsimError(f"simulation became non-finite (drag {params.drag!r}, dt {params.dt!r}); "
                          "choose a smaller --dt")
    return out._asdict(), (rec if stride else None), path


def _records(robot, controller, params, seed, idx, q0, res, path, substeps) -> list[dict]:
    dt = params.dt
    common = {
        "controller": controller.name,
        "controller_uses_sensors": bool(controller.uses_sensors),
        "dim": robot.dim,
        "robot": robot.name,
        "modules": robot.n_modules,
        "module_size": robot.module_size,
        **params.as_dict(),
        "substeps_used": substeps,
        "path": path,
        "version": __version__,
    }
    course = params.goal_motion.kind == "waypoints"
    n_goals = len(params.goal_motion.waypoints) if course else 1
    rows = []
    for i in range(len(idx)):
        reached = bool(res["reached"][i])
        faces = contact_faces(robot, res["final_g"][i]) if reached else []
        time = float(round(int(res["done_step"][i]) * dt, 9)) if reached else None
        if course:      # the engine decided which touches were by face 1 (docs/model.md "Moving goals")
            steps = [int(k) for k in res["goal_steps"][i] if k >= 0]
            success = len(steps) == n_goals
            goal_times = [float(round(k * dt, 9)) for k in steps]
        else:
            success = bool(reached and 1 in faces)
            goal_times = [time] if success else []
        rows.append({
            "trial": int(idx[i]),
            "seed": int(seed),
            "q0": [float(v) for v in q0[i]],
            "success": success,
            "reached": reached,
            "time": time,
            "contact_faces": faces,
            "contact_region": region(faces) if reached else None,
            "pump_seconds": float(int(res["pump_count"][i]) * dt),
            "final_distance": float(res["final_dist"][i]),
            "waypoints_reached": len(goal_times),
            "waypoint_times": goal_times,
            **common,
        })
    return rows


def run_trials(robot: Robot, controller, params: Params | None = None, trials: int = 10, seed: int = 0,
               orientations=None, first_trial: int = 0, batch_size: int | None = None,
               path: str = "engine", threads: int | None = None) -> list[dict]:
    """Run trials and return one flat record per trial (docs/model.md "Trials").

    ``orientations`` (optional): one initial quaternion (3D) or heading (2D) per trial;
    then ``trials`` is ignored.  ``batch_size`` splits the work into chunks; the result
    is identical for every batch size.  ``path``: ``"engine"`` (the compiled engine) or
    ``"oracle"`` (the NumPy test oracle, :mod:`mhpsim.engine.oracle`; slow).
    ``threads``: threads of the engine (results do not depend on it).
    """
    params = params or Params()
    if not isinstance(params, Params):
        raise MhpsimError(f"params must be a mhpsim.Params, got {type(params).__name__}")
    seed, idx, q0 = _start(robot, params, seed, trials, orientations, first_trial)
    threads = check_threads(threads)
    n = len(idx)
    bs = n if batch_size is None else _count("batch size", batch_size)
    rows = []
    used, substeps = path, None
    for a in range(0, n, bs):
        res, _, used = simulate(robot, controller, params, seed, idx[a:a + bs], q0[a:a + bs], threads, 0, path)
        substeps = plan_for(robot, controller, params).substeps if used == "engine" else None
        if substeps is None:
            from mhpsim.physics.dynamics import auto_substeps
            substeps = auto_substeps(robot, params)
        rows += _records(robot, controller, params, seed, idx[a:a + bs], q0[a:a + bs], res, used, substeps)
    return rows


#: Largest recording one call may allocate, bytes (``max_bytes`` overrides it).
MAX_RECORDING_BYTES = 2 << 30


def recording_bytes(n_trials: int, n_steps: int, stride: int, n_faces: int, n_lines: int) -> int:
    """Bytes of a recording's arrays: n trials x T steps x (16 floats + F + F + M bools + 1)."""
    T = n_steps // stride + 1
    return n_trials * T * (16 * 8 + 2 * n_faces + n_lines + 1)


def rollout(robot: Robot, controller, params: Params | None = None, trials: int = 1, seed: int = 0,
            stride: int = 10, orientations=None, first_trial: int = 0, threads: int | None = None,
            max_bytes: int | None = None, faces: bool = True):
    """Run trials on the engine and keep every ``stride``-th control step.

    Returns ``(rows, rec)``: one record per trial and the recording
    (:class:`mhpsim.engine.plan.Rec`: ``valid (n, T)``, ``pos (n, T, 3)``, ``quat (n, T, 4)``,
    ``vel (n, T, 3)``, ``omega (n, T, 3)``, ``pumps (n, T, F)``, ``d (n, T, F)``,
    ``lines (n, T, M)``; T = n_steps // stride + 1).  The records are identical to
    :func:`run_trials`' for the same arguments.  Without ``faces`` the recording is of poses only
    (F = 0: ``pumps`` and ``d`` have no columns), and costs what an unrecorded run costs per step
    (a recording of every face evaluates each face every recorded step).  A recording larger than ``max_bytes``
    (default :data:`MAX_RECORDING_BYTES`, 2 GiB) is refused before anything runs.
    """
    params = params or Params()
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or not 1 <= stride <= params.n_steps + 1:
        raise MhpsimError(f"stride must be an integer in [1, {params.n_steps + 1}], got {stride!r}")
    seed, idx, q0 = _start(robot, params, seed, trials, orientations, first_trial)
    threads = check_threads(threads)
    limit = MAX_RECORDING_BYTES if max_bytes is None else max_bytes
    need = recording_bytes(len(idx), params.n_steps, int(stride), int(robot.ext_active.sum()) if faces else 0,
                           controller.num_lines)
    if need > limit:
        raise MhpsimError(f"the recording would take {need / 2**30:.3g} GiB ({len(idx)} trials x "
                          f"{params.n_steps // stride + 1} steps); the limit is {limit / 2**30:.3g} GiB "
                          "(max_bytes): record fewer trials or every K-th step (--record-stride K)")
    res, rec, used = simulate(robot, controller, params, seed, idx, q0, threads, int(stride), faces=bool(faces))
    plan = plan_for(robot, controller, params)
    return _records(robot, controller, params, seed, idx, q0, res, used, plan.substeps), rec


# ---------------------------------------------------------------- summaries
def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval for k successes in n trials."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def summarise(rows: list[dict]) -> dict:
    n = len(rows)
    k = sum(r["success"] for r in rows)
    reached = sum(r["reached"] for r in rows)
    times = sorted(r["time"] for r in rows if r["success"])
    lo, hi = wilson(k, n)
    return {
        "trials": n,
        "success": k,
        "success_rate": k / n if n else float("nan"),
        "success_ci95": (lo, hi),
        "reached": reached,
        "reached_rate": reached / n if n else float("nan"),
        "median_time_success": float(np.median(times)) if times else None,
        "mean_pump_seconds": float(np.mean([r["pump_seconds"] for r in rows])) if n else None,
    }
