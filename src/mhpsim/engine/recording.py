"""Trajectory recording: poses, velocities, pumps, goal readings and lines over time.

``record(robot, controller, params, seed, trials|orientations, stride)`` runs the
trials on the engine (the same trials as ``mhpsim run``) and keeps every ``stride``-th control step.  ``save(path, rec)`` writes an NPZ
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
    goal     (n, T, 3)     the goal's position, world frame, cm (moves with --goal-motion)
    face_module (F,), face_index (F,)   which module and face (0..5) each column is
    cells    (N, 3)        the robot's cells;  meta: a JSON string (controller, dim,
                           module size, parameters, seed, trial indices, goal, rows)
"""
from __future__ import annotations

import json

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.engine.trials import rollout


def record(robot, controller, params, seed: int = 0, trials: int = 1, orientations=None, stride: int = 10) -> dict:
    """Run the trials on the engine, keeping every ``stride``-th step (the arrays above)."""
    rows, rec = rollout(robot, controller, params, trials=trials, seed=seed, stride=stride,
                        orientations=orientations)
    act = robot.ext_active
    T = rec.valid.shape[1]
    out = {"t": np.arange(T) * stride * params.dt, "valid": rec.valid, "pos": rec.pos, "quat": rec.quat,
           "vel": rec.vel, "omega": rec.omega, "pumps": rec.pumps, "d": rec.d, "lines": rec.lines,
           "goal": rec.goal, "face_module": robot.ext_module[act], "face_index": robot.ext_face[act], "cells": robot.cells}
    out["meta"] = json.dumps({"controller": controller.name, "dim": robot.dim, "module_size": robot.module_size,
                              "robot": robot.name, "params": params.as_dict(), "seed": seed, "stride": stride,
                              "goal": [float(v) for v in params.goal_motion.start(params.distance)],
                              "rows": rows})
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
    if "goal" in rec and rec["goal"].shape != rec["pos"].shape:
        raise MhpsimError(f"recording {str(path)!r}: goal has shape {rec['goal'].shape}, expected {rec['pos'].shape}")
    return rec


def goal_at(rec: dict, trial: int, j: int):
    """The goal's position (3,) at recorded step j (recordings before moving goals: the static goal)."""
    if "goal" in rec:
        return rec["goal"][trial, j]
    return rec["meta"]["goal"]


def goal_path(rec: dict, trial: int):
    """(K, 3) the goal's recorded positions in a trial if it moves, else None."""
    if "goal" not in rec:
        return None
    g = rec["goal"][trial][rec["valid"][trial]]
    if len(g) < 2 or np.all(g == g[0]):
        return None
    return g
