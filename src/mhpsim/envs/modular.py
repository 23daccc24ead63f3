"""``modular_parallel_env(...)``: every module is an agent (PettingZoo ``ParallelEnv``; docs/learning.md).

* agents ``module_0 .. module_{N-1}`` (all modules, interior ones included);
* observation of a module: ``MultiBinary(4 dim + M)``, its contact bits c1..c2N, goal
  readings d1..d2N and the M line states;
* action: ``MultiBinary(2 dim + M)``, its pump bits p1..p2N (pumps of joined faces move
  no fluid out of the robot and have no effect) and the lines it drives;
* lines are the wired OR of the drives; **choice**: a module reads the lines driven at
  the previous step (the agents act at once, so a drive can only be seen a step later;
  the paper's controllers read the same step's lines — use ``mhpsim run`` for them);
* one shared team reward (as ``PoseControl-v0``: progress, +1 for success); every agent
  terminates or truncates together.
"""
from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mhpsim.envs.core import Trial, build
from mhpsim.errors import MhpsimError


class ModularParallelEnv(ParallelEnv):
    metadata = {"name": "mhpsim_modular_v0", "render_modes": []}

    def __init__(self, lines: int = 2, **options):
        if isinstance(lines, bool) or not isinstance(lines, int) or not 0 <= lines <= 8:
            raise MhpsimError(f"lines must be an integer in [0, 8], got {lines!r}")
        robot, params = build(options)
        self.sim = Trial(robot, params)
        self.M = lines
        self.nf = robot.n_faces
        self.possible_agents = [f"module_{i}" for i in range(robot.n_modules)]
        self.agents = []
        self._seed, self._next = 0, 0
        self._lines = np.zeros(lines, bool)
        self._ext = {}
        for f, (m, b) in enumerate(zip(self.sim.face_mod, self.sim.face_bit)):
            self._ext[(int(m), int(b))] = f

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.MultiBinary(2 * self.nf + self.M)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.MultiBinary(self.nf + self.M)

    def _observe(self):
        c, d = self.sim.module_bits()
        lines = np.broadcast_to(self._lines, (len(c), self.M))
        obs = np.concatenate([c, d, lines], axis=1).astype(np.int8)
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._seed, self._next = int(seed), 0
        trial = (options or {}).get("trial", self._next)
        self._next = int(trial) + 1
        self.sim.reset(self._seed, int(trial))
        self._dist = self.sim.distance
        self._lines = np.zeros(self.M, bool)
        self.agents = list(self.possible_agents)
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions):
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise MhpsimError(f"actions missing for {len(missing)} agent(s), e.g. {missing[0]!r}")
        F = self.sim.F
        pumps = np.zeros(F, bool)
        drive = np.zeros(self.M, bool)
        for i, a in enumerate(self.possible_agents):
            act = np.asarray(actions[a])
            if act.shape != (self.nf + self.M,):
                raise MhpsimError(f"action of {a} must be {self.nf + self.M} bits, got shape {act.shape}")
            for b in range(self.nf):
                f = self._ext.get((i, b))
                if f is not None and act[b]:
                    pumps[f] = True
            drive |= act[self.nf:].astype(bool)
        self.sim.step(pumps)
        self._lines = drive
        dist = self.sim.distance
        reward = (self._dist - dist) / self.sim.params.distance
        self._dist = dist
        info = {}
        term = trunc = False
        if self.sim.done:
            rec = self.sim.record()
            info = rec
            term, trunc = rec["reached"], not rec["reached"]
            reward += 1.0 if rec["success"] else 0.0
        obs = self._observe()
        agents = self.agents
        rewards = {a: float(reward) for a in agents}
        terminations = {a: term for a in agents}
        truncations = {a: trunc for a in agents}
        infos = {a: dict(info) for a in agents}
        if term or trunc:
            self.agents = []
        return obs, rewards, terminations, truncations, infos
