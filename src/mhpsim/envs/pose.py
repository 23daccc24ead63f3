"""``mhpsim/PoseControl-v0``: the whole robot as one Gymnasium agent (docs/learning.md).

* observation: ``MultiBinary(F)``, the goal reading of each actuated outer face (F of them,
  in ``robot.ext_active`` order), noise-free;
* action: ``MultiBinary(F)``, the pump of each actuated outer face;
* reward: the progress towards the goal, (distance before − distance after) / D per step,
  plus 1 when the goal is touched by face 1 (the paper's success);
* ``terminated``: the goal was touched (any face); ``truncated``: the time limit T;
* ``reset(seed=S)`` starts trial 0 of base seed S, later resets without a seed the next
  trials (1, 2, ...), ``reset(options={"trial": i})`` trial i: episode i of seed S is trial
  i of ``mhpsim run --seed S`` (same orientation, same goal motion);
* ``info``: ``distance``, and at the end the trial's record (``success``, ``time``, ...).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mhpsim.envs.core import Trial, build
from mhpsim.errors import MhpsimError


class PoseControlEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **options):
        if render_mode not in (None, "rgb_array"):
            raise MhpsimError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        robot, params = build(options)
        self.sim = Trial(robot, params)
        F = self.sim.F
        self.observation_space = spaces.MultiBinary(F)
        self.action_space = spaces.MultiBinary(F)
        self._seed, self._next = 0, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._seed, self._next = int(seed), 0
        opts = dict(options or {})
        trial = opts.pop("trial", self._next)
        if opts:
            raise MhpsimError(f"unknown reset option(s) {', '.join(map(repr, sorted(opts)))} (known: 'trial')")
        if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or trial < 0:
            raise MhpsimError(f"reset option trial must be a non-negative integer, got {trial!r}")
        self._next = int(trial) + 1
        obs = self.sim.reset(self._seed, int(trial))
        self._dist = self.sim.distance
        return obs.astype(np.int8), {"distance": self._dist, "trial": int(trial)}

    def step(self, action):
        if not self.action_space.contains(np.asarray(action, dtype=np.int8)):
            raise MhpsimError(f"action must be {self.sim.F} bits (MultiBinary({self.sim.F})), got "
                              f"shape {np.shape(action)}")
        obs = self.sim.step(np.asarray(action).astype(bool))
        dist = self.sim.distance
        D = self.sim.params.distance
        reward = (self._dist - dist) / D
        self._dist = dist
        info = {"distance": dist}
        terminated = truncated = False
        if self.sim.done:
            rec = self.sim.record()
            info.update(rec)
            terminated = rec["reached"]
            truncated = not terminated
            reward += 1.0 if rec["success"] else 0.0
        return obs.astype(np.int8), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from mhpsim.viz.pictures import snapshot
        w = self.sim.work
        fig = plt.figure(figsize=(4, 4))
        ax = fig.add_subplot(projection="3d") if self.sim.robot.dim == 3 else fig.add_subplot()
        snapshot(self.sim.robot, w.x.copy(), w.q.copy(), w.goal_w.copy(), None, self.sim.obs,
                 title=f"t = {self.sim.k * self.sim.params.dt:.1f} s", ax=ax, frame_goal=True, legend=False)
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        plt.close(fig)
        return img
