"""The navigation task behind both environment views, in plain numpy (no RL library).

:class:`SwarmTask` holds one :class:`~pssim.world.World` (the point-agent world by default,
any other World given to it: an object or a factory called once), its seeds, and the
reference equations of :mod:`pssim.model` that turn the world's observations into what a
learner sees and earns:

- percept: :func:`pssim.model.percept_states` with the sensory noise of ``agent.sigma_deg``
  (docs/model.md, section 2), computed on the fast path the World-interface rollout uses
  (:mod:`pssim.fast`: the compiled kNN, warm from the last step's sets, the grid above
  ``GRID_THRESHOLD`` agents, then :func:`pssim.fast.step.percept_all`), which gives the
  reference's states bit for bit (tests/test_envs.py); the raw angles theta_n, theta_t
  (radians, noise added) from :func:`pssim.model.signed_angle` and
  :func:`pssim.model.wrap_angle` on the same vectors;
- action a turns by :func:`pssim.model.action_turns_rad` ``[a]`` (section 3);
- reward: :func:`pssim.model.rewards` per agent (section 7), compiled as the same operations in
  the same order (:func:`reward_one`, bit for bit);
- episodes end by truncation after ``scenario.steps`` steps (the paper has no early stop).

Seeds: ``reset(seed)`` makes ``SeedSequence(seed)`` the task's root; every reset spawns
(init, actions, noise) from it, so the first episode after ``reset(seed)`` draws exactly what
``pssim.rollout.rollout(world, policy, seed=seed)`` draws (``pssim.episode.rollout_seeds``),
and later unseeded resets continue the root's children. ``actions`` drives the agents that
follow a given H (the Gymnasium view), ``noise`` the sensory noise (one (N, 2) draw per
observation when sigma > 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import math

import numpy as np
from numba import njit

from ..config import AgentConfig, ScenarioConfig
from ..errors import PssimError
from ..fast.knn import GRID_THRESHOLD, knn_brute_all, knn_grid_all, knn_workspace
from ..fast.step import percept_all
from ..kinematic import KinematicWorld
from ..model import action_turns_rad, neighbour_sum, signed_angle, wrap_angle
from ..world import Observation, World

N_STATES = 9


@njit(cache=True)
def _percept_fast(px, py, hx, hy, tx, ty, nbrs, warm, use_grid, cos_th, theta_th, noise, use_noise, states, kws):
    """Every agent's neighbour set into nbrs (N, k) (warm: its rows hold last step's sets, a bound
    only) and percept state into states (N,): the World-interface rollout's percept
    (:func:`pssim.fast.decide.decide` without the action)."""
    row, bd, bi, cell_of, items, start_buf, xs, ys = kws
    k = nbrs.shape[1]
    if use_grid:
        knn_grid_all(px, py, k, nbrs, warm, bd, bi, cell_of, items, start_buf, xs, ys, np.empty((1, 1)), False)
    else:
        knn_brute_all(px, py, k, nbrs, warm, row, np.empty((1, 1)), False)
    percept_all(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, states)


@njit(cache=True, inline="always")
def reward_one(ox, oy, ohx, ohy, nx, ny, nhx, nhy, ptx, pty, ntx, nty, w_d, w_o, step_length, sign_dist, cos_before):
    """One agent's reward for one step, :func:`pssim.model.rewards` compiled: the same operations in
    the same order (hypot, no fused multiply-adds), so bit for bit (tests/test_envs.py). (ox, oy),
    (ohx, ohy) its position and heading before the step, (ptx, pty) the target then; (nx, ny),
    (nhx, nhy), (ntx, nty) after it. The envs' one compiled reward (:class:`SwarmTask` and
    :class:`pssim.envs.SwarmVectorEnv`'s fused step)."""
    pwx = ptx - ox
    pwy = pty - oy
    d_prev = math.hypot(pwx, pwy)
    wx = ntx - nx
    wy = nty - ny
    d_now = math.hypot(wx, wy)
    if cos_before:
        dot = ohx * pwx + ohy * pwy
        dc = d_prev
    else:
        dot = nhx * wx + nhy * wy
        dc = d_now
    cs = dot / dc if dc > 0.0 else 0.0
    dd = d_prev - d_now
    dterm = np.sign(dd) if sign_dist else dd / step_length
    return w_d * dterm + w_o * cs


