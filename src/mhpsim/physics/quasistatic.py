"""Quasi-static motion (paper Section IV, assumption (ii); docs/model.md §7).

The robot is always at rest or moving at the terminal twist of its current wrench:
the body-frame (v, omega) at which the drag exactly cancels the pumps,

    D(v, omega) + W = 0,

with D the face drag of :mod:`mhpsim.drag`.  D is positively homogeneous of degree 2
(D(l x) = l^2 D(x) for l > 0) and piecewise smooth, so the twist is found by a damped
Newton iteration started from the axis-by-axis solution; zero wrench gives zero twist.
Distinct wrenches are solved once per call (a batch usually has very few).
"""
from __future__ import annotations

import numpy as np

from mhpsim.model import rotation as rot
from mhpsim.physics.drag import drag_wrench_reference as drag_wrench
from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot


def _axis_resistance(robot: Robot, drag: float) -> np.ndarray:
    """(6,) drag magnitude at unit speed along / about each body axis."""
    eye = np.eye(6)
    d = drag_wrench(robot, drag, eye[:, :3], eye[:, 3:])
    return np.maximum(-np.diag(d), 1e-300)


def terminal_twist(robot: Robot, drag: float, wrench: np.ndarray, tol: float = 1e-11,
                   max_iter: int = 200) -> np.ndarray:
    """(B, 6) body-frame terminal twist (v, omega) for body-frame wrenches (B, 6)."""
    if drag <= 0:
        raise MhpsimError("quasi-static motion needs drag > 0 (with no drag there is no terminal velocity)")
    wrench = np.asarray(wrench, dtype=float)
    if robot.dim == 2:
        wrench = wrench.copy()
        wrench[:, 2] = 0.0
        wrench[:, 3:5] = 0.0
    uniq, inv = np.unique(wrench, axis=0, return_inverse=True)
    out = np.zeros_like(uniq)
    scale = np.abs(uniq).max(axis=1)
    live = scale > 0
    if live.any():
        out[live] = _solve(robot, drag, uniq[live], scale[live], tol, max_iter)
    return out[inv.reshape(-1)]


def _solve(robot, drag, W, scale, tol, max_iter):
    res = _axis_resistance(robot, drag)
    x = np.sign(W) * np.sqrt(np.abs(W) / res)
    planar = robot.dim == 2
    free = np.array([0, 1, 5]) if planar else np.arange(6)

    f = _residual(robot, drag, W, x, free)
    for _ in range(max_iter):
        err = np.abs(f).max(axis=1)
        todo = err > tol * scale
        if not todo.any():
            return x
        idx = np.nonzero(todo)[0]
        xs, fs = x[idx], f[idx]
        n = len(free)
        J = np.empty((len(idx), n, n))
        h = 1e-7 * (np.abs(xs[:, free]).max(axis=1) + 1e-12)
        for k, c in enumerate(free):
            e = np.zeros_like(xs)
            e[:, c] = h
            J[:, :, k] = (_residual(robot, drag, W[idx], xs + e, free) - _residual(robot, drag, W[idx], xs - e, free)) / (2 * h[:, None])
        dx = -np.stack([np.linalg.lstsq(Ji, fi, rcond=None)[0] for Ji, fi in zip(J, fs)])
        step = np.ones(len(idx))
        base = np.abs(fs).max(axis=1)
        for _ in range(30):                                     # backtracking line search
            trial = xs.copy()
            trial[:, free] = xs[:, free] + step[:, None] * dx
            ft = _residual(robot, drag, W[idx], trial, free)
            worse = np.abs(ft).max(axis=1) > (1 - 1e-4 * step) * base
            if not worse.any():
                break
            step = np.where(worse, step * 0.5, step)
        x[idx] = trial
        f[idx] = ft
    raise MhpsimError("terminal twist did not converge (quasi-static mode)")


def _residual(robot, drag, W, x, free):
    return (drag_wrench(robot, drag, x[:, :3], x[:, 3:]) + W)[:, free]


class TwistCache:
    """Terminal twists of wrenches already seen (a trial batch revisits very few)."""

    def __init__(self, robot: Robot, drag: float):
        self.robot, self.drag, self.known = robot, drag, {}

    def __call__(self, wrench: np.ndarray) -> np.ndarray:
        uniq, inv = np.unique(wrench, axis=0, return_inverse=True)
        keys = [row.tobytes() for row in uniq]
        new = [i for i, k in enumerate(keys) if k not in self.known]
        if new:
            sol = terminal_twist(self.robot, self.drag, uniq[new])
            for i, tw in zip(new, sol):
                self.known[keys[i]] = tw
        return np.stack([self.known[k] for k in keys])[inv.reshape(-1)]


def step(robot: Robot, params, state, thrust: np.ndarray, twists=None, R: np.ndarray | None = None):
    """One quasi-static control period: move at the terminal twist of ``thrust`` (B, 6).

    ``twists``: optional :class:`TwistCache` for this robot and drag.
    """
    from mhpsim.physics.dynamics import State
    twist = twists(thrust) if twists is not None else terminal_twist(robot, params.drag, thrust)
    v_b, w = twist[:, :3], twist[:, 3:]
    R = rot.matrix(state.quat) if R is None else R
    v = rot.apply(R, v_b)
    h = params.dt
    x = state.pos + h * v
    half = np.concatenate([np.ones((len(w), 1)), 0.5 * h * w], axis=1)
    q = rot.normalise(rot.multiply(state.quat, half))
    return State(x, v, q, w)
