"""One trial stepped from Python, on the engine's own kernels (docs/learning.md).

:class:`Trial` is what both environments drive: ``reset(seed, trial)`` starts trial
``trial`` of base seed ``seed`` exactly as ``mhpsim run --seed S`` does (same initial
orientation, same goal motion), ``step(pumps)`` applies one control period with the
given pump bits of the actuated outer faces and runs the contact check of the next step.
The physics is the engine's (:class:`mhpsim.engine.plan.Physics`,
:func:`mhpsim.engine.kernels.env_step`); nothing is re-implemented here.
"""
from __future__ import annotations

import numpy as np

from mhpsim.engine import kernels
from mhpsim.engine.plan import Physics, faces_of, new_work
from mhpsim.engine.trials import initial_quaternions
from mhpsim.errors import MhpsimError
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot
from mhpsim.physics.contact import contact_faces, region

#: keyword options of the environments (everything else is refused, naming it)
OPTIONS = ("size", "shape", "module_size", "drag", "distance", "duration", "dt", "goal_radius", "goal_motion")


def build(options: dict) -> tuple[Robot, Params]:
    """(robot, params) from environment options (the names of ``mhpsim run``'s options)."""
    import mhpsim
    bad = sorted(set(options) - set(OPTIONS))
    if bad:
        raise MhpsimError(f"unknown environment option(s) {', '.join(map(repr, bad))} (known: {', '.join(OPTIONS)})")
    o = dict(options)
    size, shape = o.pop("size", None), o.pop("shape", None)
    module_size = o.pop("module_size", 1.0)
    if size is not None and shape is not None:
        raise MhpsimError("give either size or shape, not both")
    robot = mhpsim.shape(shape, module_size) if shape is not None else mhpsim.box(size or (10, 10, 10), module_size)
    params = Params(**o)
    return robot, params


class Trial:
    """A single trial under external control (module docstring)."""

    def __init__(self, robot: Robot, params: Params):
        self.robot, self.params = robot, params
        self.phys = Physics(robot, params)
        self.face_mod, self.face_bit = faces_of(robot)
        self.F = len(self.face_mod)
        self.work = new_work(robot, self.phys.sense)
        self.out = self.phys.new_out(1)
        self.obs = np.zeros(self.F, np.bool_)
        self.k = 0
        self.done = True
        self.pump_count = 0
        self.seed, self.trial = 0, 0

    def reset(self, seed: int, trial: int) -> np.ndarray:
        self.seed, self.trial = int(seed), int(trial)
        self.trials = np.array([trial], np.int64)
        q0 = initial_quaternions(self.robot, self.seed, self.trials)
        self.q0 = q0[0].copy()
        p = self.phys
        self.done = bool(kernels.env_start(p.body, p.motion, p.geometry, p.sense, self.work, self.out,
                                           np.uint64(self.seed), self.trials, q0, self.face_mod, self.face_bit, self.obs))
        self.k = 0
        self.pump_count = 0
        return self.obs.copy()

    def step(self, pumps) -> np.ndarray:
        if self.done:
            raise MhpsimError("the trial is over: reset() before step()")
        a = np.asarray(pumps)
        if a.shape != (self.F,):
            raise MhpsimError(f"action must be {self.F} pump bits (one per actuated outer face), got shape {a.shape}")
        a = np.ascontiguousarray(a.astype(np.bool_))
        p = self.phys
        done, n_on = kernels.env_step(p.body, p.motion, p.drag, p.axis_res, p.geometry, p.sense, self.work, self.out,
                                      np.uint64(self.seed), self.trials, self.k, p.per_face, a, self.face_mod,
                                      self.face_bit, self.obs)
        self.pump_count += int(n_on)
        self.k += 1
        if self.out.status[0]:
            raise MhpsimError("the simulation became non-finite; choose a smaller dt")
        self.done = bool(done)
        return self.obs.copy()

    @property
    def truncated(self) -> bool:
        return self.done and not bool(self.out.reached[0])

    @property
    def distance(self) -> float:
        """Current distance from the goal centre to the robot (cm)."""
        return float(kernels.goal_distance_far(self.phys.geometry, self.work.g))

    def module_bits(self) -> tuple[np.ndarray, np.ndarray]:
        """(c (N, 2dim), d (N, 2dim)) of every module now, noise-free: contact bits and goal
        readings (only outer faces can see the goal)."""
        nf = self.robot.n_faces
        d = np.zeros((self.robot.n_modules, nf), bool)
        d[self.face_mod, self.face_bit] = self.obs
        return self.robot.contact[:, :nf].copy(), d

    def record(self) -> dict:
        """The trial's record, as ``mhpsim run --json`` gives it (the essential fields)."""
        reached = bool(self.out.reached[0]) and self.done
        faces = contact_faces(self.robot, self.out.final_g[0]) if reached else []
        dt = self.params.dt
        return {"trial": self.trial, "seed": self.seed, "q0": [float(v) for v in self.q0],
                "success": bool(reached and 1 in faces), "reached": reached,
                "time": float(round(self.k * dt, 9)) if reached else None, "contact_faces": faces,
                "contact_region": region(faces) if reached else None,
                "pump_seconds": float(self.pump_count * dt), "final_distance": float(self.out.final_dist[0])}


def controller_policy(controller, robot: Robot):
    """A function (c, d) -> (pump bits (F,), line bits (M,)) that runs a Boolean controller's
    per-module policies and wired-OR lines (the paper's semantics) on module bits."""
    if getattr(controller, "kind", None) != "boolean":
        raise MhpsimError(f"controller {getattr(controller, 'name', controller)!r} is not a Boolean controller")
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot is {robot.dim}D")
    nf = robot.n_faces
    lt, pt = np.asarray(controller.line_table), np.asarray(controller.pump_table)
    weights = 1 << np.arange(nf)
    fm, fb = faces_of(robot)

    def act(c: np.ndarray, d: np.ndarray):
        idx = (c.astype(np.int64) @ weights) | ((d.astype(np.int64) @ weights) << nf)
        lines = int(np.bitwise_or.reduce(lt[idx])) if len(idx) else 0
        mask = pt[idx | (lines << (2 * nf))]
        return (mask[fm] >> fb) & 1 == 1, np.array([(lines >> m) & 1 == 1 for m in range(controller.num_lines)])
    return act