@njit(cache=True)
def _rewards_exact(pp, pt0, pt1, np_, nh, nt0, nt1, ph, w_d, w_o, step_length, sign, before):
    """:func:`reward_one` of every agent: pp, ph the positions and headings before the step,
    (pt0, pt1) the target then; np_, nh, (nt0, nt1) after it."""
    n = pp.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = reward_one(pp[i, 0], pp[i, 1], ph[i, 0], ph[i, 1], np_[i, 0], np_[i, 1], nh[i, 0], nh[i, 1], pt0, pt1,
                            nt0, nt1, w_d, w_o, step_length, sign, before)
    return out


def _task_rewards(agent, old: Observation, new: Observation, step_length: float) -> np.ndarray:
    """The reward of every agent for one step (docs/model.md section 7): :func:`pssim.model.agent_rewards`'
    numbers through :func:`_rewards_exact` (26 against 67 us at N = 1000, measured once on a shared
    machine). ``agent`` is a validated AgentConfig: its readings are "scaled"/"sign" and "after"/"before"."""
    f = np.float64
    pp, ph = np.asarray(old.positions, dtype=f), np.asarray(old.headings, dtype=f)
    np_, nh = np.asarray(new.positions, dtype=f), np.asarray(new.headings, dtype=f)
    pt, nt = np.asarray(old.target, dtype=f), np.asarray(new.target, dtype=f)
    return _rewards_exact(pp, float(pt[0]), float(pt[1]), np_, nh, float(nt[0]), float(nt[1]), ph,
                          float(agent.w_d), float(agent.w_o), float(step_length), agent.distance_reward == "sign",
                          agent.cosine_heading == "before")


_NO_NOISE = np.zeros((1, 2))


class EnvError(PssimError, ValueError):
    """An environment option, action or call is invalid (one-line message)."""


@dataclass(frozen=True)
class Percept:
    """What every agent perceives at one step: states (N,) int64 and, if asked, angles (N, 2)
    radians in (-pi, pi] (column 0: neighbours theta_n, column 1: target theta_t)."""

    states: np.ndarray
    angles: np.ndarray | None


WorldArg = World | Callable[[], World] | None


def _build_world(world: WorldArg, scenario: ScenarioConfig | None) -> tuple[World, bool]:
    """(the world, whether the task owns it and closes it)."""
    if world is None:
        sc = ScenarioConfig() if scenario is None else scenario
        if not isinstance(sc, ScenarioConfig):
            raise EnvError(f"scenario must be a pssim.config.ScenarioConfig, got {type(sc).__name__}")
        return KinematicWorld(sc), True
    owned = False
    if not isinstance(world, World):
        if not callable(world):
            raise EnvError(f"world must be a pssim.world.World or a callable returning one, got "
                           f"{type(world).__name__}")
        world, owned = world(), True
        if not isinstance(world, World):
            raise EnvError(f"the world factory returned {type(world).__name__}, not a pssim.world.World")
    if scenario is not None and scenario != world.scenario:
        if owned:
            world.close()
        raise EnvError("scenario differs from the given world's scenario; pass one of them")
    return world, owned


