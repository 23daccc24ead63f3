"""Goal sensors (SPEC §3).

``d_i = 1`` iff the goal centre is visible from the sensor at the centre of face ``i``:
the segment from the goal to the sensor point (sensor point excluded) does not meet
the robot's occupied set (closed cubes).  Three implementations:

* :func:`visible_box`: the half-space test ``(g - s_i) . n_i > 0`` on external faces,
  exact for box (convex) robots;
* :func:`visible_traversal`: the half-space test followed by a voxel traversal
  (Amanatides & Woo 1987) of the segment through the robot's occupancy grid, for any
  shape, vectorised over all (trial, face) segments at once;
* :func:`visible_bruteforce`: the slab test of every segment against every cube,
  the slow, obvious reference used by the tests.

All take ``g`` as (B, 3) goal positions in the body frame (cm) and return (B, N, 2*dim)
bool arrays, zero on joined faces.
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_NORMALS, FACE_SIGN, Robot


def face_offsets(robot: Robot) -> np.ndarray:
    """(N, 2*dim): s_i . n_i of every module face (body frame, cm)."""
    nf = robot.n_faces
    axis, sign = FACE_AXIS[:nf], FACE_SIGN[:nf]
    return sign * robot.centres[:, axis] + 0.5 * robot.module_size


def halfspace(robot: Robot, g: np.ndarray) -> np.ndarray:
    """(B, N, 2*dim): external face and goal strictly in front of its plane."""
    nf = robot.n_faces
    gn = g[:, FACE_AXIS[:nf]] * FACE_SIGN[:nf]              # (B, 2dim): g . n_i
    front = gn[:, None, :] > face_offsets(robot)[None]      # (B, N, 2dim)
    return front & ~robot.contact[None]


def visible_box(robot: Robot, g: np.ndarray) -> np.ndarray:
    """Exact goal visibility for a box robot (no face can be hidden by another module)."""
    return halfspace(robot, g)


def _lattice_points(robot: Robot, g: np.ndarray) -> np.ndarray:
    return g / robot.module_size + robot.com_lattice


def visible_traversal(robot: Robot, g: np.ndarray) -> np.ndarray:
    """Goal visibility for any shape by a vectorised voxel traversal."""
    front = halfspace(robot, g)
    if robot.is_box:
        return front
    b_idx, m_idx, f_idx = np.nonzero(front)
    if len(b_idx) == 0:
        return front
    blocked = _segments_blocked(robot, m_idx, f_idx, _lattice_points(robot, g)[b_idx])
    out = front.copy()
    out[b_idx[blocked], m_idx[blocked], f_idx[blocked]] = False
    return out


def _segments_blocked(robot: Robot, m_idx, f_idx, goal_l) -> np.ndarray:
    """For segments from the sensor of (module, face) outward to goal_l (lattice units),
    whether the segment meets an occupied cell other than the sensor's own module."""
    occ = robot.occupancy
    ext = np.array(occ.shape)
    normal = FACE_NORMALS[f_idx]
    cell = robot.cells[m_idx]
    p0 = cell + 0.5 + 0.5 * normal                                # sensor point
    dirv = goal_l - p0
    cur = cell + normal                                           # first cell entered
    step = np.sign(dirv).astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(dirv != 0, 1.0 / np.abs(dirv), np.inf)
        nxt = np.where(step > 0, cur + 1, cur)                    # next boundary per axis
        tmax = np.where(dirv != 0, (nxt - p0) / np.where(dirv != 0, dirv, 1.0), np.inf)
    K = len(m_idx)
    blocked = np.zeros(K, dtype=bool)
    alive = np.arange(K)
    for _ in range(int(ext.sum()) + 3):
        if len(alive) == 0:
            break
        c = cur[alive]
        inside = np.all((c >= 0) & (c < ext), axis=1)
        hit = np.zeros(len(alive), dtype=bool)
        hit[inside] = occ[tuple(c[inside].T)]
        blocked[alive[hit]] = True
        tm = tmax[alive]
        ax = np.argmin(tm, axis=1)
        tnext = tm[np.arange(len(alive)), ax]
        keep = inside & ~hit & (tnext <= 1.0)
        alive, ax = alive[keep], ax[keep]
        cur[alive, ax] += step[alive, ax]
        tmax[alive, ax] += inv[alive, ax]
    return blocked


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


def goal_visibility(robot: Robot, g: np.ndarray) -> np.ndarray:
    """(B, N, 2*dim) true goal-sensor readings: fast path for boxes, traversal otherwise."""
    return visible_box(robot, g) if robot.is_box else visible_traversal(robot, g)
