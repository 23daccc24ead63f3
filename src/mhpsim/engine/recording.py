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
from mhpsim.engine.trials import MAX_RECORDING_BYTES, rollout


def record(robot, controller, params, seed: int = 0, trials: int = 1, orientations=None, stride: int = 10,
           max_bytes: int = None) -> dict:
    """Run the trials on the engine, keeping every ``stride``-th step (the arrays above).

    Refused before running when the arrays would exceed ``max_bytes`` (default
    :data:`MAX_RECORDING_BYTES`)."""
    rows, rec = rollout(robot, controller, params, trials=trials, seed=seed, stride=stride,
                        orientations=orientations, max_bytes=max_bytes)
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
    """Write atomically: a temporary file beside ``path``, renamed when complete."""
    from mhpsim.fileio import atomic_output
    with atomic_output(path) as tmp:
        try:
            np.savez_compressed(tmp, **rec)
        except OSError as e:
            raise MhpsimError(f"cannot write {str(path)!r}: {e.strerror}") from None


_ARRAYS = {"t": 1, "valid": 2, "pos": 3, "quat": 3, "vel": 3, "omega": 3, "pumps": 3, "d": 3, "lines": 3,
           "face_module": 1, "face_index": 1, "cells": 2}


def load(path, max_bytes: int = MAX_RECORDING_BYTES) -> dict:
    """Read and check a recording (NPZ, ``allow_pickle=False``: a file cannot run code).

    Every array must be present with the shapes :func:`record` writes and consistent
    with the others; the uncompressed size must be at most ``max_bytes`` (read from the
    archive's directory before anything is decompressed)."""
    import zipfile
    name = str(path)
    if not name.strip():
        raise MhpsimError("recording: empty path")
    try:
        with zipfile.ZipFile(path) as z:
            total = sum(i.file_size for i in z.infolist())
        if total > max_bytes:
            raise MhpsimError(f"recording {name!r} holds {total:,} bytes of arrays; at most {max_bytes:,} are read")
        with np.load(path, allow_pickle=False) as f:
            rec = {k: f[k] for k in f.files}
    except MhpsimError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        msg = getattr(e, "strerror", None) or str(e).splitlines()[0][:100] if str(e) else type(e).__name__
        raise MhpsimError(f"cannot read recording {name!r}: {msg}") from None
    missing = [k for k in ("meta", *_ARRAYS) if k not in rec]
    if missing:
        raise MhpsimError(f"recording {name!r} lacks {', '.join(missing)} (not written by mhpsim run --record?)")
    try:
        meta = json.loads(str(rec["meta"]))
    except (ValueError, RecursionError):
        raise MhpsimError(f"recording {name!r}: its meta data is not valid JSON") from None
    if not isinstance(meta, dict):
        raise MhpsimError(f"recording {name!r}: its meta data is not a JSON object")
    for k, kind in (("controller", str), ("dim", int), ("module_size", (int, float))):
        if not isinstance(meta.get(k), kind) or isinstance(meta.get(k), bool):
            raise MhpsimError(f"recording {name!r}: meta field {k!r} is missing or has the wrong type")
    if meta["dim"] not in (2, 3) or not (1e-6 <= meta["module_size"] <= 1e6):
        raise MhpsimError(f"recording {name!r}: meta dim {meta['dim']!r} or module size {meta['module_size']!r} out of range")
    g = meta.get("goal", [0.0, 0.0, 0.0])
    if not (isinstance(g, list) and len(g) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                        and np.isfinite(v) for v in g)):
        raise MhpsimError(f"recording {name!r}: meta field 'goal' must be 3 finite numbers")
    rec["meta"] = meta
    for k, nd in _ARRAYS.items():
        if rec[k].ndim != nd:
            raise MhpsimError(f"recording {name!r}: {k} has {rec[k].ndim} dimensions, expected {nd}")
    n, T = rec["valid"].shape
    F = len(rec["face_module"])
    want = {"t": (T,), "pos": (n, T, 3), "quat": (n, T, 4), "vel": (n, T, 3), "omega": (n, T, 3),
            "pumps": (n, T, F), "d": (n, T, F), "face_index": (F,)}
    if "goal" in rec:
        want["goal"] = (n, T, 3)
    for k, shape in want.items():
        if rec[k].shape != shape:
            raise MhpsimError(f"recording {name!r}: {k} has shape {rec[k].shape}, expected {shape}")
    if rec["lines"].shape[:2] != (n, T) or rec["cells"].shape[1:] != (3,) or len(rec["cells"]) == 0:
        raise MhpsimError(f"recording {name!r}: lines or cells have the wrong shape")
    for k in ("valid", "pumps", "d", "lines"):
        if rec[k].dtype != np.bool_:
            raise MhpsimError(f"recording {name!r}: {k} must be boolean, got {rec[k].dtype}")
    if not np.issubdtype(rec["cells"].dtype, np.integer) or not np.issubdtype(rec["face_module"].dtype, np.integer) \
            or not np.issubdtype(rec["face_index"].dtype, np.integer):
        raise MhpsimError(f"recording {name!r}: cells and face indices must be integers")
    ok = rec["valid"]
    for k in ("pos", "quat") + (("goal",) if "goal" in rec else ()):
        if not np.all(np.isfinite(rec[k][ok])):
            raise MhpsimError(f"recording {name!r}: {k} has non-finite values at recorded steps")
    if n and not ok.any(axis=1).all():
        raise MhpsimError(f"recording {name!r}: a trial has no recorded step")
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
