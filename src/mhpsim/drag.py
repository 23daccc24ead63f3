"""Quadratic drag on the exposed faces (SPEC §6).

For each external face f (centre r_f, outward normal n_f, area A, body frame) moving
through the fluid with u_f = v + omega x r_f: if u_f . n_f > 0 the face advances and
receives F_f = -1/2 rho c_d A (u_f . n_f) u_f at r_f.  Rotational drag emerges from
the faces; there is no added mass and no interaction between modules.
"""
from __future__ import annotations

import numpy as np

from .lattice import FACE_AXIS, FACE_SIGN, RHO, Robot
from .rotation import cross


def face_velocities(robot: Robot, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, F, 3): velocity of each external face centre, body frame."""
    r = robot.ext_centre[None]
    return v[:, None, :] + cross(omega[:, None, :], r)


def drag_wrench(robot: Robot, drag: float, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, 6) body-frame drag force and torque for body-frame v, omega (B, 3)."""
    u = face_velocities(robot, v, omega)
    axis, sign = FACE_AXIS[robot.ext_face], FACE_SIGN[robot.ext_face]
    un = u[:, np.arange(len(axis)), axis] * sign                  # (B, F): u . n
    coef = np.where(un > 0, (-0.5 * RHO * drag * robot.face_area) * un, 0.0)
    force = coef[:, :, None] * u
    torque = cross(robot.ext_centre[None], force)
    return np.concatenate([force.sum(axis=1), torque.sum(axis=1)], axis=1)
