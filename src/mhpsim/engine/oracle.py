"""The NumPy oracle: a deliberately simple trial loop, the definition the engine is tested against.

Never chosen automatically for a run: the tests, the benchmarks (as the reference
in the same run) and ``mhpsim run --path oracle`` call it by name.  It shares no
formula with :mod:`mhpsim.engine.kernels`:

* sensing: the brute-force slab test of every sight line against every cube
  (:func:`mhpsim.physics.sensing.visible_bruteforce`), every module, every face;
* controllers: the parsed expressions evaluated directly on each module's bits
  (:func:`mhpsim.controllers.boolexpr.evaluate_array`; no truth table), lines as the
  OR over modules; the centralized controller's NumPy form
  (:meth:`~mhpsim.controllers.centralized.CentralizedController.act`);
* drag face by face (:func:`mhpsim.physics.drag.drag_wrench_reference`), pumps face
  by face, integration with NumPy quaternions (:func:`mhpsim.physics.dynamics.step`);
* contact: the distance to every cube; waypoint touches by face 1 from
  :func:`mhpsim.physics.contact.contact_faces`;
* goal motion (:class:`GoalPath`): positions from the closed forms of
  :mod:`mhpsim.model.goal`, the random walk with NumPy vectors.

Random numbers: the same streams as the engine for initial orientations and
actuation noise (so noise-free and actuation-noise trials are the same trials), one
uniform per sensor for sensor noise (stream SENSOR; the engine draws the same
distribution from its own stream, see docs/model.md "Noise"), and the engine's goal stream
(GOAL) for random goal motion.  Quasi-static motion
(:mod:`mhpsim.physics.quasistatic`, its own NumPy solver) runs here too.
"""
from __future__ import annotations

import numpy as np

from mhpsim.controllers.boolexpr import evaluate_array
from mhpsim.engine import rng
from mhpsim.errors import MhpsimError
from mhpsim.model import rotation as rot
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot
from mhpsim.physics import quasistatic
from mhpsim.physics.contact import contact_faces
from mhpsim.physics.actuation import face_wrenches
from mhpsim.physics.drag import drag_wrench_reference
from mhpsim.physics.dynamics import State, auto_substeps, step
from mhpsim.physics.sensing import visible_bruteforce


def distance(robot: Robot, g: np.ndarray) -> np.ndarray:
    """(B,) distance from body-frame goals (B, 3) to the union of closed cubes (every cube)."""
    half = 0.5 * robot.module_size
    c = robot.centres
    q = np.maximum(np.maximum((c - half)[None] - g[:, None], g[:, None] - (c + half)[None]), 0.0)
    return np.sqrt((q * q).sum(-1)).min(axis=1)


def _take(b, pos):
    part = Bursts((0,))
    part.end, part.value = b.end[pos], b.value[pos]
    return part


class Bursts:
    """The burst model's state of every sensor or pump: the step its burst ends and its value."""

    def __init__(self, shape):
        self.end = np.zeros(shape, np.int64)
        self.value = np.zeros(shape, bool)


def sense(robot: Robot, params: Params, g: np.ndarray, seed: int, trials: np.ndarray, k: int, bursts=None):
    """(c (B, N, nf), d (B, N, nf)) readings at step k: brute-force sight lines, per-sensor noise.
    ``bursts``: (goal, contact) :class:`Bursts` of these trials (burst model; updated in place)."""
    d = visible_bruteforce(robot, g)
    B, N, nf = d.shape
    c = np.broadcast_to(robot.contact[None], d.shape)
    if params.sensor_noise > 0:
        d = _noisy(params, d, seed, trials, k, rng.SENSOR, rng.HELD_SENSOR, N * nf,
                   None if bursts is None else bursts[0])
        if params.contact_noise:
            c = _noisy(params, c, seed, trials, k, rng.CONTACT, rng.HELD_CONTACT, N * nf,
                       None if bursts is None else bursts[1])
    return c, d


