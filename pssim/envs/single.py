"""The Gymnasium single-agent view: one agent learns among agents that follow a given H."""

from __future__ import annotations

import numpy as np

from ..config import AgentConfig, ScenarioConfig
from ..model import sample_actions
from ..policy import Policy, load_policy
from ._deps import gymnasium, spaces
from ._shared import RENDER_MODES, Renderer, Rendering, agent_observation, observation_space
from .task import EnvError, SwarmTask, WorldArg


def _policy_h(policy, agent: AgentConfig) -> np.ndarray:
    """The (9, m) H the other agents sample from, checked against the env's actions."""
    if policy is None:
        policy = load_policy()
    if isinstance(policy, Policy):
        if abs(policy.dtheta_deg - agent.dtheta_deg) > 1e-12:
            raise EnvError(f"the policy's actions turn by multiples of {policy.dtheta_deg:g} deg, the env's "
                           f"by {agent.dtheta_deg:g} deg (agent.dtheta_deg)")
        H = policy.H
    else:
        H = np.asarray(policy, dtype=np.float64)
        if H.ndim != 2 or H.shape[0] != 9 or not np.all(np.isfinite(H)) or not np.all(H > 0):
            raise EnvError(f"policy must be a pssim Policy or a (9, m) array of positive numbers, got shape {H.shape}")
    if H.shape[1] != agent.m:
        raise EnvError(f"the policy has m = {H.shape[1]} actions, the env agent.m = {agent.m}")
    return np.array(H, dtype=np.float64)


class SwarmGymEnv(Rendering, gymnasium.Env):
    """Agent ``learner`` of the swarm as a Gymnasium environment; the others follow ``policy``.

    Every step the other agents draw their actions from the given H with
    :func:`pssim.model.sample_actions`, one uniform per agent from the episode's action stream
    (the stream :func:`pssim.rollout.rollout` uses for the same seed); the learner's action
    replaces its own draw. Observation, action and reward are the learner's, as in
    :class:`~pssim.envs.SwarmParallelEnv`; ``truncated`` comes after ``scenario.steps`` steps,
    ``terminated`` never.

    Args:
        scenario, agent, world, angles, render_mode, renderer: as for ``SwarmParallelEnv``.
        policy: the others' H: a :class:`pssim.policy.Policy` (default the shipped
            :func:`pssim.policy.load_policy`) or a (9, m) array.
        learner: index of the learning agent.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(self, scenario: ScenarioConfig | None = None, agent: AgentConfig | None = None, *,
                 world: WorldArg = None, policy: Policy | np.ndarray | None = None, learner: int = 0,
                 angles: bool = False, render_mode: str | None = None, renderer: Renderer | None = None):
        self._init_render(render_mode, renderer)
        if policy is None:
            policy = load_policy()
        if agent is None:  # the agent the others' policy was learned for (k, m, dtheta, theta_th)
            agent = (AgentConfig(k=policy.k, m=policy.m, dtheta_deg=policy.dtheta_deg, theta_th_deg=policy.theta_th_deg)
                     if isinstance(policy, Policy) else AgentConfig())
        if not isinstance(agent, AgentConfig):
            raise EnvError(f"agent must be a pssim.config.AgentConfig, got {type(agent).__name__}")
        H = _policy_h(policy, agent)
        self.task = SwarmTask(scenario, agent, world=world, angles=angles)
        if not (isinstance(learner, (int, np.integer)) and 0 <= learner < self.task.n):
            self.task.close()
            raise EnvError(f"learner must be an agent index in 0..{self.task.n - 1}, got {learner!r}")
        self.H = H
        self.learner = int(learner)
        self.observation_space = observation_space(angles)
        self.action_space = spaces.Discrete(self.task.m)
        self.last_actions: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        p = self.task.reset(seed)  # checks the seed
        # Gymnasium's own np_random (seeded here from the same integer) is left to the caller:
        # the dynamics draw from the task's SeedSequence streams
        super().reset(seed=int(seed) if isinstance(seed, (int, np.integer)) else None)
        self.last_actions = None
        return agent_observation(p, self.learner), {"t": 0}

    def step(self, action):
        if self.task.observation is None:
            raise EnvError("call reset() before step()")
        a = np.asarray(action)
        if a.shape != () or not np.issubdtype(a.dtype, np.integer) or not 0 <= int(a) < self.task.m:
            raise EnvError(f"action must be one integer index in 0..{self.task.m - 1}, got {action!r}")
        u = self.task.act_rng.random(self.task.n)
        actions = sample_actions(self.H, self.task.percept.states, u)
        actions[self.learner] = int(a)
        p, R, truncated = self.task.step(actions)
        self.last_actions = actions
        return agent_observation(p, self.learner), float(R[self.learner]), False, bool(truncated), {"t": self.task.t}

    def render(self) -> np.ndarray | None:
        return self._frame(self.task)

    def close(self) -> None:
        self.task.close()
        super().close()
