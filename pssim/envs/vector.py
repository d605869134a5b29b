"""B independent swarms of N agents in one env object, in the VMAS style (Gymnasium's vector API).

:class:`SwarmVectorEnv` holds B point-agent swarms as (B, N) arrays and steps all of them in
one numba call (:func:`_step_all`): the turn and move of docs/model.md section 3, the reward of
section 7 and the percept of section 2 with the fast path's brute-force kNN
(:func:`pssim.fast.knn.knn_brute_all`, warm from each swarm's last neighbour sets) and
:func:`pssim.fast.step.percept_all`, looping over the swarms inside the compiled function.

Swarm b is, on the same seed, the same episode as a :class:`~pssim.envs.SwarmParallelEnv` (or
:class:`~pssim.envs.SwarmTask`) of the same scenario and agent: the same start (its world's
``reset`` draws), the same percept states, rewards and truncation, step by step
(tests/test_vector_env.py). Seeds follow :class:`~pssim.envs.task.SwarmTask`: ``reset(seed=s)``
makes ``SeedSequence(s + b)`` swarm b's root (Gymnasium's vector convention; or give a list of
B seeds), and every episode of a swarm spawns (init, actions, noise) from its root, so an
autoreset continues exactly as an unseeded ``reset()`` of the separate env does.

Spaces (per swarm, ``single_*``; batched with a leading B axis):

- observation: ``MultiDiscrete([9] * N)``, every agent's percept state; batched (B, N) int64;
- action: ``MultiDiscrete([m] * N)``, action a turns by (a - (m-1)/2) dtheta; batched (B, N);
- ``step`` returns rewards (B, N) float64 (one per agent, as VMAS returns them), terminations
  (B,) bool (always False: the paper has no terminal state) and truncations (B,) bool (True
  after ``scenario.steps`` steps).

Autoreset: Gymnasium's ``NEXT_STEP`` mode: the ``step`` after a swarm's truncation resets that
swarm, ignores its actions and returns its first observation with reward 0 and both flags False.

The point-agent world only, as the paper's (no arena, perception model, actuation or faults:
``SwarmParallelEnv(world=...)`` takes those); sensory noise (``agent.sigma_deg``) is drawn per
swarm as :class:`SwarmTask` draws it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from ..config import AgentConfig, ScenarioConfig
from ..fast.knn import knn_brute_all, knn_workspace
from ..fast.step import percept_all
from ..model.motion import action_turns_rad, initial_state
from ._deps import gymnasium, spaces
from .task import N_STATES, EnvError, reward_one

#: the agent-steps per second ``SwarmVectorEnv`` reaches at B = 64, N = 50 on one core (at least;
#: tests/test_vector_env.py measures it)
TARGET_RATE = 5e6


@njit(cache=True)
def _step_all(px, py, hx, hy, actions, cos_tab, sin_tab, step, tprev, tx0, ty0, tvx, tvy, w_d, w_o, sign_dist,
              cos_before, active, nbrs, ws, k, cos_th, theta_th, noise, use_noise, states, rewards):
    """One step of every active swarm b (``active[b]``), in place: turn by the action's
    (cos_tab, sin_tab), move ``step``, the reward against the target at ``tprev[b]`` (before) and
    ``tprev[b] + 1`` (after), then the kNN (warm from ``nbrs[b]``) and the percept states."""
    nb, n = px.shape
    nd2 = np.empty((1, 1))
    for b in range(nb):
        if not active[b]:
            continue
        t0 = tprev[b]
        ptx = tx0 + tvx * t0
        pty = ty0 + tvy * t0
        ntx = tx0 + tvx * (t0 + 1)
        nty = ty0 + tvy * (t0 + 1)
        for i in range(n):
            a = actions[b, i]
            c = cos_tab[a]
            s = sin_tab[a]
            ox = px[b, i]
            oy = py[b, i]
            ohx = hx[b, i]
            ohy = hy[b, i]
            nhx = c * ohx - s * ohy
            nhy = s * ohx + c * ohy
            nx = ox + step * nhx
            ny = oy + step * nhy
            rewards[b, i] = reward_one(ox, oy, ohx, ohy, nx, ny, nhx, nhy, ptx, pty, ntx, nty, w_d, w_o, step, sign_dist,
                                       cos_before)
            px[b, i] = nx
            py[b, i] = ny
            hx[b, i] = nhx
            hy[b, i] = nhy
        knn_brute_all(px[b], py[b], k, nbrs[b], True, ws, nd2, False)
        percept_all(px[b], py[b], hx[b], hy[b], nbrs[b], ntx, nty, cos_th, theta_th, noise[b], use_noise, states[b])


@njit(cache=True)
def _perceive_fresh(px, py, hx, hy, which, tx, ty, nbrs, ws, k, cos_th, theta_th, noise, use_noise, states):
    """The percept states of the swarms ``which`` (a start: the kNN without earlier sets)."""
    nd2 = np.empty((1, 1))
    for j in range(which.shape[0]):
        b = which[j]
        knn_brute_all(px[b], py[b], k, nbrs[b], False, ws, nd2, False)
        percept_all(px[b], py[b], hx[b], hy[b], nbrs[b], tx[j], ty[j], cos_th, theta_th, noise[b], use_noise,
                    states[b])


class SwarmVectorEnv(gymnasium.vector.VectorEnv):
    """B swarms of N PS agents navigating to the target, stepped together (module docstring).

    Args:
        num_envs: B, the number of independent swarms.
        scenario: the task of every swarm (default the paper's).
        agent: :class:`AgentConfig` (k, m, dtheta_deg, theta_th_deg, sigma_deg, w_d, w_o and the
            reward readings).

    Attributes:
        positions (B, N, 2), headings (B, N, 2): copies of the swarms' state (properties).
        t: (B,) the step of each swarm's episode.
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 64, scenario: ScenarioConfig | None = None, agent: AgentConfig | None = None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise EnvError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.scenario = ScenarioConfig() if scenario is None else scenario
        self.agent = AgentConfig() if agent is None else agent
        if not isinstance(self.scenario, ScenarioConfig):
            raise EnvError(f"scenario must be a pssim.config.ScenarioConfig, got {type(self.scenario).__name__}")
        if not isinstance(self.agent, AgentConfig):
            raise EnvError(f"agent must be a pssim.config.AgentConfig, got {type(self.agent).__name__}")
        self.num_envs = int(num_envs)
        self.n = int(self.scenario.N)
        self.k = int(self.agent.k)
        if not 1 <= self.k < self.n:
            raise EnvError(f"agent.k = {self.k} must be smaller than the number of agents N = {self.n}")
        self.m = int(self.agent.m)
        self.turns = action_turns_rad(self.m, self.agent.dtheta_deg)
        self._cos, self._sin = np.cos(self.turns), np.sin(self.turns)
        self.step_length = float(self.scenario.v * self.scenario.dt)
        self.steps = int(self.scenario.steps)
        self._tx0, self._ty0 = (float(x) for x in self.scenario.target)
        vx, vy = self.scenario.target_velocity
        self._tvx, self._tvy = float(vx * self.scenario.dt), float(vy * self.scenario.dt)
        self._cos_th, self._theta_th = math.cos(self.agent.theta_th_rad), float(self.agent.theta_th_rad)
        self._sigma = float(self.agent.sigma_rad)
        self._sign = self.agent.distance_reward == "sign"
        self._before = self.agent.cosine_heading == "before"

        self.single_observation_space = spaces.MultiDiscrete(np.full(self.n, N_STATES, dtype=np.int64))
        self.single_action_space = spaces.MultiDiscrete(np.full(self.n, self.m, dtype=np.int64))
        self.observation_space = spaces.MultiDiscrete(np.full((self.num_envs, self.n), N_STATES, dtype=np.int64))
        self.action_space = spaces.MultiDiscrete(np.full((self.num_envs, self.n), self.m, dtype=np.int64))

        B, N = self.num_envs, self.n
        self._px, self._py = np.zeros((B, N)), np.zeros((B, N))
        self._hx, self._hy = np.ones((B, N)), np.zeros((B, N))
        self._nbrs = np.zeros((B, N, self.k), dtype=np.int64)
        self._ws = knn_workspace(N, self.k)[0]
        self._noise = np.zeros((B, N, 2))
        self._states = np.zeros((B, N), dtype=np.int64)
        self._rewards = np.zeros((B, N))
        self.t = np.zeros(B, dtype=np.int64)
        self._roots: list[np.random.SeedSequence | None] = [None] * B
        self._noise_rngs: list[np.random.Generator | None] = [None] * B
        self.act_rngs: list[np.random.Generator | None] = [None] * B
        self._autoreset = np.zeros(B, dtype=bool)
        self._started = False

    # -- seeds and resets ------------------------------------------------------------------
    def _set_roots(self, seed) -> None:
        B = self.num_envs
        if seed is None:
            roots = [r if r is not None else np.random.SeedSequence() for r in self._roots]
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if seed < 0:
                raise EnvError(f"seed must be a non-negative integer, got {seed!r}")
            roots = [np.random.SeedSequence(int(seed) + b) for b in range(B)]
        elif isinstance(seed, Sequence) and not isinstance(seed, str):
            if len(seed) != B:
                raise EnvError(f"expected {B} seeds (one per swarm), got {len(seed)}")
            roots = []
            for s in seed:
                if isinstance(s, np.random.SeedSequence):
                    roots.append(s)
                elif isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0:
                    roots.append(np.random.SeedSequence(int(s)))
                else:
                    raise EnvError(f"each seed must be a non-negative integer or a SeedSequence, got {s!r}")
        else:
            raise EnvError(f"seed must be None, a non-negative integer or a list of {B} seeds, got {seed!r}")
        self._roots = roots

    def _start(self, which: np.ndarray) -> None:
        """New episodes for the swarms ``which``: spawn (init, actions, noise), place, perceive."""
        for b in which:
            init_ss, act_ss, noise_ss = self._roots[b].spawn(3)
            self.act_rngs[b] = np.random.default_rng(act_ss)
            self._noise_rngs[b] = np.random.default_rng(noise_ss)
            pos, head = initial_state(self.scenario, np.random.default_rng(init_ss))
            self._px[b], self._py[b] = pos[:, 0], pos[:, 1]
            self._hx[b], self._hy[b] = head[:, 0], head[:, 1]
            self.t[b] = 0
            self._draw_noise(b)
        tx = np.full(len(which), self._tx0)
        ty = np.full(len(which), self._ty0)
        _perceive_fresh(self._px, self._py, self._hx, self._hy, np.asarray(which, dtype=np.int64), tx, ty,
                        self._nbrs, self._ws, self.k, self._cos_th, self._theta_th, self._noise, self._sigma > 0,
                        self._states)

    def _draw_noise(self, b: int) -> None:
        if self._sigma > 0:
            self._noise[b] = self._noise_rngs[b].normal(0.0, self._sigma, size=(self.n, 2))

    def reset(self, *, seed=None, options: dict | None = None):
        """Start every swarm (``seed``: an int s gives swarm b the seed s + b; or a list of B seeds);
        returns (observations (B, N) int64, infos {})."""
        self._set_roots(seed)
        self._start(np.arange(self.num_envs))
        self._autoreset[:] = False
        self._started = True
        return self._states.copy(), {}

    # -- the step --------------------------------------------------------------------------
    def _check(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        shape = (self.num_envs, self.n)
        if a.shape != shape or not np.issubdtype(a.dtype, np.integer):
            raise EnvError(f"expected {shape} integer action indices, got an array of shape {a.shape} "
                           f"and dtype {a.dtype}")
        a = np.ascontiguousarray(a, dtype=np.int64)
        if a.size and (a.min() < 0 or a.max() >= self.m):
            bad = np.argwhere((a < 0) | (a >= self.m))[0]
            raise EnvError(f"action {int(a[tuple(bad)])} of swarm {int(bad[0])}, agent {int(bad[1])} is outside "
                           f"0..{self.m - 1}")
        return a

    def step(self, actions):
        """Every swarm's agents turn by their actions' turns and move; returns (observations (B, N),
        rewards (B, N), terminations (B,), truncations (B,), infos {})."""
        if not self._started:
            raise EnvError("call reset() before step()")
        a = self._check(actions)
        resetting = self._autoreset.copy()
        active = ~resetting
        noisy = self._sigma > 0
        if noisy:  # the next observation's noise, one draw per swarm, as SwarmTask draws it
            for b in np.flatnonzero(active):
                self._draw_noise(b)
        _step_all(self._px, self._py, self._hx, self._hy, a, self._cos, self._sin, self.step_length, self.t,
                  self._tx0, self._ty0, self._tvx, self._tvy, self.agent.w_d, self.agent.w_o, self._sign,
                  self._before, active, self._nbrs, self._ws, self.k, self._cos_th, self._theta_th,
                  self._noise, noisy, self._states, self._rewards)
        self.t[active] += 1
        rewards = self._rewards.copy()
        if resetting.any():
            which = np.flatnonzero(resetting)
            self._start(which)
            rewards[which] = 0.0
        truncations = active & (self.t >= self.steps)
        self._autoreset = truncations.copy()
        return self._states.copy(), rewards, np.zeros(self.num_envs, dtype=bool), truncations, {}

    # -- state -----------------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """(B, N, 2) agent positions (a copy)."""
        return np.stack([self._px, self._py], axis=-1)

    @property
    def headings(self) -> np.ndarray:
        """(B, N, 2) unit heading vectors (a copy)."""
        return np.stack([self._hx, self._hy], axis=-1)

    def targets(self) -> np.ndarray:
        """(B, 2) each swarm's target position now."""
        return np.column_stack([self._tx0 + self._tvx * self.t, self._ty0 + self._tvy * self.t])

    def close(self, **kwargs) -> None:
        self._started = False