def _noisy(params: Params, bits: np.ndarray, seed: int, trials: np.ndarray, k: int, stream: int, held_stream: int,
           n: int, burst: Bursts | None = None) -> np.ndarray:
    """Bits (B, ...) under the noise model: one uniform per bit, from the step's stream
    (replace, flip, burst) or the trial's step-0 stream (held: the same faults all trial long).
    Burst: a bit hit this step (u < p) holds the random value (u >= p/2) for the hold time."""
    p, model = (params.sensor_noise if stream != rng.ACTUATION else params.actuation_noise), params.noise_model
    if model == "held":
        u = rng.uniforms(seed, trials, 0, held_stream, n).reshape(bits.shape)
    else:
        u = rng.uniforms(seed, trials, k, stream, n).reshape(bits.shape)
    if model == "flip":
        return rng.flip(bits, p, u)
    if model in ("replace", "held"):
        return rng.corrupt(bits, p, u)
    if model == "burst":
        if burst is None:
            burst = Bursts(bits.shape)
        hit = u < p
        burst.end[hit] = k + params.hold_steps
        burst.value[hit] = u[hit] >= 0.5 * p
        return np.where(burst.end > k, burst.value, bits)
    raise MhpsimError(f"the oracle has no noise model {model!r}")


def boolean_act(robot: Robot, ctl, c: np.ndarray, d: np.ndarray, s: np.ndarray | None = None):
    """(pumps (B, F) of the actuated outer faces, lines (B, M), next state (B, N, S)) by direct
    expression evaluation; ``s`` (B, N, S) the modules' state bits (controllers with state).
    Line k reads on iff at least ``quorum_count[k]`` modules drive it (1: the wired OR)."""
    shape = c.shape[:2]
    env = {}
    for i in range(ctl.n_faces):
        env[f"c{i + 1}"] = c[..., i]
        env[f"d{i + 1}"] = d[..., i]
    names = getattr(ctl, "state_names", ())
    for j, name in enumerate(names):
        env[name] = s[..., j]
    need = ctl.quorum_count(robot.n_modules) if hasattr(ctl, "quorum_count") else np.ones(ctl.num_lines, int)
    lines = np.zeros(shape[:1] + (ctl.num_lines,), bool)
    drives = [evaluate_array(ctl.equations[name].expr, env, shape) for name in ctl.line_names]
    for k, name in enumerate(ctl.line_names):
        lines[:, k] = drives[k].sum(axis=1) >= need[k]         # wired OR: at least one module
        env[name] = np.broadcast_to(lines[:, k:k + 1], shape)
    pumps = np.stack([evaluate_array(ctl.equations[f"p{i + 1}"].expr, env, shape)
                      for i in range(ctl.n_faces)], axis=-1)  # (B, N, nf)
    nxt = np.stack([evaluate_array(ctl.equations[f"{n}'"].expr, env, shape) for n in names], axis=-1) \
        if names else None
    act = robot.ext_active
    return pumps[:, robot.ext_module[act], robot.ext_face[act]], lines, nxt


def _tangent_basis(u: np.ndarray):
    """Orthonormal (b1, b2) (B, 3) perpendicular to unit vectors u (B, 3) (Duff et al. 2017,
    "Building an orthonormal basis, revisited"), the basis the random walk turns in."""
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    b1 = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=1)
    b2 = np.stack([b, sign + y * y * a, -y], axis=1)
    return b1, b2


