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
* contact: the distance to every cube.

Random numbers: the same streams as the engine for initial orientations and
actuation noise (so noise-free and actuation-noise trials are the same trials), one
uniform per sensor for sensor noise (stream SENSOR; the engine draws the same
distribution from its own stream, see docs/model.md "Noise").  Quasi-static motion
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


def sense(robot: Robot, params: Params, g: np.ndarray, seed: int, trials: np.ndarray, k: int):
    """(c (B, N, nf), d (B, N, nf)) readings at step k: brute-force sight lines, per-sensor noise."""
    d = visible_bruteforce(robot, g)
    B, N, nf = d.shape
    c = np.broadcast_to(robot.contact[None], d.shape)
    if params.sensor_noise > 0:
        u = rng.uniforms(seed, trials, k, rng.SENSOR, N * nf).reshape(B, N, nf)
        d = rng.corrupt(d, params.sensor_noise, u)
        if params.contact_noise:
            u = rng.uniforms(seed, trials, k, rng.CONTACT, N * nf).reshape(B, N, nf)
            c = rng.corrupt(c, params.sensor_noise, u)
    return c, d


def boolean_act(robot: Robot, ctl, c: np.ndarray, d: np.ndarray):
    """(pumps (B, F) of the actuated outer faces, lines (B, M)) by direct expression evaluation."""
    shape = c.shape[:2]
    env = {}
    for i in range(ctl.n_faces):
        env[f"c{i + 1}"] = c[..., i]
        env[f"d{i + 1}"] = d[..., i]
    lines = np.zeros(shape[:1] + (ctl.num_lines,), bool)
    for k, name in enumerate(ctl.line_names):
        per_module = evaluate_array(ctl.equations[name].expr, env, shape)
        lines[:, k] = per_module.any(axis=1)               # wired OR over modules
        env[name] = np.broadcast_to(lines[:, k:k + 1], shape)
    pumps = np.stack([evaluate_array(ctl.equations[f"p{i + 1}"].expr, env, shape)
                      for i in range(ctl.n_faces)], axis=-1)  # (B, N, nf)
    act = robot.ext_active
    return pumps[:, robot.ext_module[act], robot.ext_face[act]], lines


def run(robot: Robot, controller, params: Params, seed: int, trials: np.ndarray, q0: np.ndarray,
        capture=None) -> dict:
    """Run the trials to the end; arrays ``done_step, reached, final_dist, pump_count, final_g``.

    ``capture(k, slots, state, info)`` is called after each control step with the
    pumps, lines and goal readings of the trials still running.
    """
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot {robot.name} is {robot.dim}D")
    params.check_distance(robot)
    trials = np.asarray(trials, dtype=np.int64)
    B = len(trials)
    n_sub = auto_substeps(robot, params)
    per_face = face_wrenches(robot, params)
    goal = np.array([params.distance, 0.0, 0.0])
    act = robot.ext_active
    mods, faces = robot.ext_module[act], robot.ext_face[act]
    state = State.at_rest(q0)
    pos = np.arange(B)
    out = {"done_step": np.zeros(B, np.int64), "reached": np.zeros(B, bool), "final_dist": np.zeros(B),
           "pump_count": np.zeros(B, np.int64), "final_g": np.zeros((B, 3))}
    twists = quasistatic.TwistCache(robot, params.drag) if params.quasi_static else None
    memory = controller.init_memory(B) if controller.kind == "centralized" else None
    for k in range(params.n_steps + 1):
        R = state.rot
        g = rot.apply_t(R, goal[None] - state.pos)
        dist = distance(robot, g)
        hit = dist <= params.goal_radius
        end = hit | (k == params.n_steps)
        if end.any():
            i = pos[end]
            out["done_step"][i], out["reached"][i] = k, hit[end]
            out["final_dist"][i], out["final_g"][i] = dist[end], g[end]
            keep = ~end
            pos, state, g, R = pos[keep], state.take(keep), g[keep], R[keep]
            if len(pos) == 0:
                break
        if controller.kind == "centralized":
            pumps = controller.act(robot, g, memory, pos, params.dt)
            lines = np.zeros((len(pos), 0), bool)
            d = visible_bruteforce(robot, g)[:, mods, faces]
        else:
            c, dd = sense(robot, params, g, seed, trials[pos], k)
            pumps, lines = boolean_act(robot, controller, c, dd)
            d = dd[:, mods, faces]
        if params.actuation_noise > 0:
            u = rng.uniforms(seed, trials[pos], k, rng.ACTUATION, pumps.shape[1])
            pumps = rng.corrupt(pumps, params.actuation_noise, u)
        if capture is not None:
            capture(k, pos, state, {"pumps": pumps, "lines": lines, "d": d})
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
