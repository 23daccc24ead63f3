"""Trials (SPEC §8): start, run to contact or timeout, record.

``run_trials(robot, controller, params, trials=N, seed=S)`` runs trials
``first_trial .. first_trial + N - 1`` as one batch and returns one flat record (a dict)
per trial.  Each trial's randomness comes from (seed, trial index) only (see
:mod:`mhpsim.rng`), and each trial's arithmetic is independent of the others, so the
records are identical whatever the batch size, chunking or order.

One control step, for every unfinished trial (SPEC §7):

1. contact check at t = k dt (a finished trial leaves the batch);
2. sense (contact bits, goal visibility, noise), wired-OR lines, pumps (noise);
3. pump wrench; drag and integration in :func:`mhpsim.dynamics.step`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mhpsim import __version__
from mhpsim.engine import compiled
from mhpsim.physics import quasistatic
from mhpsim.engine import rng
from mhpsim.model import rotation as rot
from mhpsim.physics.actuation import face_wrenches, pump_wrench
from mhpsim.physics.contact import contact_faces, distance, region
from mhpsim.physics.drag import drag_wrench, drag_wrench_reference
from mhpsim.physics.dynamics import State, auto_substeps, step
from mhpsim.errors import MhpsimError
from mhpsim.engine.fastpath import BoxClasses
from mhpsim.model.robot import Robot
from mhpsim.model.params import Params
from mhpsim.physics.sensing import goal_visibility


PATHS = ("auto", "reference", "per-module", "aggregated", "compiled")


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything fixed for a batch: robot, controller, parameters and derived tables."""

    robot: Robot
    controller: object
    params: Params
    path: str = "auto"

    def __post_init__(self):
        ctl, robot = self.controller, self.robot
        if ctl.dim != robot.dim:
            raise MhpsimError(
                f"controller {ctl.name} is {ctl.dim}D but the robot {robot.name} is {robot.dim}D"
            )
        self.params.check_distance(robot)
        object.__setattr__(self, "substeps", auto_substeps(robot, self.params))
        object.__setattr__(self, "per_face", face_wrenches(robot, self.params))
        can_aggregate = robot.is_box and self.params.sensor_noise == 0 and ctl.kind == "boolean"
        if self.path not in PATHS:
            raise MhpsimError(f"path must be one of {', '.join(PATHS)}, got {self.path!r}")
        if self.path == "aggregated" and not can_aggregate:
            raise MhpsimError("the aggregated path needs a box robot, noise-free sensors and a Boolean controller")
        can_compile = compiled.applies(robot, ctl, self.params)
        if self.path == "compiled":
            ok, why = compiled.available()
            if not can_compile:
                raise MhpsimError("the compiled path needs a box robot, a Boolean or centralized controller, "
                                  "no contact noise and no quasi-static motion")
            if not ok:
                raise MhpsimError(f"the compiled path is not available: {why}")
        # the NumPy path: what runs when the compiled one does not apply (and for recordings)
        numpy_path = self.path if self.path in ("reference", "per-module", "aggregated") else (
            "aggregated" if can_aggregate else "per-module")
        chosen = numpy_path
        if self.path == "compiled" or (self.path == "auto" and can_compile and compiled.available()[0]):
            chosen = "compiled"
        object.__setattr__(self, "path", chosen)
        object.__setattr__(self, "numpy_path", numpy_path)
        object.__setattr__(self, "classes",
                           BoxClasses.build(robot, self.per_face) if numpy_path == "aggregated" else None)
        object.__setattr__(self, "drag_fn", drag_wrench_reference if numpy_path == "reference" else drag_wrench)
        object.__setattr__(self, "_plan", [])

    @property
    def plan(self):
        """The compiled path's tables (built on first use)."""
        if not self._plan:
            self._plan.append(compiled.CompiledPlan(self))
        return self._plan[0]

    def control(self, g: np.ndarray, seed: int, trials: np.ndarray, k: int, memory=None, slots=None,
                capture: dict | None = None):
        """Pump wrench (B, 6) and number of active external pumps (B,) at step k.

        ``memory``/``slots``: per-trial controller memory (centralized PD rates) and
        the batch slots of the trials being evaluated.  ``capture``: if a dict, it
        receives ``pumps`` (B, F_act), ``lines`` (B, M) and ``d`` (B, F_act), the goal
        readings of the actuated external faces (for trajectory recording).
        """
        robot, params, ctl = self.robot, self.params, self.controller
        act = robot.ext_active
        mods, faces = robot.ext_module[act], robot.ext_face[act]
        if ctl.kind == "centralized":
            pumps = ctl.act(robot, g, memory, slots, params.dt)
            if capture is not None:
                capture["lines"] = np.zeros((len(g), 0), bool)
                capture["d"] = goal_visibility(robot, g)[:, mods, faces]
        elif self.numpy_path == "aggregated":
            cl = self.classes
            front = cl.front(g)
            masks, lines = cl.masks(ctl, front)
            if capture is not None:
                capture["lines"] = (lines[:, None] >> np.arange(ctl.num_lines, dtype=np.uint8)) & 1 == 1
                capture["d"] = (front[:, None] >> faces[None, :]) & 1 == 1
            if params.actuation_noise == 0 and capture is None:
                return cl.wrench_and_count(masks)
            pumps = cl.expand(robot, masks)
            if params.actuation_noise == 0:
                capture["pumps"] = pumps
                return cl.wrench_and_count(masks)
        else:
            c, d = sense(robot, params, g, seed, trials, k)
            pumps, lines = ctl.act(robot, c, d)
            if capture is not None:
                capture["lines"], capture["d"] = lines, d[:, mods, faces]
        if params.actuation_noise > 0:
            u = rng.uniforms(seed, trials, k, rng.ACTUATION, pumps.shape[1])
            pumps = rng.corrupt(pumps, params.actuation_noise, u)
        if capture is not None:
            capture["pumps"] = pumps
        return pump_wrench(self.per_face, pumps), pumps.sum(axis=1)

    @property
    def goal(self) -> np.ndarray:
        return np.array([self.params.distance, 0.0, 0.0])


