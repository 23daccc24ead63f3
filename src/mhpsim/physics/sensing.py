"""Goal sensors (docs/model.md §3).

``d_i = 1`` iff the goal centre is visible from the sensor at the centre of face ``i``:
the segment from the goal to the sensor point (sensor point excluded) does not meet
the robot's occupied set (closed cubes).

The engine's definition is compiled: the half-space test per plane rank and a voxel
traversal (Amanatides & Woo 1987) of the faces that can be occluded at all
(:mod:`mhpsim.engine.plan`, :func:`mhpsim.engine.kernels.sight_blocked`).  Here:

* :func:`face_offsets`: s_i . n_i of every module face (the plane of each face);
* :func:`visible_bruteforce`: the slab test of every segment against every cube,
  the slow, obvious oracle used by the tests.  It takes ``g`` as (B, 3) goal
  positions in the body frame (cm) and returns (B, N, 2*dim) bool, zero on joined faces.
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_NORMALS, FACE_SIGN, Robot


def face_offsets(robot: Robot) -> np.ndarray:
    """(N, 2*dim): s_i . n_i of every module face (body frame, cm)."""
    nf = robot.n_faces
    axis, sign = FACE_AXIS[:nf], FACE_SIGN[:nf]
    return sign * robot.centres[:, axis] + 0.5 * robot.module_size


def _lattice_points(robot: Robot, g: np.ndarray) -> np.ndarray:
    return g / robot.module_size + robot.com_lattice


def visible_bruteforce(robot: Robot, g: np.ndarray) -> np.ndarray:
    """Reference: slab test of each sensor-goal segment against every closed cube.

    The segment is ``p0 + t (g - p0)`` for ``t`` in (0, 1] (``t = 0``, the sensor point
    itself, is excluded); it meets cube ``[lo, lo + 1]^3`` iff the slab intervals overlap
    somewhere in (0, 1].  Loops over trials; vectorised over sensors x cubes.
    """
    B, N, nf = len(g), robot.n_modules, robot.n_faces
    out = np.zeros((B, N, nf), dtype=bool)
    gl = _lattice_points(robot, g)
    lo = robot.cells.astype(float)[None, None, :, :]                  # (1, 1, N, 3) cubes
    hi = lo + 1.0
    p0 = (robot.cells[:, None, :] + 0.5 + 0.5 * FACE_NORMALS[None, :nf, :])[:, :, None, :]  # (N, nf, 1, 3)
    for b in range(B):
        dirv = gl[b] - p0
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - p0) / dirv
            t2 = (hi - p0) / dirv
        inslab = (p0 >= lo) & (p0 <= hi)
        tlo = np.where(dirv != 0, np.minimum(t1, t2), np.where(inslab, -np.inf, np.inf))
        thi = np.where(dirv != 0, np.maximum(t1, t2), np.where(inslab, np.inf, -np.inf))
        enter, leave = tlo.max(axis=-1), thi.min(axis=-1)            # (N, nf, N)
        meets = ((enter <= leave) & (leave > 0) & (enter <= 1)).any(axis=-1)
        out[b] = ~meets & ~robot.contact
    return out
