"""PS deliberation and learning: action sampling, the composite reward, glow and the H update.

This is the reference path that works through the :class:`pssim.world.World` interface;
the fused numba kernel (:mod:`pssim.kernels`) does exactly the same arithmetic in one loop.

Per step, with one H shared by all agents:
    G_i <- (1 - eta) G_i ;  G_i[s_i, a_i] += 1
    H <- H - gamma (H - 1) + sum_i R_i G_i      (divided by N for "mean" aggregation)
    H <- max(H, h_min)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import AgentConfig, ScenarioConfig
from .metrics import polarization
from .percept import observe_states
from .policy import Policy
from .world import Observation, World


def episode_seeds(seed: int, run: int = 0, episode: int = 0) -> tuple[np.random.SeedSequence, ...]:
    """(init, actions, noise) seed sequences of one episode: SeedSequence([seed, run, episode]).spawn(3)."""
    return tuple(np.random.SeedSequence([int(seed), int(run), int(episode)]).spawn(3))


def sample_actions(H: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pick, for each agent, the smallest a with cumsum(H[s])[a] > u * sum(H[s]).

    ``u`` holds one uniform number in [0, 1) per agent. The running sum is sequential, so
    this matches the kernel bit for bit.
    """
    cum = np.cumsum(H, axis=1)[states]  # (N, m), sequential sums
    thresh = u * cum[:, -1]
    a = np.sum(cum <= thresh[:, None], axis=1)  # count of entries not exceeding -> first index above
    return np.minimum(a, H.shape[1] - 1).astype(np.int64)


def rewards(prev: Observation, obs: Observation, w_d: float, w_o: float, step_length: float) -> np.ndarray:
    """R_i = w_d (d_prev - d_now) / (v dt) + w_o cos(heading, direction to the target)."""
    wp = prev.target[None, :] - prev.positions
    d_prev = np.sqrt(wp[:, 0] * wp[:, 0] + wp[:, 1] * wp[:, 1])
    w = obs.target[None, :] - obs.positions
    d_now = np.sqrt(w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1])
    dot = obs.headings[:, 0] * w[:, 0] + obs.headings[:, 1] * w[:, 1]
    safe = np.where(d_now == 0, 1.0, d_now)
    o = np.where(d_now == 0, 0.0, dot / safe)
    return w_d * (d_prev - d_now) / step_length + w_o * o


class GlowLearner:
    """Per-agent glow matrices and the shared-H update (dense reference implementation)."""

    def __init__(self, agent: AgentConfig, n_agents: int, m: int | None = None):
        self.agent = agent
        self.n = n_agents
        self.m = agent.m if m is None else m
        self.G = np.zeros((n_agents, 9, self.m))

    def reset(self) -> None:
        self.G[:] = 0.0

    def update(self, H: np.ndarray, states: np.ndarray, actions: np.ndarray, R: np.ndarray) -> None:
        """Decay and mark the glow, then update H in place (damping, reward, floor)."""
        a = self.agent
        self.G *= (1.0 - a.eta)
        self.G[np.arange(self.n), states, actions] += 1.0
        upd = np.zeros_like(H)
        for i in range(self.n):  # sequential over agents, as the kernel
            upd += R[i] * self.G[i]
        if a.reward_aggregation == "mean":
            upd = upd / self.n
        H[:] = (H - a.gamma * (H - 1.0)) + upd
        np.maximum(H, a.h_min, out=H)


@dataclass
class EpisodeStats:
    mean_reward: float
    final_polarization: float
    final_mean_distance: float

    def as_dict(self) -> dict[str, float]:
        return {"mean_reward": self.mean_reward, "final_polarization": self.final_polarization,
                "final_mean_distance": self.final_mean_distance}


def noise_for(rng: np.random.Generator | None, sigma_rad: float, n: int) -> np.ndarray | None:
    """One step's sensory noise (N, 2) in radians, or None without noise (no draws then)."""
    if sigma_rad <= 0:
        return None
    return rng.normal(0.0, sigma_rad, size=(n, 2))


def interface_train_episode(world: World, policy: Policy, agent: AgentConfig,
                            seeds: tuple[np.random.SeedSequence, ...], steps: int | None = None,
                            learner: GlowLearner | None = None, trace: list | None = None) -> EpisodeStats:
    """One learning episode through the World interface; ``policy.H`` is updated in place.

    Args:
        world: any World (the point-agent world for the paper).
        policy: the shared policy; its H learns.
        agent: learning parameters.
        seeds: (init, actions, noise) from :func:`episode_seeds`.
        steps: episode length (default: the world's scenario.steps).
        learner: glow state to reuse (reset here).
        trace: if a list, (positions, headings) copies are appended after every step.
    """
    init_ss, act_ss, noise_ss = seeds
    scenario: ScenarioConfig = world.scenario
    steps = scenario.steps if steps is None else steps
    n = world.n_agents
    act_rng = np.random.default_rng(act_ss)
    noise_rng = np.random.default_rng(noise_ss)
    learner = learner or GlowLearner(agent, n, policy.m)
    learner.reset()
    turns = policy.turns_rad
    obs = world.reset(init_ss)
    step_length = scenario.v * scenario.dt
    total_r = 0.0
    for _ in range(steps):
        noise = noise_for(noise_rng, agent.sigma_rad, n)
        states = observe_states(obs, agent.k, agent.theta_th_rad, noise)
        actions = sample_actions(policy.H, states, act_rng.random(n))
        world.apply_turns(turns[actions])
        new = world.step()
        R = rewards(obs, new, agent.w_d, agent.w_o, step_length)
        learner.update(policy.H, states, actions, R)
        total_r += float(R.sum())
        obs = new
        if trace is not None:
            trace.append((obs.positions.copy(), obs.headings.copy()))
    dist = np.linalg.norm(obs.target[None, :] - obs.positions, axis=1)
    return EpisodeStats(total_r / (n * steps), polarization(obs.headings), float(dist.mean()))
