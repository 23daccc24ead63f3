"""Global sensing states of a box robot (paper Section IV, Fig. 3).

For a box, which of the robot's faces see the goal depends only on where the goal's
body-frame coordinates lie against the box's slabs: below (-1), inside (0) or above
(+1) the slab ``|x_j| <= a_j s / 2`` on each axis.  The all-zero pattern is the box
itself, so there are 3^3 - 1 = 26 states in 3D and 3^2 - 1 = 8 in 2D.  The target is
"only face 1 sees the goal": pattern (-1, 0, 0).
"""
from __future__ import annotations

import itertools

import numpy as np


from mhpsim.model.robot import Robot
from mhpsim.model.params import Params
from mhpsim.engine.probe import control_at

TARGET_3D = (-1, 0, 0)
TARGET_2D = (-1, 0)


def patterns(dim: int) -> list[tuple[int, ...]]:
    """All sign patterns except the all-zero one, in a fixed order."""
    return [p for p in itertools.product((-1, 0, 1), repeat=dim) if any(p)]


def faces_of(pattern) -> tuple[int, ...]:
    """Face numbers (1-based) that see the goal in this state."""
    out = []
    for j, s in enumerate(pattern):
        if s < 0:
            out.append(2 * j + 1)
        elif s > 0:
            out.append(2 * j + 2)
    return tuple(out)


def representative_goal(robot: Robot, pattern, margin: float = 10.0) -> np.ndarray:
    """(3,) a body-frame goal position in the given state, ``margin`` cm off the box."""
    g = np.zeros(3)
    for j, s in enumerate(pattern):
        g[j] = s * (robot.half_extent[j] + margin)
    return g


def wrench_at(robot: Robot, controller, goals: np.ndarray, params: Params | None = None):
    """(B, 6) noise-free pump wrench (force, torque; body frame) for body-frame goals (B, 3).

    Also returns the (B, F_act) pump states and (B, M) line states.
    """
    ctl = control_at(robot, controller, goals, params)
    return ctl.wrench, ctl.pumps, ctl.lines