class GoalPath:
    """World-frame goal of each running trial (B, 3), stepped as docs/model.md "Moving goals" says."""

    def __init__(self, motion, params: Params, dim: int, seed: int, trials: np.ndarray):
        self.m, self.dt, self.dim, self.seed, self.trials = motion, params.dt, dim, seed, trials
        B = len(trials)
        self.g0 = motion.start(params.distance)
        self.pos = np.tile(self.g0, (B, 1))
        self.index = np.zeros(B, np.int64)             # current waypoint
        self.u = np.zeros((B, 3))
        if motion.kind == "linear" and motion.direction is not None:
            self.u[:] = motion.direction
        elif motion.kind in ("linear", "random-walk"):
            r = rng.uniforms(seed, trials, 0, rng.GOAL, 2)
            if dim == 2:
                phi = 2 * np.pi * r[:, 0]
                self.u = np.stack([np.cos(phi), np.sin(phi), np.zeros(B)], axis=1)
            else:
                z, phi = 2 * r[:, 0] - 1, 2 * np.pi * r[:, 1]
                rho = np.sqrt(np.maximum(0.0, 1 - z * z))
                self.u = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)

    def _disc_angles(self, k: int) -> np.ndarray:
        """(B,) the 3D turn direction's angle at step k: twice the polar angle of the first pair of
        elements (2^21 (k + 1) + 2i, + 1) of the GOAL stream that maps into the open unit disc."""
        B = len(self.trials)
        phi = np.full(B, np.nan)
        todo = np.arange(B)
        e = (k + 1) << 21
        while len(todo):
            a = 2 * rng.element(self.seed, self.trials[todo], 0, rng.GOAL, e) - 1
            b = 2 * rng.element(self.seed, self.trials[todo], 0, rng.GOAL, e + 1) - 1
            inside = (a * a + b * b < 1) & (a * a + b * b > 0)
            phi[todo[inside]] = 2 * np.arctan2(b[inside], a[inside])
            todo = todo[~inside]
            e += 2
        return phi

    def take(self, keep: np.ndarray) -> None:
        self.pos, self.index, self.u, self.trials = self.pos[keep], self.index[keep], self.u[keep], self.trials[keep]

    def at(self, k: int) -> np.ndarray:
        """Move to step k (called for k = 0, 1, 2, ... in order) and return (B, 3)."""
        m = self.m
        if k == 0 or m.kind in ("static", "waypoints"):
            return self.pos
        t = k * self.dt
        if m.kind == "linear":
            self.pos = self.g0[None] + m.speed * t * self.u
        elif m.kind == "circle":
            e1 = np.array([1.0, 0.0, 0.0])
            e2 = np.array([0.0, 1.0, 0.0]) if m.plane == "xy" else np.array([0.0, 0.0, 1.0])
            centre = self.g0 - m.radius * e1
            a = 2 * np.pi / m.period * t
            self.pos = np.tile(centre + m.radius * (np.cos(a) * e1 + np.sin(a) * e2), (len(self.pos), 1))
        else:                                           # random walk: move, then turn
            self.pos = self.pos + m.speed * self.dt * self.u
            r = rng.element(self.seed, self.trials, 0, rng.GOAL, k + 1)
            delta = m.turn_angle(self.dim, self.dt)
            if self.dim == 2:
                side = np.where(r < 0.5, 1.0, -1.0)[:, None]
                perp = np.stack([-self.u[:, 1], self.u[:, 0], np.zeros(len(r))], axis=1)
                n = np.cos(delta) * self.u + np.sin(delta) * side * perp
            else:
                b1, b2 = _tangent_basis(self.u)
                phi = self._disc_angles(k)[:, None]
                n = np.cos(delta) * self.u + np.sin(delta) * (np.cos(phi) * b1 + np.sin(phi) * b2)
            self.u = n / np.linalg.norm(n, axis=1, keepdims=True)
        return self.pos


#: the oracle's limits (docs/model.md "Limits"): its sight lines test every segment against every cube
#: (modules^2 x faces work a trial-step), and it keeps arrays of trials x modules x faces
MAX_MODULES = 4096
MAX_TRIAL_FACES = 1 << 25


def check_size(robot: Robot, n_trials: int) -> None:
    """Refuse a run the oracle cannot do within its limits, with one line naming the value."""
    if robot.n_modules > MAX_MODULES:
        raise MhpsimError(f"the oracle (path 'oracle') takes robots of at most {MAX_MODULES} modules, got "
                          f"{robot.n_modules} ({robot.name}); the engine runs it")
    if n_trials * robot.n_modules * robot.n_faces > MAX_TRIAL_FACES:
        raise MhpsimError(f"the oracle (path 'oracle') holds at most {MAX_TRIAL_FACES} trial-faces at once "
                          f"(trials x modules x faces), got {n_trials} x {robot.n_modules} x {robot.n_faces}: "
                          f"run fewer trials")


