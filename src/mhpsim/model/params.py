"""Trial parameters: everything about a trial that is not the robot or the controller.

A :class:`Params` never changes during a trial.  Defaults are the paper's (docs/studies.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.goal import GoalMotion, parse as parse_goal_motion
from mhpsim.model.robot import RHO, Robot

C_REF = 1.0   # reference drag coefficient of the thrust normalisation (docs/model.md §5)
V_REF = 1.0   # cm/s: reference speed of the thrust normalisation
MAX_SUBSTEPS = 1000
#: Largest drag coefficient accepted (docs/model.md "Limits").
MAX_DRAG = 1e6
MAX_STEPS = 10**9        # control steps per trial (duration / dt); keeps every step counter in int64
# and the burst model's end steps (at most 2 MAX_STEPS + 2) in the engine's int32 arrays
#: Noise models (docs/model.md "Noise models").
NOISE_MODELS = ("replace", "flip", "held", "burst")


@dataclass(frozen=True)
class Params:
    """Fixed trial settings.

    drag            c_d, dimensionless drag coefficient of a face (docs/model.md §6)
    distance        D, cm: initial distance from the robot's centre to the goal centre
    duration        T, s: time limit of a trial
    dt              s: control period and (by default) integration step
    actuation_noise P in [0, 1]: a pump takes a random on/off value with probability P
    sensor_noise    P in [0, 1]: a goal sensor reports a random bit with probability P
    contact_noise   also apply the sensor noise to contact sensors
    goal_radius     cm, radius of the static spherical goal (docs/model.md §1: 0.5)
    substeps        physics sub-steps per control step; 0 chooses automatically
                    (1 whenever the default step is stable, see dynamics.auto_substeps)
    quasi_static    move at the terminal twist of the current wrench instead of
                    integrating the dynamics (the paper's proof assumption; analysis)
    goal_motion     how the goal moves (:mod:`mhpsim.model.goal`): a GoalMotion or its
                    text form, e.g. ``"linear:0.1"``; default ``"static"`` (the paper's)
    noise_model     how sensor and actuation noise act (docs/model.md "Noise models"):
                    ``replace`` (default, SPEC §4-5), ``flip``, ``held`` or ``burst``
    noise_hold      s: how long a ``burst`` holds its replaced value (> 0 for burst)
    """

    drag: float = 20.0
    distance: float = 85.5
    duration: float = 1200.0
    dt: float = 0.1
    actuation_noise: float = 0.0
    sensor_noise: float = 0.0
    contact_noise: bool = False
    goal_radius: float = 0.5
    substeps: int = 0
    quasi_static: bool = False
    goal_motion: GoalMotion = GoalMotion()
    noise_model: str = "replace"
    noise_hold: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "goal_motion", parse_goal_motion(self.goal_motion))
        def finite(name, v):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MhpsimError(f"{name} must be a finite number, got {v!r}")

        for name in ("drag", "distance", "duration", "dt", "actuation_noise", "sensor_noise", "goal_radius"):
            finite(name, getattr(self, name))
        for name in ("contact_noise", "quasi_static"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise MhpsimError(f"{name} must be true or false, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        if not isinstance(self.noise_model, str) or self.noise_model not in NOISE_MODELS:
            raise MhpsimError(f"noise model must be one of {', '.join(NOISE_MODELS)}, got {self.noise_model!r}")
        finite("noise_hold", self.noise_hold)
        if self.noise_model == "burst":
            if not self.noise_hold > 0:
                raise MhpsimError(f"noise model burst needs a hold time > 0 s (--noise-hold), got {self.noise_hold!r}")
            if self.noise_hold > self.duration:
                raise MhpsimError(f"noise hold {self.noise_hold!r} s exceeds the duration {self.duration!r} s")
        elif self.noise_hold != 0:
            raise MhpsimError(f"noise hold {self.noise_hold!r} s applies to the burst model only "
                              f"(noise model {self.noise_model})")
        if self.drag > MAX_DRAG:
            raise MhpsimError(f"drag must be <= {MAX_DRAG:g} (beyond it the step needs more than {MAX_SUBSTEPS} "
                              f"sub-steps and the drag force overflows), got {self.drag!r}")
        if self.drag < 0:
            raise MhpsimError(f"drag must be >= 0, got {self.drag!r}")
        for name in ("duration", "dt", "goal_radius"):
            if getattr(self, name) <= 0:
                raise MhpsimError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.dt > self.duration:
            raise MhpsimError(f"dt ({self.dt!r}) must not exceed duration ({self.duration!r})")
        if self.duration / self.dt > MAX_STEPS:
            raise MhpsimError(f"duration / dt must be <= {MAX_STEPS:g} control steps, got duration {self.duration!r} s "
                              f"with dt {self.dt!r} s")
        for name in ("actuation_noise", "sensor_noise"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise MhpsimError(f"{name} must be a probability in [0, 1], got {v!r}")
        if self.quasi_static and self.drag <= 0:
            raise MhpsimError(f"quasi-static motion needs drag > 0, got {self.drag!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 0 <= self.substeps <= MAX_SUBSTEPS:
            raise MhpsimError(f"substeps must be an integer in [0, {MAX_SUBSTEPS}], got {self.substeps!r}")

    @property
    def hold_steps(self) -> int:
        """Control steps a burst lasts: round(noise_hold / dt), at least 1 (0 unless burst)."""
        if self.noise_model != "burst":
            return 0
        return max(1, int(round(self.noise_hold / self.dt)))

    @property
    def n_steps(self) -> int:
        """Control steps in a trial: contact is checked at t = k dt, k = 0..n_steps."""
        return int(math.floor(self.duration / self.dt + 1e-9))

    def thrust(self, robot: Robot) -> float:
        """f_p = 1/2 rho c_ref A v_ref^2 (docs/model.md §5), dyn."""
        return 0.5 * RHO * C_REF * robot.face_area * V_REF**2

    def check_distance(self, robot: Robot) -> None:
        need = robot.bounding_radius + self.goal_radius
        self.goal_motion.check(robot.dim, need)
        if self.goal_motion.kind == "waypoints":
            return                              # the course replaces (D, 0, 0)
        if not self.distance > need:
            raise MhpsimError(
                f"distance {self.distance!r} is too small for robot {robot.name}: it must exceed "
                f"the half-diagonal plus the goal radius, {need:.4g} cm"
            )

    def check_step(self, robot: Robot) -> None:
        """Refuse a control period in which the robot and the goal can close more than the goal
        radius: contact is checked once per step (docs/model.md §8), so a longer step could
        carry the robot through the goal unseen.  The centre never translates faster than
        v_inf = 1/sqrt(c_d) (docs/moving-goals.md); sqrt(dim) v_inf leaves a margin for the
        surface's extra speed when the robot also rotates.  With c_d = 0 nothing bounds the
        speed and no check is made."""
        if self.drag <= 0:
            return
        v_robot = math.sqrt(robot.dim) * V_REF * math.sqrt(C_REF / self.drag)
        closing = v_robot + self.goal_motion.nominal_speed
        if closing * self.dt > self.goal_radius:
            raise MhpsimError(
                f"dt {self.dt!r} s is too long: robot (up to {v_robot:.3g} cm/s) and goal "
                f"({self.goal_motion.nominal_speed:.3g} cm/s) can close {closing * self.dt:.3g} cm per control step, "
                f"more than the goal radius {self.goal_radius:g} cm, so contact could be missed; use dt <= "
                f"{self.goal_radius / closing:.3g} s")

    def as_dict(self) -> dict:
        """Every field; the goal motion as its text form (:attr:`GoalMotion.spec`)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["goal_motion"] = self.goal_motion.spec
        return d
