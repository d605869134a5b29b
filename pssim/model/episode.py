"""One episode of the model, written as the equations read (docs/model.md, sections 1-7).

:func:`run_episode` steps any :class:`pssim.world.World` (the point-agent world for the
paper) and applies the reference equations of this package in order: percept, action,
turn and move (by the world), reward, glow, H update. It is the specification the fast path
is tested against, the ``reference`` training backend, and the plain baseline of
``pssim bench``.

Random numbers come from a source with ``init`` (the world's reset seed), ``uniforms(t)``
((N,) in [0, 1), one per agent for the action draw) and ``noise(t)`` ((N, 2) radians, or
None): :class:`StreamRandom` draws them from three seed sequences, in the same order as the
fast path; :class:`FixedRandom` replays given arrays, so two implementations can be fed the
very same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .learning import agent_rewards, episode_damping, glow_update, h_update
from .metrics import polarization
from .motion import action_turns_rad, sample_actions
from .percept import ALIGNED, bin_vectors, percept_states, vector_states


class StreamRandom:
    """Random numbers of one episode from (init, actions, noise) seed sequences."""

    def __init__(self, seeds, n: int, sigma_rad: float):
        self.init, act_ss, noise_ss = seeds
        self.n = n
        self.sigma_rad = float(sigma_rad)
        self._act = np.random.default_rng(act_ss)
        self._noise = np.random.default_rng(noise_ss)

    def uniforms(self, t: int) -> np.ndarray:
        return self._act.random(self.n)

    def noise(self, t: int) -> np.ndarray | None:
        if self.sigma_rad <= 0:
            return None  # no draws: a noise-free run leaves the noise stream untouched
        return self._noise.normal(0.0, self.sigma_rad, size=(self.n, 2))


@dataclass
class FixedRandom:
    """Given random numbers: U (steps, N) uniforms and NZ (steps, N, 2) noise or None."""

    init: object
    U: np.ndarray
    NZ: np.ndarray | None = None

    def uniforms(self, t: int) -> np.ndarray:
        return self.U[t]

    def noise(self, t: int) -> np.ndarray | None:
        return None if self.NZ is None else self.NZ[t]


@dataclass
class EpisodeRecord:
    """What one episode did: means, counts, the final state and (with ``trace``) every step."""

    steps: int
    mean_reward: float | None
    final_polarization: float
    final_mean_distance: float
    state_counts: np.ndarray
    action_counts: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    trace: dict[str, np.ndarray] = field(default_factory=dict)


def _seq_sum(x) -> float:
    """The sum of x added left to right from 0.0 (the fast path's order, not numpy's pairwise)."""
    total = 0.0
    for v in np.asarray(x, dtype=np.float64).ravel():
        total += float(v)
    return total


@dataclass(frozen=True)
class Readings:
    """The training readings of docs/model.md, section 6.1, as one episode applies them (they act
    only with ``learn``; without it an episode runs its steps and every agent stays)."""

    after: str = "learn"      # after_arrival: learn | stop | remove
    end: str = "steps"        # episode_end: steps | first_arrival | last_arrival
    baseline: str = "none"    # reward_baseline: none | running_mean | cone
    rate: float = 0.01        # baseline_rate
    shared: bool = False      # glow = "shared"

    @classmethod
    def of(cls, agent, learn: bool) -> "Readings":
        return cls(after=getattr(agent, "after_arrival", "learn") if learn else "learn",
                   end=getattr(agent, "episode_end", "steps") if learn else "steps",
                   baseline=getattr(agent, "reward_baseline", "none"),
                   rate=float(getattr(agent, "baseline_rate", 0.01)),
                   shared=getattr(agent, "glow", "agent") == "shared")

    @property
    def remove(self) -> bool:
        return self.after == "remove"


class Learner:
    """The learning of one episode (sections 5 and 6.1): each step's rewards, the running-mean
    baseline ``b``, the glow ``G`` (per agent, or one shared) and the update of H in place."""

    def __init__(self, agent, readings: Readings, n: int, m: int, step_length: float):
        self.agent, self.rd, self.n, self.step_length = agent, readings, n, step_length
        self.G = np.zeros((9, m)) if readings.shared else np.zeros((n, 9, m))
        self.b = None  # the running-mean baseline, set at the first step with learners
        self.gamma = agent.gamma if agent.gamma_per == "step" else 0.0

    def step(self, H: np.ndarray, obs, new, states: np.ndarray, actions: np.ndarray,
             arrived: np.ndarray) -> np.ndarray:
        """Update H for one step; returns every agent's reward r (before any baseline)."""
        agent, rd = self.agent, self.rd
        r = agent_rewards(agent, obs, new, self.step_length)
        if rd.baseline == "cone":  # a reward only with the target inside the aligned cone after the move
            inside = bin_vectors(new.headings, new.target[None, :] - new.positions, agent.theta_th_rad) == ALIGNED
            r = np.where(inside, r, 0.0)
        learners = ~arrived if rd.after in ("stop", "remove") else np.ones(self.n, dtype=bool)
        R = np.where(learners, r, 0.0)
        if rd.baseline == "running_mean" and learners.any():
            mean = _seq_sum(r[learners]) / int(learners.sum())
            if self.b is None:
                self.b = mean
            R = np.where(learners, r - self.b, 0.0)
            self.b = self.b + rd.rate * (mean - self.b)
        if rd.shared:
            self.G = (1.0 - agent.eta) * self.G
            for i in np.flatnonzero(learners):
                self.G[states[i], actions[i]] += 1.0
            H[...] = h_update(H, self.G[None], np.array([_seq_sum(R)]), self.gamma, agent.h_min,
                              agent.reward_aggregation, n_agents=self.n)
        else:
            self.G = glow_update(self.G, states, actions, agent.eta)
            H[...] = h_update(H, self.G, R, self.gamma, agent.h_min, agent.reward_aggregation)
        return r


