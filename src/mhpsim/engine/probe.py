"""The engine's control step at given goal positions, for analysis and pictures.

:func:`control_at` evaluates one noise-free control step of a controller on a robot
for body-frame goal positions, with the same compiled code the trials run, so the
analysis tools, the pose pictures and the trials share one definition of sensing,
lines and pumps.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from mhpsim.engine import kernels
from mhpsim.engine.plan import Plan, memory_init, new_work
from mhpsim.errors import MhpsimError
from mhpsim.model.params import Params

Control = namedtuple("Control", "wrench count lines pumps d")
Control.__doc__ = """wrench (B, 6) body frame; count (B,) active pumps; lines (B, M) bool;
pumps (B, F) and d (B, F) bool per actuated outer face (``Robot.ext_active`` order)."""


#: A controller with state is analysed in its steady state at each goal: the steps allowed to reach it.
STATE_SETTLE_STEPS = 256


def control_at(robot, controller, goals, params: Params | None = None) -> Control:
    """Noise-free control at body-frame goals (B, 3) (centralized: its first step, no rates; a
    controller with state: its steady state with the goal held, reached from the initial state)."""
    return Prober(robot, controller, params)(goals)


class Prober:
    """:func:`control_at` for many calls on one robot, controller and params: the plan and
    its work arrays are built once (the shape analysis probes thousands of goal sets)."""

    def __init__(self, robot, controller, params: Params | None = None):
        base = params or Params()
        far = float(robot.bounding_radius + base.goal_radius + 1.0)
        self.params = Params(**{**base.as_dict(), "sensor_noise": 0.0, "actuation_noise": 0.0,
                                "quasi_static": False, "distance": max(base.distance, far)})
        self.robot, self.controller = robot, controller
        self.plan = Plan(robot, controller, self.params)

    def __call__(self, goals) -> Control:
        goals = np.ascontiguousarray(np.atleast_2d(np.asarray(goals, dtype=float)))
        if goals.ndim != 2 or goals.shape[1] != 3 or not np.all(np.isfinite(goals)):
            raise MhpsimError(f"goals must be finite body-frame positions of shape (B, 3), got shape {goals.shape}")
        plan, controller = self.plan, self.controller
        work = new_work(self.robot, plan.sense, 0, memory_init(controller))   # fresh scratch: calls are independent
        B, F, M = len(goals), plan.n_faces, controller.num_lines
        wrench, count = np.zeros((B, 6)), np.zeros(B, np.int64)
        pumps, d = np.zeros((B, F), bool), np.zeros((B, F), bool)
        if plan.kind == "stateful":
            from mhpsim.engine import stateful
            from mhpsim.engine.plan import new_state_work
            lines, settle = np.zeros(B, np.int64), np.zeros(B, np.int64)
            prog = plan.control._replace(by_words=False)        # the settled state is read from the class units
            stateful.stateful_at(plan.sense, plan.geometry, prog, plan.noise, work,
                                 new_state_work(self.robot, plan.sense, controller, prog), goals,
                                 STATE_SETTLE_STEPS, wrench, count, lines, pumps, d, settle, True)
            _settled(controller, goals, settle)
            line_bits = (lines[:, None] >> np.arange(M)) & 1 == 1
        elif plan.kind == "boolean":
            lines, settle = np.zeros(B, np.int64), np.zeros(B, np.int64)
            kernels.boolean_at(plan.sense, plan.geometry, plan.control, plan.noise, work, goals, STATE_SETTLE_STEPS,
                               wrench, count, lines, pumps, d, settle, True)
            _settled(controller, goals, settle)
            line_bits = (lines[:, None] >> np.arange(M)) & 1 == 1
        else:
            kernels.central_at(plan.sense, plan.geometry, plan.control, work, goals, self.params.dt, wrench, count,
                               pumps, d)
            line_bits = np.zeros((B, 0), bool)
        return Control(wrench, count, line_bits, pumps, d)


def _settled(controller, goals, settle) -> None:
    if (settle < 0).any():
        g = goals[int(np.argmax(settle < 0))]
        raise MhpsimError(f"the state of controller {controller.name} does not settle within "
                          f"{STATE_SETTLE_STEPS} steps with the goal held at {g.round(3).tolist()}: it has no "
                          "steady control there to analyse")


def goal_distance(robot, goals) -> np.ndarray:
    """(B,) distance from body-frame goal centres (B, 3) to the robot's occupied set (the engine's)."""
    from mhpsim.engine.plan import geometry
    goals = np.ascontiguousarray(np.atleast_2d(np.asarray(goals, dtype=float)))
    geom = geometry(robot)
    out = np.zeros(len(goals))
    kernels.goal_distances(geom, goals, out)
    return out
