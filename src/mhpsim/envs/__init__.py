"""Learning interfaces (docs/learning.md): ``import mhpsim.envs`` registers the Gymnasium id
``mhpsim/PoseControl-v0``; ``modular_parallel_env(size=(A1, A2, A3), **options)`` returns a
PettingZoo ``ParallelEnv`` with one agent per module.  Needs ``pip install 'mhpsim[rl]'``."""
from __future__ import annotations

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - the optional extra is missing
    raise ImportError("mhpsim.envs needs Gymnasium and PettingZoo: pip install 'mhpsim[rl]'") from e

from mhpsim.envs.core import OPTIONS, Trial, controller_policy

ENV_ID = "mhpsim/PoseControl-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="mhpsim.envs.pose:PoseControlEnv", max_episode_steps=None)


def vector_env(num_envs: int = 16, **options):
    """A Gymnasium VectorEnv stepping ``num_envs`` trials in one compiled call (:mod:`mhpsim.envs.vector`)."""
    from mhpsim.envs.vector import PoseControlVectorEnv
    return PoseControlVectorEnv(num_envs, **options)


def table_policy(controller, robot, threads: int | None = None):
    """A compiled batch policy obs (B, F) -> pumps (B, F) for a Boolean controller (:mod:`mhpsim.envs.vector`)."""
    from mhpsim.envs.vector import table_policy as _tp
    return _tp(controller, robot, threads=threads)


def modular_parallel_env(**options):
    """A PettingZoo ParallelEnv in which every module is an agent (:mod:`mhpsim.envs.modular`)."""
    from mhpsim.envs.modular import ModularParallelEnv
    return ModularParallelEnv(**options)


__all__ = ["ENV_ID", "OPTIONS", "Trial", "controller_policy", "modular_parallel_env", "table_policy", "vector_env"]
