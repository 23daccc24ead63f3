"""Quadratic drag on the exposed faces (SPEC §6).

For each external face f (centre r_f, outward normal n_f, area A, body frame) moving
through the fluid with u_f = v + omega x r_f: if u_f . n_f > 0 the face advances and
receives F_f = -1/2 rho c_d A (u_f . n_f) u_f at r_f.  Rotational drag emerges from
the faces; there is no added mass and no interaction between modules.

Two implementations of the same sum:

* :func:`drag_wrench_reference`: face by face, literally the formula above;
* :func:`drag_wrench`: the same sum regrouped by moments.  With a_f = -1/2 rho c_d A
  max(u_f . n_f, 0), the force is  sum a_f u_f = S0 v + omega x S1  and the torque
  sum a_f r_f x u_f = S1 x v + omega tr(S2) - S2 omega,  where S0 = sum a_f,
  S1 = sum a_f r_f, S2 = sum a_f r_f r_f^T.  Equal to the reference up to rounding
  (the tests check 1e-9 relative).  Its sums over faces use :func:`mhpsim.sums.firstsum`,
  so every trial's drag is bit-for-bit the same whatever the batch size.
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, RHO, Robot
from mhpsim.model.rotation import cross
from mhpsim.engine.sums import firstsum, lastsum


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


def _face_tables(robot: Robot):
    """Per-face constants of the moment form (cached on the robot object)."""
    cache = robot.__dict__.get("_drag_tables")
    if cache is None:
        f = robot.ext_face
        a = FACE_AXIS[f]
        a1, a2 = (a + 1) % 3, (a + 2) % 3
        r = robot.ext_centre
        idx = np.arange(len(f))
        sgn = FACE_SIGN[f].astype(float)
        # u . n = sign * (v_a + w_a1 r_a2 - w_a2 r_a1)
        sr2 = (sgn * r[idx, a2])[:, None]
        sr1 = (sgn * r[idx, a1])[:, None]
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        moments = np.stack([np.ones_like(x), x, y, z, x * x, y * y, z * z, x * y, x * z, y * z], axis=1)  # (F, 10)
        cache = (a, a1, a2, sgn[:, None], sr1, sr2, moments[:, :, None])
        robot.__dict__["_drag_tables"] = cache
    return cache


def drag_wrench(robot: Robot, drag: float, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(B, 6) body-frame drag force and torque (moment form, see module docstring)."""
    a, a1, a2, sgn, sr1, sr2, moments = _face_tables(robot)
    vT, wT = v.T, omega.T
    un = sgn * vT[a] + wT[a1] * sr2 - wT[a2] * sr1                      # (F, B)
    coef = np.maximum(un, 0.0) * (-0.5 * RHO * drag * robot.face_area)
    m = firstsum(coef[:, None, :] * moments)                            # (10, B)
    s0, s1 = m[0], m[1:4].T
    xx, yy, zz, xy, xz, yz = m[4], m[5], m[6], m[7], m[8], m[9]
    wx, wy, wz = omega[:, 0], omega[:, 1], omega[:, 2]
    trace = xx + yy + zz
    s2w = np.stack([xx * wx + xy * wy + xz * wz, xy * wx + yy * wy + yz * wz, xz * wx + yz * wy + zz * wz], axis=1)
    force = s0[:, None] * v + cross(omega, s1)
    torque = cross(s1, v) + trace[:, None] * omega - s2w
    return np.concatenate([force, torque], axis=1)
