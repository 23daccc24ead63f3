"""Goal contact (docs/model.md "Trials"): contact faces and region of a finished trial.

The distance test itself is the engine's (:func:`mhpsim.engine.kernels.goal_distance_near`);
the oracle has its own (:func:`mhpsim.engine.oracle.distance`)."""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, Robot

REGIONS = {1: "face", 2: "edge", 3: "corner"}


def closest_point(robot: Robot, g: np.ndarray) -> np.ndarray:
    """Closest point of the robot to one goal centre g (3,), body frame."""
    half = 0.5 * robot.module_size
    c = robot.centres
    p = np.clip(g[None], c - half, c + half)
    return p[np.argmin(((p - g) ** 2).sum(axis=1))]


def contact_faces(robot: Robot, g: np.ndarray) -> list[int]:
    """Face numbers (1..2*dim) of the robot's outer faces that contain the closest point.

    If the goal centre lies inside the robot (it cannot at the default step sizes) the
    face whose plane is nearest is reported.
    """
    p = closest_point(robot, g)
    s = robot.module_size
    tol = 1e-9 * max(1.0, float(np.abs(robot.half_extent).max()))
    act = robot.ext_active
    r, f = robot.ext_centre[act], robot.ext_face[act]
    axis, sign = FACE_AXIS[f], FACE_SIGN[f]
    off = p[None] - r
    on_plane = np.abs(off[np.arange(len(f)), axis]) <= tol
    within = np.all(np.abs(off) <= 0.5 * s + tol, axis=1)
    outside = (g[axis] - r[np.arange(len(f)), axis]) * sign >= -tol
    faces = sorted({int(x) + 1 for x in f[on_plane & within & outside]})
    if not faces:
        depth = (g[None, :][:, axis] - r[np.arange(len(f)), axis]) * sign   # (1, F) signed
        dist_face = np.abs(depth[0]) + np.linalg.norm(np.where(np.arange(3)[None] == axis[:, None], 0, off), axis=1)
        faces = [int(f[np.argmin(dist_face)]) + 1]
    return faces


def region(faces: list[int]) -> str:
    return REGIONS.get(len(faces), "corner")