class SwarmTask:
    """N agents of one world, stepped with one action index each.

    Args:
        scenario: the task (default the paper's, :class:`ScenarioConfig`); taken from the world
            when a world is given.
        agent: the percept, actions and reward weights (:class:`AgentConfig`, default the paper's).
        world: a World, a zero-argument callable returning one (the task then owns and closes
            it), or None for the point-agent world of ``scenario``.
        angles: also compute the raw angles theta_n, theta_t.
    """

    def __init__(self, scenario: ScenarioConfig | None = None, agent: AgentConfig | None = None, *,
                 world: WorldArg = None, angles: bool = False):
        self.agent = AgentConfig() if agent is None else agent
        if not isinstance(self.agent, AgentConfig):
            raise EnvError(f"agent must be a pssim.config.AgentConfig, got {type(self.agent).__name__}")
        self.world, self._owns_world = _build_world(world, scenario)
        self.scenario = self.world.scenario
        self.n = int(self.world.n_agents)
        if not 1 <= self.agent.k < self.n:
            self.close()
            raise EnvError(f"agent.k = {self.agent.k} must be smaller than the number of agents N = {self.n}")
        self.angles = bool(angles)
        self.m = self.agent.m
        self.turns = action_turns_rad(self.m, self.agent.dtheta_deg)
        self.step_length = self.scenario.v * self.scenario.dt
        self.steps = self.scenario.steps
        self.t = 0
        self.observation: Observation | None = None
        self.percept: Percept | None = None
        self.act_rng: np.random.Generator | None = None
        self._noise_rng: np.random.Generator | None = None
        self._root: np.random.SeedSequence | None = None
        self._nbrs = np.zeros((self.n, self.agent.k), dtype=np.int64)  # the fast percept's sets
        self._warm = False
        self._kws = knn_workspace(self.n, self.agent.k)

    # -- seeds ------------------------------------------------------------------------------
    def _episode_seeds(self, seed) -> tuple[np.random.SeedSequence, ...]:
        if seed is not None:
            if isinstance(seed, np.random.SeedSequence):
                self._root = seed
            elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
                self._root = np.random.SeedSequence(int(seed))
            else:
                raise EnvError(f"seed must be a non-negative integer or a numpy SeedSequence, got {seed!r}")
        elif self._root is None:
            self._root = np.random.SeedSequence()  # fresh entropy, as Gymnasium does without a seed
        return tuple(self._root.spawn(3))

    # -- the loop ---------------------------------------------------------------------------
    def reset(self, seed=None) -> Percept:
        init_ss, act_ss, noise_ss = self._episode_seeds(seed)
        self.act_rng = np.random.default_rng(act_ss)
        self._noise_rng = np.random.default_rng(noise_ss)
        self.t = 0
        self._warm = False
        self.observation = self.world.reset(init_ss)
        self.percept = self._perceive(self.observation)
        return self.percept

    def _perceive(self, obs: Observation) -> Percept:
        sigma = self.agent.sigma_rad
        noise = self._noise_rng.normal(0.0, sigma, size=(self.n, 2)) if sigma > 0 else None
        p = np.asarray(obs.positions, dtype=np.float64)
        h = np.asarray(obs.headings, dtype=np.float64)
        if p.shape != (self.n, 2) or h.shape != (self.n, 2):
            raise EnvError(f"the world observed positions {p.shape} and headings {h.shape}, not ({self.n}, 2)")
        states = np.empty(self.n, dtype=np.int64)
        th = self.agent.theta_th_rad
        _percept_fast(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), np.ascontiguousarray(h[:, 0]),
                      np.ascontiguousarray(h[:, 1]), float(obs.target[0]), float(obs.target[1]), self._nbrs,
                      self._warm, self.n > GRID_THRESHOLD, math.cos(th), th,
                      _NO_NOISE if noise is None else noise, noise is not None, states, self._kws)
        self._warm = True
        angles = None
        if self.angles:
            u = neighbour_sum(obs.headings, self._nbrs)
            w = np.asarray(obs.target, dtype=np.float64)[None, :] - obs.positions
            angles = np.column_stack([signed_angle(obs.headings, u), signed_angle(obs.headings, w)])
            if noise is not None:
                angles = wrap_angle(angles + noise)
        return Percept(states, angles)

    def check_actions(self, actions) -> np.ndarray:
        """(N,) int64 action indices, or :class:`EnvError` naming the first bad one."""
        a = np.asarray(actions)
        if a.shape != (self.n,) or not np.issubdtype(a.dtype, np.integer):
            raise EnvError(f"expected {self.n} integer action indices, got an array of shape {a.shape} "
                           f"and dtype {a.dtype}")
        bad = np.flatnonzero((a < 0) | (a >= self.m))
        if bad.size:
            raise EnvError(f"action {int(a[bad[0]])} of agent {int(bad[0])} is outside 0..{self.m - 1}")
        return a.astype(np.int64)

    def step(self, actions) -> tuple[Percept, np.ndarray, bool]:
        """Turn agent i by ``turns[actions[i]]``, step the world; (percept, rewards (N,), truncated)."""
        if self.observation is None:
            raise EnvError("call reset() before step()")
        if self.t >= self.steps:
            raise EnvError(f"the episode ended after {self.steps} steps; call reset()")
        a = self.check_actions(actions)
        old = self.observation
        self.world.apply_turns(self.turns[a])
        new = self.world.step()
        R = _task_rewards(self.agent, old, new, self.step_length)
        self.t += 1
        self.observation = new
        self.percept = self._perceive(new)
        return self.percept, R, self.t >= self.steps

    def close(self) -> None:
        if self._owns_world:
            self.world.close()
