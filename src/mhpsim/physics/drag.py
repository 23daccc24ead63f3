"""Quadratic drag on the exposed faces (docs/model.md §6).

For each external face f (centre r_f, outward normal n_f, area A, body frame) moving
through the fluid with u_f = v + omega x r_f: if u_f . n_f > 0 the face advances and
receives F_f = -1/2 rho c_d A (u_f . n_f) u_f at r_f.  Rotational drag emerges from
the faces; there is no added mass and no interaction between modules.

* :func:`drag_wrench_reference`: face by face, literally the formula above (the
  oracle's; also the quasi-static solver's, which runs on the oracle);
* :func:`drag_wrench`: the engine's definition (:func:`mhpsim.engine.kernels.drag_wrench`,
  moments summed in closed form over face rectangles) called from NumPy, for set-up
  computations such as the step-stability check.  Equal to the reference up to
  rounding (the tests check 1e-9 relative).
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, RHO, Robot
from mhpsim.model.rotation import cross
from mhpsim.engine.sums import lastsum


def face_velocities(robot: Robot, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, F, 3): velocity of each external face centre, body frame."""
    r = robot.ext_centre[None]
    return v[:, None, :] + cross(omega[:, None, :], r)


def drag_wrench_reference(robot: Robot, drag: float, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, 6) body-frame drag force and torque for body-frame v, omega (B, 3)."""
    u = face_velocities(robot, v, omega)
    axis, sign = FACE_AXIS[robot.ext_face], FACE_SIGN[robot.ext_face]
    un = u[:, np.arange(len(axis)), axis] * sign                  # (B, F): u . n
    coef = np.where(un > 0, (-0.5 * RHO * drag * robot.face_area) * un, 0.0)
    force = coef[:, :, None] * u
    torque = cross(robot.ext_centre[None], force)
    return lastsum(np.swapaxes(np.concatenate([force, torque], axis=2), 1, 2))


def drag_wrench(robot: Robot, drag: float, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, 6) body-frame drag force and torque by the engine's closed form (one definition:
    :func:`mhpsim.engine.kernels.drag_wrench` on the robot's face rectangles; for a robot without
    drag columns, a box, :func:`~mhpsim.engine.kernels.box_drag_wrench`, the same sums)."""
    from mhpsim.engine import kernels
    from mhpsim.engine.plan import drag_rectangles, new_drag_memo
    tables = drag_rectangles(robot)._replace(dcoef=float(-0.5 * RHO * drag * robot.face_area))
    memo = new_drag_memo(tables)
    v = np.atleast_2d(np.asarray(v, float))
    omega = np.atleast_2d(np.asarray(omega, float))
    out = np.zeros((len(v), 6))
    fn = kernels.box_drag_wrench if tables.col_ptr[-1] == 0 else kernels.drag_wrench
    for b in range(len(v)):
        out[b] = fn(tables, memo, *(float(c) for c in v[b]), *(float(c) for c in omega[b]))
    return out
