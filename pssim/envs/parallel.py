"""The PettingZoo ``ParallelEnv`` view: every agent of the swarm acts at every step."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import AgentConfig, ScenarioConfig
from ._deps import ParallelEnv, spaces
from ._shared import RENDER_MODES, Renderer, Rendering, agent_observation, global_state, observation_space, state_space
from .task import EnvError, SwarmTask, WorldArg


#: one immutable np.int64 per state value, as an object array: ``_STATE_VALUES[states].tolist()``
#: is the observations' values in one C pass
_STATE_VALUES = np.array([np.int64(s) for s in range(9)] + [None], dtype=object)[:9]


class SwarmParallelEnv(Rendering, ParallelEnv):
    """N PS agents navigating to the target, as a PettingZoo parallel environment.

    Agents are ``"agent_0" .. "agent_{N-1}"`` (agent i is the world's agent i). Each observes
    its percept state, ``Discrete(9)`` (docs/model.md, section 2), or with ``angles=True`` a
    ``Dict(state=Discrete(9), angles=Box(-pi, pi, (2,)))`` adding theta_n and theta_t in
    radians; each acts with ``Discrete(m)`` (action a turns by (a - (m-1)/2) dtheta) and earns
    the paper's reward (section 7). There is no terminal state: every agent is truncated after
    ``scenario.steps`` steps and ``agents`` is then empty. :meth:`state` is the global state
    (``state_space``, a ``Box`` of ``4 N + 2`` float32: positions, headings as unit vectors, the
    target), for centralised training. The dicts :meth:`reset` and :meth:`step` return list the
    agents in ``possible_agents`` order (so ``np.fromiter(obs.values(), np.int64)`` reads the
    states of agents 0 .. N-1); actions may come in any key order.

    Args:
        scenario: the task (default the paper's); with ``world`` given, the world's.
        agent: :class:`AgentConfig` (k, m, dtheta_deg, theta_th_deg, sigma_deg, w_d, w_o).
        world: a :class:`pssim.world.World`, a zero-argument callable returning one (then the
            env closes it), or None for the point-agent world (``robots.envs`` builds PyBullet).
        angles: add the raw angles to the observations.
        render_mode: None or ``"rgb_array"``.
        renderer: callable(observation) -> (H, W, 3) uint8 RGB; default :class:`DotRenderer`.

    Attributes:
        task: the :class:`SwarmTask` (its ``world``, ``observation``, ``percept``, ``t``).
    """

    metadata = {"name": "pssim_swarm_v0", "render_modes": list(RENDER_MODES), "render_fps": 30,
                "is_parallelizable": True}

    def __init__(self, scenario: ScenarioConfig | None = None, agent: AgentConfig | None = None, *,
                 world: WorldArg = None, angles: bool = False, render_mode: str | None = None,
                 renderer: Renderer | None = None):
        self._init_render(render_mode, renderer)
        self.task = SwarmTask(scenario, agent, world=world, angles=angles)
        self.possible_agents = [f"agent_{i}" for i in range(self.task.n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_space, act_space = observation_space(angles), spaces.Discrete(self.task.m)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = state_space(self.task.n)
        self.agents: list[str] = []
        self._all_false = dict.fromkeys(self.possible_agents, False)

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[self._check_agent(agent)]

    def state(self) -> np.ndarray:
        """The global state: x, y of every agent, cos, sin of every heading, the target's x, y
        (float32, world units); after the last step, the final state."""
        return global_state(self.task)

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise EnvError(f"unknown agent {agent!r}; agents are agent_0 .. agent_{self.task.n - 1}")
        return agent

    def _observations(self) -> dict[str, Any]:
        p = self.task.percept
        if p.angles is None:  # agent_observation's np.int64 (immutable: one object per state value)
            return dict(zip(self.possible_agents, _STATE_VALUES[p.states].tolist()))
        return {a: agent_observation(p, i) for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | np.random.SeedSequence | None = None, options: dict | None = None):
        self.task.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise EnvError("no live agents: call reset() first" if self.task.observation is None
                           else "the episode is over (every agent was truncated); call reset()")
        if not isinstance(actions, dict):
            raise EnvError(f"actions must be a dict {{agent: action index}}, got {type(actions).__name__}")
        if list(actions) == self.possible_agents:  # keys in agent order (a dict built over the agents)
            vals = list(actions.values())
        else:
            if actions.keys() != self._index.keys():  # every agent is live until all are truncated
                missing = [a for a in self.agents if a not in actions]
                extra = [a for a in actions if a not in self._index]
                raise EnvError(f"actions must name every live agent once: missing {missing[:3]}"
                               f"{'...' if len(missing) > 3 else ''}, unknown {extra[:3]}")
            vals = list(map(actions.__getitem__, self.possible_agents))
        acts = None
        if all(issubclass(t, (int, np.integer)) and not issubclass(t, (bool, np.bool_)) for t in set(map(type, vals))):
            try:
                acts = np.array(vals, dtype=np.int64)  # Python or numpy integers (the common case, one pass)
            except OverflowError:  # beyond int64: the loop below names it
                acts = None
        if acts is None:
            acts = np.empty(len(vals), dtype=np.int64)
            for i, a in enumerate(self.possible_agents):
                v = np.asarray(actions[a])
                if v.shape != () or not np.issubdtype(v.dtype, np.integer):
                    raise EnvError(f"action of {a} must be one integer index, got {actions[a]!r}")
                acts[i] = int(v)
        _, R, truncated = self.task.step(acts)
        obs = self._observations()
        rewards = self._all_false.copy()  # the agents' keys, then the values (faster than a new dict)
        rewards.update(zip(self.possible_agents, R.tolist()))
        terminations = self._all_false.copy()  # a copy of a same-keyed dict: faster than building one
        truncations = dict.fromkeys(self.possible_agents, True) if truncated else self._all_false.copy()
        infos = {a: {} for a in self.possible_agents}
        if truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        return self._frame(self.task)

    def close(self) -> None:
        self.task.close()
