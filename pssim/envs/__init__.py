"""Reinforcement-learning environments over any pssim world (the ``rl`` extra: PettingZoo, Gymnasium).

- :class:`SwarmParallelEnv`: a PettingZoo ``ParallelEnv``, every agent of the swarm acting
  (observation: the 9-state percept, optionally with the raw angles; action: one of the m
  turns; reward: the paper's, docs/model.md sections 2, 3 and 7).
- :class:`SwarmGymEnv`: a Gymnasium ``Env``, one agent learning among agents that follow a
  given H (default the shipped policy); registered as ``pssim/SwarmNav-v0`` (point agents) and
  ``pssim/SwarmNavPyBullet-v0`` (robots in PyBullet, ``robots.envs.pybullet_gym_env``), each with
  ``max_episode_steps`` its default episode length (``gymnasium.make(..., max_episode_steps=S)``
  for a scenario of S steps).
- :class:`SwarmVectorEnv`: B independent point-agent swarms x N agents as arrays in one
  Gymnasium ``VectorEnv`` (the VMAS style), stepped in one numba call; swarm b equals a
  separate :class:`SwarmParallelEnv` on the same seed (``pssim.envs.vector``).
- :class:`SwarmTask`: the numpy task both are built on (world, seeds, percept, reward).
- :class:`DotRenderer`: the numpy-only frames of ``render_mode="rgb_array"``.

Worlds: the point-agent world of a :class:`~pssim.config.ScenarioConfig` by default, or any
:class:`~pssim.world.World` (or a callable returning one); PyBullet robots come from the robots
layer, ``robots.envs.pybullet_parallel_env`` and ``robots.envs.pybullet_gym_env``.
"""

from ..config import ScenarioConfig
from ._deps import MissingExtraError, gymnasium
from .parallel import SwarmParallelEnv
from .render import DotRenderer
from .single import SwarmGymEnv
from .task import EnvError, Percept, SwarmTask
from .vector import SwarmVectorEnv

GYM_ID = "pssim/SwarmNav-v0"
PYBULLET_GYM_ID = "pssim/SwarmNavPyBullet-v0"
#: the episode lengths of the registered envs: the default scenario's (the paper's) steps, and
#: ``robots.envs.pybullet_gym_env``'s default ``steps`` (robots is named by its entry point only:
#: pssim imports no robots code)
GYM_MAX_EPISODE_STEPS = ScenarioConfig().steps
PYBULLET_GYM_MAX_EPISODE_STEPS = 3000

if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="pssim.envs.single:SwarmGymEnv",
                       max_episode_steps=GYM_MAX_EPISODE_STEPS)
if PYBULLET_GYM_ID not in gymnasium.registry:
    gymnasium.register(id=PYBULLET_GYM_ID, entry_point="robots.envs:pybullet_gym_env",
                       max_episode_steps=PYBULLET_GYM_MAX_EPISODE_STEPS)


def parallel_env(*args, **kwargs) -> SwarmParallelEnv:
    """PettingZoo's customary constructor: ``SwarmParallelEnv(*args, **kwargs)``."""
    return SwarmParallelEnv(*args, **kwargs)


__all__ = ["DotRenderer", "EnvError", "GYM_ID", "GYM_MAX_EPISODE_STEPS", "MissingExtraError", "PYBULLET_GYM_ID",
           "PYBULLET_GYM_MAX_EPISODE_STEPS", "Percept", "SwarmGymEnv", "SwarmParallelEnv", "SwarmTask", "SwarmVectorEnv", "parallel_env"]