def initial_quaternions(robot: Robot, seed: int, trials: np.ndarray) -> np.ndarray:
    """(B, 4) initial orientations: uniform on SO(3) (2D: uniform heading about X3)."""
    if robot.dim == 3:
        return rot.from_uniforms(rng.uniforms(seed, trials, 0, rng.INIT, 3))
    u = rng.uniforms(seed, trials, 0, rng.INIT, 1)[:, 0]
    return rot.from_heading(2 * np.pi * u - np.pi)


def check_orientations(robot: Robot, orientations) -> np.ndarray:
    """Validate user orientations: quaternions (3D) or headings in radians (2D)."""
    arr = np.asarray(orientations, dtype=float)
    if robot.dim == 2:
        arr = arr.reshape(-1)
        if not np.all(np.isfinite(arr)):
            raise MhpsimError(f"orientation heading must be finite, got {arr[~np.isfinite(arr)][0]!r}")
        return rot.from_heading(arr)
    arr = arr.reshape(-1, 4)
    for q in arr:
        if not np.all(np.isfinite(q)):
            raise MhpsimError(f"orientation {','.join(f'{v:g}' for v in q)} has non-finite components")
        if np.linalg.norm(q) < 1e-12:
            raise MhpsimError(f"orientation {','.join(f'{v:g}' for v in q)} is not a rotation (zero quaternion)")
    return rot.normalise(arr)


def sense(robot: Robot, params: Params, g: np.ndarray, seed: int, trials: np.ndarray, k: int):
    """Sensor readings at step k for body-frame goals g (B, 3): (c, d).

    c is (N, 2*dim) (or (B, N, 2*dim) with contact noise), d is (B, N, 2*dim).
    """
    d = goal_visibility(robot, g)
    B, N, nf = d.shape
    c = robot.contact
    if params.sensor_noise > 0:
        u = rng.uniforms(seed, trials, k, rng.SENSOR, N * nf).reshape(B, N, nf)
        d = rng.corrupt(d, params.sensor_noise, u)
        if params.contact_noise:
            u = rng.uniforms(seed, trials, k, rng.CONTACT, N * nf).reshape(B, N, nf)
            c = rng.corrupt(c[None], params.sensor_noise, u)
    return c, d


