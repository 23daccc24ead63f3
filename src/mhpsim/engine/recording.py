"""Trajectory recording: poses, velocities, pumps, goal readings and lines over time.

``record(robot, controller, params, seed, trials|orientations, stride)`` runs the
trials and keeps every ``stride``-th control step.  ``save(path, rec)`` writes an NPZ
file (no pickles) with these arrays, n trials by T recorded steps:

    t        (T,)          time of each recorded step, s
    valid    (n, T)  bool  the trial was still running at that step
    pos      (n, T, 3)     centre of mass, world frame, cm
    quat     (n, T, 4)     orientation (w, x, y, z), body -> world
    vel      (n, T, 3)     velocity, world frame, cm/s
    omega    (n, T, 3)     angular velocity, body frame, rad/s
    pumps    (n, T, F)     pump state of each actuated external face (after noise)
    d        (n, T, F)     goal reading of each actuated external face
    lines    (n, T, M)     power-line states
    face_module (F,), face_index (F,)   which module and face (0..5) each column is
    cells    (N, 3)        the robot's cells;  meta: a JSON string (controller, dim,
                           module size, parameters, seed, trial indices, goal, rows)
"""
from __future__ import annotations

import json

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.engine.trials import Setup, check_orientations, initial_quaternions, run_batch


def record(robot, controller, params, seed: int = 0, trials: int = 1, orientations=None, stride: int = 10,
           path: str = "auto") -> dict:
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise MhpsimError(f"record stride must be a positive integer, got {stride!r}")
    setup = Setup(robot, controller, params, path)
    if orientations is not None:
        q0 = check_orientations(robot, orientations)
    else:
        q0 = initial_quaternions(robot, seed, np.arange(trials))
    n = len(q0)
    idx = np.arange(n)
    T = params.n_steps // stride + 1
    act = robot.ext_active
    F, M = int(act.sum()), controller.num_lines
    out = {
        "t": np.arange(T) * stride * params.dt, "valid": np.zeros((n, T), bool),
        "pos": np.full((n, T, 3), np.nan), "quat": np.full((n, T, 4), np.nan),
        "vel": np.full((n, T, 3), np.nan), "omega": np.full((n, T, 3), np.nan),
        "pumps": np.zeros((n, T, F), bool), "d": np.zeros((n, T, F), bool), "lines": np.zeros((n, T, M), bool),
    }

    def capture(k, slots, state, info):
        if k % stride:
            return
        j = k // stride
        out["valid"][slots, j] = True
        out["pos"][slots, j], out["quat"][slots, j] = state.pos, state.quat
        out["vel"][slots, j], out["omega"][slots, j] = state.vel, state.omega
        out["pumps"][slots, j], out["d"][slots, j] = info["pumps"], info["d"]
        out["lines"][slots, j] = info["lines"]

    rows = run_batch(setup, seed, idx, q0, capture=capture)
    out["face_module"], out["face_index"] = robot.ext_module[act], robot.ext_face[act]
    out["cells"] = robot.cells
    out["meta"] = json.dumps({"controller": controller.name, "dim": robot.dim, "module_size": robot.module_size,
                              "robot": robot.name, "params": params.as_dict(), "seed": seed, "stride": stride,
                              "goal": [params.distance, 0.0, 0.0], "rows": rows})
    return out


def save(path, rec: dict) -> None:
    try:
        np.savez_compressed(path, **rec)
    except OSError as e:
        raise MhpsimError(f"cannot write {str(path)!r}: {e.strerror}") from None


def load(path) -> dict:
    """Read a recording (NPZ, ``allow_pickle=False``: a file cannot run code)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            rec = {k: f[k] for k in f.files}
    except (OSError, ValueError) as e:
        raise MhpsimError(f"cannot read recording {str(path)!r}: {e}") from None
    rec["meta"] = json.loads(str(rec["meta"]))
    return rec
