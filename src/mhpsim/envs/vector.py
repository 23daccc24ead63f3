"""``PoseControlVectorEnv``: many trials of ``mhpsim/PoseControl-v0`` in one compiled call
(a ``gymnasium.vector.VectorEnv``; docs/learning.md).

Spaces, reward and episode ends as :mod:`mhpsim.envs.pose`.  Autoreset: Gymnasium's
``next-step`` mode — after a row's episode ends, the next ``step`` starts its next trial
(its action is ignored, reward 0).  Trials: ``reset(seed=S)`` gives row i trial i; every
later episode takes the next unused trial index, rows in order, so the episodes of one
run are trials 0, 1, 2, ... of ``mhpsim run --seed S``.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mhpsim.engine import kernels
from mhpsim.engine.plan import Physics, faces_of, new_work
from mhpsim.engine.trials import check_threads, initial_quaternions
from mhpsim.envs.core import build
from mhpsim.errors import MhpsimError

MAX_ENVS = 100_000


class PoseControlVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 16, threads: int | None = None, **options):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_ENVS:
            raise MhpsimError(f"num_envs must be an integer in [1, {MAX_ENVS}], got {num_envs!r}")
        robot, params = build(options)
        self.robot, self.params = robot, params
        self.phys = Physics(robot, params)
        self.face_mod, self.face_bit = faces_of(robot)
        F = len(self.face_mod)
        n = self.num_envs = int(num_envs)
        self.single_observation_space = spaces.MultiBinary(F)
        self.single_action_space = spaces.MultiBinary(F)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        from mhpsim.engine.plan import default_threads
        threads = check_threads(threads)
        self.threads = max(1, min(threads or default_threads(), int(num_envs)))
        self.works = [new_work(robot, self.phys.sense) for _ in range(self.threads)]
        self.work = self.works[0]
        self.out = self.phys.new_out(n)
        z = lambda *s: np.zeros(s)
        self.X, self.V, self.W, self.GW, self.GU = z(n, 3), z(n, 3), z(n, 3), z(n, 3), z(n, 3)
        self.Q, self.GI, self.GK = z(n, 4), np.zeros(n, np.int64), np.zeros(n, np.uint64)
        self.ks, self.counts = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self.obs, self.dist = np.zeros((n, F), np.bool_), np.zeros(n)
        self.done, self.ended = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        self.trials = np.zeros(n, np.int64)
        self.seed, self.next_trial = 0, 0
        self._pool = None

    def close(self, **kwargs):
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

    def _start(self, rows: np.ndarray) -> None:
        for b in rows:
            self.trials[b] = self.next_trial
            self.next_trial += 1
        q0 = np.zeros((self.num_envs, 4))
        q0[rows] = initial_quaternions(self.robot, self.seed, self.trials[rows])
        p = self.phys
        kernels.env_batch_start(p.body, p.motion, p.geometry, p.sense, self.work, self.out, np.uint64(self.seed),
                                self.trials, q0, np.ascontiguousarray(rows, np.int64), self.ks, self.counts, self.X,
                                self.V, self.Q, self.W, self.GW, self.GU, self.GI, self.GK, self.face_mod,
                                self.face_bit, self.obs, self.dist, self.done)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise MhpsimError(f"unknown reset option(s) {', '.join(map(repr, sorted(options)))}")
        if seed is not None:
            self.seed = int(seed)
        self.next_trial = 0
        self._start(np.arange(self.num_envs))
        self.ended[:] = False
        return self.obs.astype(np.int8), {"trial": self.trials.copy(), "distance": self.dist.copy()}

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs, self.single_action_space.n):
            raise MhpsimError(f"actions must have shape {(self.num_envs, self.single_action_space.n)}, got {a.shape}")
        a = np.ascontiguousarray(a.astype(np.bool_))
        n = self.num_envs
        rewards, term, trunc = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
        restart = np.nonzero(self.ended)[0]
        active = ~self.ended
        before = self.dist.copy()
        p = self.phys
        def run(t, mask):
            kernels.env_batch_step(p.body, p.motion, p.drag, p.axis_res, p.geometry, p.sense, self.works[t], self.out,
                                   np.uint64(self.seed), self.trials, mask, self.ks, self.counts, self.X, self.V,
                                   self.Q, self.W, self.GW, self.GU, self.GI, self.GK, p.per_face, a, self.face_mod,
                                   self.face_bit, self.obs, self.dist, self.done)
        if self.threads == 1:
            run(0, active)
        else:                   # rows split between threads, each with its own scratch (results do not change)
            from concurrent.futures import ThreadPoolExecutor
            bounds = np.linspace(0, n, self.threads + 1).astype(int)
            masks = []
            for t in range(self.threads):
                m = np.zeros(n, np.bool_)
                m[bounds[t]:bounds[t + 1]] = active[bounds[t]:bounds[t + 1]]
                masks.append(m)
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.threads)
            list(self._pool.map(run, range(self.threads), masks))
        if (self.out.status[active] != 0).any():
            raise MhpsimError("the simulation became non-finite; choose a smaller dt")
        rewards[active] = (before[active] - self.dist[active]) / self.params.distance
        info = {"success": np.zeros(n, bool), "reached": np.zeros(n, bool), "time": np.full(n, np.nan),
                "pump_seconds": np.zeros(n), "trial": self.trials.copy()}
        ended = active & self.done
        if ended.any():
            from mhpsim.physics.contact import contact_faces
            dt = self.params.dt
            for b in np.nonzero(ended)[0]:
                reached = bool(self.out.reached[b])
                ok = reached and 1 in contact_faces(self.robot, self.out.final_g[b])
                info["success"][b], info["reached"][b] = ok, reached
                info["time"][b] = round(self.ks[b] * dt, 9) if reached else np.nan
                info["pump_seconds"][b] = self.counts[b] * dt
                term[b], trunc[b] = reached, not reached
                rewards[b] += 1.0 if ok else 0.0
        if len(restart):
            self._start(restart)
        self.ended = ended
        return self.obs.astype(np.int8), rewards, term, trunc, info


def table_policy(controller, robot, threads: int | None = None):
    """A compiled batch policy for a Boolean controller: obs (B, F) -> pump bits (B, F), the
    per-module policies and wired-OR lines (the paper's semantics) on the faces' readings.
    Rows are split between ``threads`` threads (default: all cores, ``$MHPSIM_THREADS``) when
    there are at least 64; the result does not depend on it."""
    if getattr(controller, "kind", None) != "boolean":
        raise MhpsimError(f"controller {getattr(controller, 'name', controller)!r} is not a Boolean controller")
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot is {robot.dim}D")
    nf = robot.n_faces
    fm, fb = faces_of(robot)
    surf = np.unique(fm)                                   # modules with an actuated face
    pos = np.full(robot.n_modules, -1, np.int64)
    pos[surf] = np.arange(len(surf))
    face_pos = np.ascontiguousarray(pos[fm], np.int64)
    c_all = (robot.contact[:, :nf].astype(np.int64) << np.arange(nf)).sum(axis=1)
    lt = np.ascontiguousarray(controller.line_table, np.uint8)
    pt = np.ascontiguousarray(controller.pump_table, np.uint8)
    others = np.setdiff1d(np.arange(robot.n_modules), surf)
    lines0 = int(np.bitwise_or.reduce(lt[c_all[others]])) if len(others) else 0   # they never see the goal
    surf_c = np.ascontiguousarray(c_all[surf], np.int16)
    from mhpsim.engine.plan import default_threads
    n_threads = check_threads(threads) or default_threads()
    pool: list = []

    def act(obs):
        o = np.ascontiguousarray(np.asarray(obs).astype(np.bool_))
        if o.ndim != 2 or o.shape[1] != len(fm):
            raise MhpsimError(f"observations must have shape (B, {len(fm)}), got {o.shape}")
        B = o.shape[0]
        out = np.zeros(o.shape, np.bool_)
        scratch = np.empty((B, len(surf)), np.int16)          # per-module inputs (< 2^14)
        run = lambda ab: kernels.table_policy_batch(lt, pt, nf, lines0, surf_c, face_pos, fb, o, scratch, out, *ab)
        if n_threads == 1 or B < 64:
            run((0, B))
        else:
            bounds = np.linspace(0, B, n_threads + 1).astype(int)
            if not pool:
                pool.append(ThreadPoolExecutor(n_threads))
            list(pool[0].map(run, zip(bounds[:-1], bounds[1:])))
        return out
    return act