def _states(obs, present: np.ndarray, agent, noise, remove: bool) -> np.ndarray:
    """Every agent's percept state (section 3): exact, or from the world's perception model
    (docs/model.md, section 16); agents not present are 0."""
    pc = getattr(obs, "percept", None)
    if pc is None:
        states = np.zeros(present.shape[0], dtype=np.int64)
        states[present] = percept_states(obs.positions[present], obs.headings[present], obs.target, agent.k,
                                         agent.theta_th_rad, None if noise is None else noise[present])
        return states
    if remove:
        raise ValueError("after_arrival = 'remove' needs the exact percept (no perception model)")
    return vector_states(pc.heading, pc.neighbour, pc.target, agent.theta_th_rad, noise)


def _ends(rd: Readings, arrived: np.ndarray, k: int) -> bool:
    """Whether the episode ends after this step (section 6.1's episode_end; removal leaving at most k)."""
    n = arrived.shape[0]
    return ((rd.end == "first_arrival" and arrived.any()) or (rd.end == "last_arrival" and arrived.all())
            or (rd.remove and n - int(arrived.sum()) <= k))


def run_episode(world, H: np.ndarray, agent, random, steps: int | None = None, *, learn: bool = True,
                trace: bool = False) -> EpisodeRecord:
    """One episode of ``steps`` control steps; with ``learn`` the shared ``H`` is updated in place.

    Args:
        world: a World whose scenario sets N, the target and the step length v * dt.
        H: (9, m) float64, the shared edge weights.
        agent: :class:`pssim.config.AgentConfig` (k, dtheta_deg, theta_th_deg, eta, gamma,
            gamma_per, h_min, w_d, w_o, reward_aggregation, distance_reward, cosine_heading,
            and the training readings after_arrival, episode_end, reward_baseline,
            baseline_rate, glow of docs/model.md section 6.1, which act only with ``learn``:
            :class:`Readings`, :class:`Learner`).
        random: a :class:`StreamRandom` or :class:`FixedRandom`.
        trace: keep per-step positions, headings (after the move), states and actions.
    """
    scenario = world.scenario
    steps = scenario.steps if steps is None else int(steps)
    n, m = world.n_agents, H.shape[1]
    turns = action_turns_rad(m, agent.dtheta_deg)
    rd = Readings.of(agent, learn)
    learner = Learner(agent, rd, n, m, scenario.v * scenario.dt) if learn else None
    ar2 = float(scenario.arrival_radius) ** 2
    arrived = np.zeros(n, dtype=bool)
    obs = world.reset(random.init)
    total_reward = 0.0
    state_counts = np.zeros(9, dtype=np.int64)
    action_counts = np.zeros(m, dtype=np.int64)
    rec: dict[str, list] = {"positions": [], "headings": [], "states": [], "actions": []}
    done = 0
    for t in range(steps):
        noise = random.noise(t)
        present = ~arrived if rd.remove else np.ones(n, dtype=bool)  # removed agents have left the world
        states = _states(obs, present, agent, noise, rd.remove)
        actions = sample_actions(H, states, random.uniforms(t))
        world.apply_turns(np.where(present, turns[actions], 0.0))
        new = world.step()
        if learner is not None:
            r = learner.step(H, obs, new, states, actions, arrived)
            total_reward += _seq_sum(r[present])
        state_counts += np.bincount(states[present], minlength=9)
        action_counts += np.bincount(actions[present], minlength=m)
        if trace:
            for key, val in (("positions", new.positions), ("headings", new.headings), ("states", states),
                             ("actions", actions)):
                rec[key].append(val)
        obs = new
        done = t + 1
        if rd.after != "learn" or rd.end != "steps":
            w = new.target[None, :] - new.positions
            arrived |= present & (w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1] <= ar2)
            if _ends(rd, arrived, agent.k):
                break
    if learn and agent.gamma_per == "episode":
        H[...] = episode_damping(H, agent.gamma, agent.h_min)
    keep = ~arrived if rd.remove else np.ones(n, dtype=bool)  # removed agents have left the world
    dist = np.hypot(*(obs.target[None, :] - obs.positions[keep]).T)
    return EpisodeRecord(
        steps=done, mean_reward=total_reward / (n * done) if learn and done else None,
        final_polarization=polarization(obs.headings[keep]), final_mean_distance=float(dist.mean()),
        state_counts=state_counts, action_counts=action_counts, positions=obs.positions, headings=obs.headings,
        trace={key: np.array(v) for key, v in rec.items()} if trace else {},
    )