def run_batch(setup: Setup, seed: int, trials: np.ndarray, q0: np.ndarray, record=None,
              capture=None, threads: int | None = None) -> list[dict]:
    """Run the given trials (indices, initial quaternions) to the end; one record each.

    ``record(k, trials, state)`` is called before each control step; ``capture(k, slots,
    state, info)`` after it, with ``info`` the pumps, lines and goal readings.  With
    either callback the trials run on the setup's NumPy path (``setup.numpy_path``).
    ``threads``: threads of the compiled path (default: all cores, or $MHPSIM_THREADS).
    """
    robot, params, ctl = setup.robot, setup.params, setup.controller
    trials = np.asarray(trials, dtype=np.int64)
    if setup.path == "compiled" and record is None and capture is None:
        return _run_compiled(setup, seed, trials, q0, threads)
    B = len(trials)
    state = State.at_rest(q0)
    dt, n_steps, n_sub = params.dt, params.n_steps, setup.substeps
    pos = np.arange(B)                   # batch slot -> index into the output arrays
    done_time = np.full(B, np.nan)
    done_step = np.full(B, -1, dtype=np.int64)
    final_dist = np.full(B, np.nan)
    pump_count = np.zeros(B, dtype=np.int64)
    faces_out: list = [None] * B
    twists = quasistatic.TwistCache(robot, params.drag) if params.quasi_static else None
    memory = ctl.init_memory(B) if hasattr(ctl, "init_memory") else None
    for k in range(n_steps + 1):
        if len(pos) == 0:
            break
        R = state.rot                      # reused by the integrator for the first sub-step
        g = rot.apply_t(R, setup.goal[None] - state.pos)
        dist = distance(robot, g)
        hit = dist <= params.goal_radius
        if k == n_steps:
            hit_or_end = np.ones(len(pos), dtype=bool)
        else:
            hit_or_end = hit
        if hit_or_end.any():
            for j in np.nonzero(hit_or_end)[0]:
                i = pos[j]
                final_dist[i] = dist[j]
                done_step[i] = k
                if hit[j]:
                    done_time[i] = round(k * dt, 9)
                    faces_out[i] = contact_faces(robot, g[j])
            keep = ~hit_or_end
            pos, state, g, R = pos[keep], state.take(keep), g[keep], R[keep]
            if len(pos) == 0 or k == n_steps:
                break
        if record is not None:
            record(k, trials[pos], state)
        info = {} if capture is not None else None
        wrench, n_active = setup.control(g, seed, trials[pos], k, memory, pos, info)
        if capture is not None:
            capture(k, pos, state, info)
        pump_count[pos] += n_active
        if params.quasi_static:
            state = quasistatic.step(robot, params, state, wrench, twists, R)
        else:
            state = step(robot, params, state, wrench, n_sub, setup.drag_fn, R)
        if not np.all(np.isfinite(state.pos)):
            raise MhpsimError("simulation became non-finite; choose a smaller --dt")
    return [_record(trials[i], seed, q0[i], None if math.isnan(done_time[i]) else float(done_time[i]),
                    faces_out[i] or [], pump_count[i], dt, final_dist[i]) for i in range(B)]


def _record(trial, seed, q0, time, faces, pumps, dt, final_distance) -> dict:
    """One trial's SPEC §8 record; ``time`` is None when the goal was not reached."""
    reached = time is not None
    return {
        "trial": int(trial),
        "seed": int(seed),
        "q0": [float(v) for v in q0],
        "success": bool(reached and 1 in faces),
        "reached": reached,
        "time": time,
        "contact_faces": faces,
        "contact_region": region(faces) if reached else None,
        "pump_seconds": float(int(pumps) * dt),
        "final_distance": float(final_distance),
    }


