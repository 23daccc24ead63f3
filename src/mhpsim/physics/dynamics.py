"""Rigid-body state and time stepping (docs/model.md §7).

``step(robot, params, state, thrust)`` is a pure function: it returns the state one
control period later, with the pumps' body-frame wrench ``thrust`` held fixed and
drag recomputed at every (sub-)step.  The default (one sub-step) is exactly docs/model.md §7:

    v += dt R(q) F / m
    w += dt I^-1 (tau - w x I w)
    x += dt v
    q  = normalise(q ⊗ (1, dt w / 2))

2D robots use the same update with the out-of-plane force and torque components set
to zero, so a 2D robot and its one-layer 3D twin follow the same trajectory.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mhpsim.model import rotation as rot
from mhpsim.physics.drag import drag_wrench, drag_wrench_reference
from mhpsim.errors import MhpsimError
from mhpsim.memo import remember
from mhpsim.model.robot import FACE_NORMALS, Robot
from mhpsim.model.params import MAX_SUBSTEPS, Params


@dataclass(frozen=True)
class State:
    """Batched rigid-body state; the leading axis is the trial.

    pos   : (B, 3) centre-of-mass position, world frame, cm
    vel   : (B, 3) centre-of-mass velocity, world frame, cm/s
    quat  : (B, 4) unit quaternion (w, x, y, z), body -> world
    omega : (B, 3) angular velocity, body frame, rad/s
    """

    pos: np.ndarray
    vel: np.ndarray
    quat: np.ndarray
    omega: np.ndarray

    @classmethod
    def at_rest(cls, quat: np.ndarray) -> "State":
        quat = np.asarray(quat, dtype=float)
        z = np.zeros((len(quat), 3))
        return cls(z.copy(), z.copy(), quat.copy(), z.copy())

    def __len__(self) -> int:
        return len(self.pos)

    def take(self, idx) -> "State":
        return State(self.pos[idx], self.vel[idx], self.quat[idx], self.omega[idx])

    @property
    def rot(self) -> np.ndarray:
        """(B, 3, 3) rotation matrices, body -> world."""
        return rot.matrix(self.quat)

    def body_velocity(self) -> np.ndarray:
        """(B, 3) centre-of-mass velocity in the body frame."""
        return rot.apply_t(self.rot, self.vel)

    def kinetic_energy(self, robot: Robot) -> np.ndarray:
        """(B,) translational plus rotational kinetic energy, erg."""
        Iw = rot.apply_const(robot.inertia, self.omega)
        return 0.5 * robot.mass * (self.vel**2).sum(1) + 0.5 * (self.omega * Iw).sum(1)


def _planar(w: np.ndarray) -> np.ndarray:
    w = w.copy()
    w[:, 2] = 0.0
    w[:, 3:5] = 0.0
    return w


def step(robot: Robot, params: Params, state: State, thrust: np.ndarray, substeps: int = 1,
         drag_fn=drag_wrench_reference, R: np.ndarray | None = None) -> State:
    """Advance ``state`` by one control period ``params.dt`` with pump wrench ``thrust`` (B, 6).

    ``drag_fn`` is :func:`mhpsim.drag.drag_wrench_reference` (face by face, the default)
    or :func:`mhpsim.drag.drag_wrench` (the same sum in moment form, faster).
    ``R``: the rotation matrices of ``state.quat`` if the caller already has them.
    """
    h = params.dt / substeps
    x, v, q, w = state.pos, state.vel, state.quat, state.omega
    inv_m, I, I_inv = 1.0 / robot.mass, robot.inertia, robot.inertia_inv
    for i in range(substeps):
        if i or R is None:
            R = rot.matrix(q)
        wrench = thrust + drag_fn(robot, params.drag, rot.apply_t(R, v), w)
        if robot.dim == 2:
            wrench = _planar(wrench)
        force, torque = wrench[:, :3], wrench[:, 3:]
        v = v + h * inv_m * rot.apply(R, force)
        w = w + h * rot.apply_const(I_inv, torque - rot.cross(w, rot.apply_const(I, w)))
        x = x + h * v
        half = np.concatenate([np.ones((len(w), 1)), 0.5 * h * w], axis=1)
        q = rot.normalise(rot.multiply(q, half))
    return State(x, v, q, w)


# ---------------------------------------------------------------- stability
def stiffness(robot: Robot, params: Params) -> float:
    """Largest dt * (d drag / d speed) / inertia over the motions the pumps can drive.

    For translation along each +-Xj and each diagonal direction, and for rotation about
    each axis, the speed is the terminal speed under the largest thrust the external
    pumps can produce in that direction; the drag there is quadratic, so its derivative
    is 2 * drag / speed.  Explicit Euler on dv/dt = -k v is monotone for dt k <= 1.

    A function of the robot, the drag coefficient and dt alone: remembered on the (immutable)
    robot per (drag, dt), up to ``_STIFFNESS_KEPT`` pairs (a study's noise levels share one).
    """
    if params.drag == 0:
        return 0.0
    memo = robot.__dict__.setdefault("_stiffness", {})
    key = (float(params.drag), float(params.dt))
    hit = memo.get(key)
    if hit is None:
        hit = remember(memo, key, _stiffness(robot, params), _STIFFNESS_KEPT)
    return hit


#: (drag, dt) pairs whose stiffness a robot remembers
_STIFFNESS_KEPT = 64


def _stiffness(robot: Robot, params: Params) -> float:
    """:func:`stiffness`, computed."""
    act = robot.ext_active
    n, r = robot.ext_normal[act], robot.ext_centre[act]
    fp = params.thrust(robot)
    lin = -fp * n
    ang = rot.cross(r, lin)
    dirs = [FACE_NORMALS[i].astype(float) for i in range(2 * robot.dim)]
    if robot.dim == 3:
        dirs += [np.array([a, b, c]) / math.sqrt(3) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
    motions = []                                       # (direction, kind, thrust) the pumps can drive
    for e in dirs:
        for kind in ("lin", "ang"):
            if kind == "ang" and robot.dim == 2 and abs(e[2]) < 1:
                continue
            contrib = (lin if kind == "lin" else ang) @ e
            thrust = contrib[contrib > 0].sum()
            if thrust > 0:
                motions.append((e, kind, thrust))
    if not motions:
        return 0.0
    # the drag at unit speed of every such motion, in one call (each row its own evaluation)
    zero = np.zeros(3)
    v = np.array([e if kind == "lin" else zero for e, kind, _ in motions])
    omega = np.array([zero if kind == "lin" else e for e, kind, _ in motions])
    dws = drag_wrench(robot, params.drag, v, omega)
    worst = 0.0
    for (e, kind, thrust), dw in zip(motions, dws):
        resist = -(dw[:3] if kind == "lin" else dw[3:]) @ e        # drag at unit speed
        if resist <= 0:
            continue
        speed = math.sqrt(thrust / resist)
        inertia = robot.mass if kind == "lin" else float(e @ robot.inertia @ e)
        worst = max(worst, params.dt * 2.0 * resist * speed / inertia)
    return worst


def auto_substeps(robot: Robot, params: Params) -> int:
    """Sub-steps per control step: ``params.substeps`` if set, else ceil(stiffness), >= 1."""
    if params.substeps:
        return params.substeps
    k = stiffness(robot, params)
    n = max(1, math.ceil(k - 1e-12))
    if n > MAX_SUBSTEPS:
        raise MhpsimError(
            f"dt {params.dt!r} is far too large for drag {params.drag!r} on robot {robot.name} "
            f"(would need {n} sub-steps); choose a smaller --dt"
        )
    return n
