"""Pump forces (docs/model.md §5).

An active pump on an external face produces thrust ``f_p`` along ``-n`` at the face
centre; pumps on joined faces move fluid between modules and produce nothing.
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import Robot
from mhpsim.model.params import Params
from mhpsim.model.rotation import cross


def face_wrenches(robot: Robot, params: Params) -> np.ndarray:
    """(F_act, 6): force and torque (body frame) of each actuated external face's pump."""
    act = robot.ext_active
    r, n = robot.ext_centre[act], robot.ext_normal[act]
    force = -params.thrust(robot) * n
    return np.concatenate([force, cross(r, force)], axis=1)