def _run_compiled(setup: Setup, seed: int, trials: np.ndarray, q0: np.ndarray, threads) -> list[dict]:
    robot, params = setup.robot, setup.params
    step, reached, dist, count, g, status = setup.plan.run(seed, trials, q0, threads)
    if status.any():
        raise MhpsimError("simulation became non-finite; choose a smaller --dt")
    dt = params.dt
    return [_record(trials[i], seed, q0[i], float(round(int(step[i]) * dt, 9)) if reached[i] else None,
                    contact_faces(robot, g[i]) if reached[i] else [], count[i], dt, dist[i])
            for i in range(len(trials))]


def run_trials(robot: Robot, controller, params: Params | None = None, trials: int = 10, seed: int = 0,
               orientations=None, first_trial: int = 0, batch_size: int | None = None,
               path: str = "auto", threads: int | None = None) -> list[dict]:
    """Run trials and return one flat record per trial (every SPEC §8 field).

    ``orientations`` (optional): one initial quaternion (3D) or heading (2D) per trial;
    then ``trials`` is ignored.  ``batch_size`` splits the work into chunks; the result
    is identical for every batch size.  ``path``: ``"reference"`` (per-module sensing and
    face-by-face drag: the definition), ``"per-module"`` (per-module sensing, moment-form
    drag), ``"aggregated"`` (box robots with noise-free sensors, see
    :mod:`mhpsim.fastpath`), ``"compiled"`` (box robots, Numba, see :mod:`mhpsim.kernels`)
    or ``"auto"`` (compiled where it applies, else aggregated, else per-module).
    ``threads``: threads of the compiled path (results do not depend on it).
    """
    params = params or Params()
    seed = rng.check_seed(seed)
    setup = Setup(robot, controller, params, path)
    if orientations is not None:
        q0 = check_orientations(robot, orientations)
        n = len(q0)
    else:
        if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1:
            raise MhpsimError(f"trials must be a positive integer, got {trials!r}")
        n = int(trials)
        q0 = None
    if isinstance(first_trial, bool) or not isinstance(first_trial, (int, np.integer)) or first_trial < 0:
        raise MhpsimError(f"first trial index must be a non-negative integer, got {first_trial!r}")
    idx = np.arange(first_trial, first_trial + n, dtype=np.int64)
    if q0 is None:
        q0 = initial_quaternions(robot, seed, idx)
    bs = n if batch_size is None else int(batch_size)
    if bs < 1:
        raise MhpsimError(f"batch size must be >= 1, got {batch_size!r}")
    rows = []
    for a in range(0, n, bs):
        rows += run_batch(setup, seed, idx[a:a + bs], q0[a:a + bs], threads=threads)
    common = {
        "controller": controller.name,
        "controller_uses_sensors": bool(controller.uses_sensors),
        "dim": robot.dim,
        "robot": robot.name,
        "modules": robot.n_modules,
        "module_size": robot.module_size,
        **params.as_dict(),
        "substeps_used": setup.substeps,
        "path": setup.path,
        "version": __version__,
    }
    return [{**r, **common} for r in rows]


# ---------------------------------------------------------------- summaries
def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval for k successes in n trials."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def summarise(rows: list[dict]) -> dict:
    n = len(rows)
    k = sum(r["success"] for r in rows)
    reached = sum(r["reached"] for r in rows)
    times = sorted(r["time"] for r in rows if r["success"])
    lo, hi = wilson(k, n)
    return {
        "trials": n,
        "success": k,
        "success_rate": k / n if n else float("nan"),
        "success_ci95": (lo, hi),
        "reached": reached,
        "reached_rate": reached / n if n else float("nan"),
        "median_time_success": float(np.median(times)) if times else None,
        "mean_pump_seconds": float(np.mean([r["pump_seconds"] for r in rows])) if n else None,
    }
