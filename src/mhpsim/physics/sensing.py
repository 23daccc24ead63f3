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
    somewhere in (0, 1].  Vectorised over trials x sensors x cubes, a few sensor modules and
    trials at a time (about 2^16 slab intervals per array, which keeps the arrays in cache and
    their size independent of the robot's: one module's 2*dim x N x 3 at least).
    """
    B, N, nf = len(g), robot.n_modules, robot.n_faces
    out = np.zeros((B, N, nf), dtype=bool)
    gl = _lattice_points(robot, g)
    lo = robot.cells.astype(float)[None, None, :, :]                  # (1, 1, N, 3) cubes
    hi = lo + 1.0
    p0 = (robot.cells[:, None, :] + 0.5 + 0.5 * FACE_NORMALS[None, :nf, :])[:, :, None, :]  # (N, nf, 1, 3)
    per_module = nf * N * 3
    mods = max(1, min(N, (1 << 16) // per_module))
    with np.errstate(divide="ignore", invalid="ignore"):
        for m in range(0, N, mods):
            pm = p0[m:m + mods]                                           # (M, nf, 1, 3) sensor points
            to_lo, to_hi = lo - pm, hi - pm                               # (M, nf, N, 3)
            inslab = (pm >= lo) & (pm <= hi)                              # where a direction is 0
            flat_lo, flat_hi = np.where(inslab, -np.inf, np.inf), np.where(inslab, np.inf, -np.inf)
            chunk = max(1, min(B, (1 << 16) // (len(pm) * per_module)))
            for s in range(0, B, chunk):
                dirv = (gl[s:s + chunk, None, None, :] - pm[None, :, :, 0, :])[:, :, :, None, :]  # (C, M, nf, 1, 3)
                t1, t2 = to_lo / dirv, to_hi / dirv
                moving = dirv != 0
                tlo = np.where(moving, np.minimum(t1, t2), flat_lo)       # (C, M, nf, N, 3)
                thi = np.where(moving, np.maximum(t1, t2), flat_hi)
                enter = np.maximum(np.maximum(tlo[..., 0], tlo[..., 1]), tlo[..., 2])   # (C, M, nf, N)
                leave = np.minimum(np.minimum(thi[..., 0], thi[..., 1]), thi[..., 2])
                meets = ((enter <= leave) & (leave > 0) & (enter <= 1)).any(axis=-1)
                out[s:s + chunk, m:m + mods] = ~meets & ~robot.contact[m:m + mods]
    return out