def run(robot: Robot, controller, params: Params, seed: int, trials: np.ndarray, q0: np.ndarray,
        capture=None) -> dict:
    """Run the trials to the end; arrays ``done_step, reached, final_dist, pump_count, final_g``.

    ``capture(k, slots, state, info)`` is called after each control step with the
    pumps, lines and goal readings of the trials still running.
    """
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot {robot.name} is {robot.dim}D")
    trials = np.asarray(trials, dtype=np.int64)
    check_size(robot, len(trials))
    params.check_distance(robot)
    params.check_step(robot)
    B = len(trials)
    n_sub = auto_substeps(robot, params)
    per_face = face_wrenches(robot, params)
    path = GoalPath(params.goal_motion, params, robot.dim, seed, trials)
    course = params.goal_motion.waypoints
    act = robot.ext_active
    mods, faces = robot.ext_module[act], robot.ext_face[act]
    state = State.at_rest(q0)
    pos = np.arange(B)
    out = {"done_step": np.zeros(B, np.int64), "reached": np.zeros(B, bool), "final_dist": np.zeros(B),
           "pump_count": np.zeros(B, np.int64), "final_g": np.zeros((B, 3)),
           "goal_steps": np.full((B, len(course)), -1, np.int64)}
    twists = quasistatic.TwistCache(robot, params.drag) if params.quasi_static else None
    burst = params.noise_model == "burst"
    N, nf = robot.n_modules, robot.n_faces
    states = (Bursts((B, N, nf)), Bursts((B, N, nf)), Bursts((B, len(mods)))) if burst else None
    memory = controller.init_memory(B) if controller.kind == "centralized" else None
    S = len(getattr(controller, "state_names", ()))
    mstate = np.broadcast_to(np.array(controller.state_init, bool), (B, N, S)).copy() if S else None
    for k in range(params.n_steps + 1):
        R = state.rot
        goal = path.at(k)
        g = rot.apply_t(R, goal - state.pos)
        dist = distance(robot, g)
        hit = dist <= params.goal_radius
        for j in np.nonzero(hit)[0] if course else ():       # waypoints: face 1 moves the goal on
            while hit[j] and 1 in contact_faces(robot, g[j]):
                out["goal_steps"][pos[j], path.index[j]] = k
                if path.index[j] + 1 == len(course):
                    break
                path.index[j] += 1
                path.pos[j] = course[path.index[j]]
                g[j] = rot.apply_t(R[j:j + 1], path.pos[j:j + 1] - state.pos[j:j + 1])[0]
                dist[j] = distance(robot, g[j:j + 1])[0]
                hit[j] = dist[j] <= params.goal_radius
        end = hit | (k == params.n_steps)
        if end.any():
            i = pos[end]
            out["done_step"][i], out["reached"][i] = k, hit[end]
            out["final_dist"][i], out["final_g"][i] = dist[end], g[end]
            keep = ~end
            pos, state, g, R = pos[keep], state.take(keep), g[keep], R[keep]
            path.take(keep)
            if mstate is not None:
                mstate = mstate[keep]
            if len(pos) == 0:
                break
        if controller.kind == "centralized":
            pumps = controller.act(robot, g, memory, pos, params.dt)
            lines = np.zeros((len(pos), 0), bool)
            d = visible_bruteforce(robot, g)[:, mods, faces]
        else:
            sub = None if states is None else [_take(b, pos) for b in states[:2]]
            c, dd = sense(robot, params, g, seed, trials[pos], k, sub)
            if states is not None:
                for full, part in zip(states[:2], sub):
                    full.end[pos], full.value[pos] = part.end, part.value
            pumps, lines, nxt = boolean_act(robot, controller, c, dd, mstate)
            if mstate is not None:
                mstate = nxt
            d = dd[:, mods, faces]
        if params.actuation_noise > 0:
            part = None if states is None else _take(states[2], pos)
            pumps = _noisy(params, pumps, seed, trials[pos], k, rng.ACTUATION, rng.HELD_ACTUATION, pumps.shape[1], part)
            if part is not None:
                states[2].end[pos], states[2].value[pos] = part.end, part.value
        if capture is not None:
            capture(k, pos, state, {"pumps": pumps, "lines": lines, "d": d, "goal": path.pos})
        out["pump_count"][pos] += pumps.sum(axis=1)
        wrench = np.zeros((len(pos), 6))
        for f in range(len(per_face)):                      # face by face
            wrench += pumps[:, f:f + 1] * per_face[f][None]
        if params.quasi_static:
            state = quasistatic.step(robot, params, state, wrench, twists, R)
        else:
            state = step(robot, params, state, wrench, n_sub, drag_wrench_reference, R)
        if not np.all(np.isfinite(state.pos)):
            raise MhpsimError("simulation became non-finite; choose a smaller --dt")
    return out
