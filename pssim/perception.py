"""Perception models: what an agent senses of its neighbours and the target (docs/model.md, section 16).

Both worlds (:class:`pssim.kinematic.KinematicWorld`, ``robots.world.PyBulletWorld``) take a
:class:`Perception` and attach its :class:`Percept` to every observation they return
(:class:`PerceivedObservation`), computed once per control step from the world's true state
with the same code and the same random numbers; so a difference between the two worlds is
physics, not sensing. Controllers (:class:`pssim.rollout.PSController`, the Vicsek baseline)
decide from ``obs.percept`` when there is one, else from the exact state as before.

Models (:class:`pssim.config.PerceptionConfig`):

- ``global``: the paper's k nearest other agents, exact (section 2). With no latency and no
  target noise the worlds attach no percept at all, and a rollout is bit for bit today's.
- ``range_bearing``, after the e-puck range-and-bearing board: agent i's neighbour slots are
  its k nearest other agents that lie within ``range_m`` (distance <= range_m); with fewer in
  range it has fewer slots, with none the neighbour vector is zero and its bin is "aligned"
  (the zero-vector rule of section 2). Each slot's packet, which carries the neighbour's
  heading, is lost with probability ``packet_loss`` (one uniform draw per slot and step; a
  lost slot is dropped, not replaced by the next nearest). The perceived heading of a received
  neighbour is its true heading turned by that neighbour's bearing error (Gaussian,
  ``bearing_noise_deg``; one draw per slot and step): the packet gives the heading relative to
  the line between the two boards, which the receiver turns into its own frame with the
  bearing it measured.
- ``target_bearing_noise_deg`` turns the vector to the target by a Gaussian angle per agent
  and step (any model).
- ``latency_steps`` L: the observation at step t carries the percept sensed at step t - L
  (at steps t < L, the one sensed at reset). A percept holds the heading the agent had when
  it sensed, so the controller bins and turns relative to that heading, as a robot acting on
  old data does.

Random numbers: two SFC64 generators per rollout (:func:`perception_streams`), spawned from
the world's reset seed (the first of :func:`pssim.episode.rollout_seeds`) extended by
:data:`PERCEPTION_SPAWN_KEY`, so the action and sensory-noise streams are untouched. Their
state is a small array that both paths advance with :func:`pssim.fast.sense.draw_step`, one
step at a time: one 64-bit word per slot while packet loss or bearing noise is on (the high 32
bits decide the loss, the low 12 bits pick the bearing error), one per agent while target
noise is on. A bearing or target error is one of 4096 equally likely angles (:func:`noise_table`:
sigma times the normal quantiles at the cells' midpoints), which is N(0, sigma) to within
1/8192 in its distribution function, cut at 3.67 sigma.
Slots are the k nearest in ascending agent index (the order of the percept sum).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist

import numpy as np
from numba import njit

from .config import PerceptionConfig
from .fast.knn import knn
from .fast.sense import NOISE_BITS, draw_step, sense_one
from .fast.decide import draw_actions
from .fast.step import vector_states
from .world import Observation

#: the spawn-key element that derives the perception stream from the world's reset seed
PERCEPTION_SPAWN_KEY = 0x5045_5243  # "PERC"

#: bump when the same seed and levels give different perception draws, so that a stress suite's
#: run files from before are not reused (2: two SFC64 generators and tabulated errors, 2026-12-17;
#: 1: numpy's uniforms and normals from three PCG64 streams)
PERCEPTION_DRAWS_VERSION = 2


@dataclass(frozen=True)
class Percept:
    """What every agent sensed at step ``t`` (its decision input).

    Attributes:
        t: the control step at which it was sensed.
        k: the neighbour slots per agent it was built for (the controller's k).
        heading: (N, 2) each agent's own heading when it sensed.
        neighbour: (N, 2) the sum of the perceived headings of the neighbours heard (zero: none).
        target: (N, 2) the perceived vector to the target.
        n_heard: (N,) how many neighbours each agent heard (<= k).
    """

    t: int
    k: int
    heading: np.ndarray
    neighbour: np.ndarray
    target: np.ndarray
    n_heard: np.ndarray


@dataclass(frozen=True)
class PerceivedObservation(Observation):
    """An :class:`Observation` with the percept the controller acts on."""

    percept: Percept | None = None


def perception_seed(seed: np.random.SeedSequence) -> np.random.SeedSequence:
    """The perception stream's seed from a world's reset seed (independent of its spawn count)."""
    return np.random.SeedSequence(entropy=seed.entropy, spawn_key=tuple(seed.spawn_key) + (PERCEPTION_SPAWN_KEY,),
                                  pool_size=seed.pool_size)


def sense(positions: np.ndarray, headings: np.ndarray, target: np.ndarray, k: int, *, model: str = "global",
          range_m: float = 0.0, loss_u: np.ndarray | None = None, packet_loss: float = 0.0,
          bearing_err: np.ndarray | None = None, target_err: np.ndarray | None = None,
          t: int = 0) -> Percept:
    """One percept from a true state, with the random draws given (hand-built tests plant them).

    Args:
        positions, headings: (N, 2) the true state.
        target: (2,) the target now.
        k: neighbour slots.
        model: "global" or "range_bearing".
        range_m: the range (range_bearing).
        loss_u: (N, k) uniforms; slot s of agent i is lost when loss_u[i, s] < packet_loss.
        bearing_err: (N, k) radians added to each slot's perceived heading.
        target_err: (N,) radians added to the target direction.
    """
    p = np.ascontiguousarray(positions, dtype=np.float64)
    h = np.ascontiguousarray(headings, dtype=np.float64)
    n = p.shape[0]
    if p.shape != (n, 2) or h.shape != (n, 2) or not 1 <= k < n:
        raise ValueError(f"a percept with k = {k} needs (N, 2) positions and headings with N > k, got {p.shape}")
    if model not in ("global", "range_bearing"):
        raise ValueError(f"unknown perception model {model!r}")
    def planted(a, shape):
        a = np.asarray(a, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"draws must be (N, k) = {(n, k)} for loss and bearing, (N,) for the target")
        return a

    d = _Draws(n, k)
    if loss_u is not None:
        d.lost[...] = planted(loss_u, (n, k)) < packet_loss
    if bearing_err is not None:
        be = planted(bearing_err, (n, k))
        d.bc[...], d.bs[...] = np.cos(be), np.sin(be)
    if target_err is not None:
        te = planted(target_err, (n,))
        d.tc[...], d.ts[...] = np.cos(te), np.sin(te)
    return _percept(p, h, target, k, model == "range_bearing", float(range_m) ** 2, loss_u is not None,
                    bearing_err is not None, target_err is not None, d, t)


class _Draws:
    """One step's perception draws (the scratch arrays :func:`pssim.fast.sense.draw_step` fills)."""

    def __init__(self, n: int, k: int):
        self.lost = np.zeros((n, k), dtype=np.bool_)
        self.bc, self.bs = np.ones((n, k)), np.zeros((n, k))
        self.tc, self.ts = np.ones(n), np.zeros(n)


def _percept(p, h, target, k, use_range, r2, use_loss, use_berr, use_terr, d: _Draws, t) -> Percept:
    n = p.shape[0]
    # (N, k) ascending index (and squared distances for the range); the k nearest in range are
    # those of these within range
    nbrs, nd2 = knn(p, k, d2=True) if use_range else (knn(p, k), _NO_D2)
    u = np.empty((n, 2))
    w = np.empty((n, 2))
    heard = np.empty(n, dtype=np.int64)
    tg = np.asarray(target, dtype=np.float64)
    _sense(p, h, float(tg[0]), float(tg[1]), nbrs, nd2, use_range, r2, use_loss, d.lost, use_berr, d.bc, d.bs,
           use_terr, d.tc, d.ts, u, w, heard)
    return Percept(int(t), int(k), h.copy(), u, w, heard)


@njit(cache=True)
def _sense(p, h, tx, ty, nbrs, nd2, use_range, r2, use_loss, lost, use_berr, bc, bs, use_terr, tc, ts, u, w, heard):
    """The percept sums of :func:`sense` (numba), in place: u, w (N, 2), heard (N,), by
    :func:`pssim.fast.sense.sense_one` (the fused loops' own)."""
    px = np.ascontiguousarray(p[:, 0])
    py = np.ascontiguousarray(p[:, 1])
    hx = np.ascontiguousarray(h[:, 0])
    hy = np.ascontiguousarray(h[:, 1])
    for i in range(p.shape[0]):
        ux, uy, wx, wy, cnt = sense_one(i, px, py, hx, hy, nbrs, nd2, tx, ty, use_range, r2, use_loss, lost, use_berr,
                                        bc, bs, use_terr, tc, ts)
        u[i, 0] = ux
        u[i, 1] = uy
        w[i, 0] = wx
        w[i, 1] = wy
        heard[i] = cnt


def perception_streams(seed: np.random.SeedSequence) -> np.ndarray:
    """The state of one run's two perception generators ((2, 4) uint64: numpy's SFC64 seeded
    from the two children of :func:`perception_seed`): 0 for the slots (packet loss and bearing
    errors), 1 for the target errors. :func:`pssim.fast.sense.draw_step` advances it in place."""
    return np.array([np.random.SFC64(ss).state["state"]["state"] for ss in perception_seed(seed).spawn(2)],
                    dtype=np.uint64)


@lru_cache(maxsize=1)
def _normal_midpoints() -> np.ndarray:
    cells = 1 << NOISE_BITS
    half = np.array([NormalDist().inv_cdf((j + 0.5) / cells) for j in range(cells // 2, cells)])
    return np.concatenate([-half[::-1], half])  # exactly symmetric


@lru_cache(maxsize=64)
def _noise_table(sigma_rad: float) -> np.ndarray:
    e = sigma_rad * _normal_midpoints()
    tab = np.column_stack([np.cos(e), np.sin(e)])
    tab.setflags(write=False)
    return tab


def noise_table(sigma_deg: float) -> np.ndarray:
    """(4096, 2) cos and sin of the 4096 equally likely errors of a Gaussian angle of standard
    deviation ``sigma_deg``: sigma times the standard normal's quantile at each cell's midpoint
    ((j + 1/2) / 4096). Their distribution is within 1/8192 of N(0, sigma)'s at every angle,
    their standard deviation 0.99984 sigma, the largest 3.67 sigma."""
    return _noise_table(math.radians(float(sigma_deg)))


class PerceptionDraws:
    """The random numbers of one run's perception model: the generators' state, the error
    tables and one step's draws, advanced a step at a time by :meth:`step` (the World path)
    or inside the fused loops (their arguments, :meth:`kernel_args`)."""

    def __init__(self, config: PerceptionConfig, seed: np.random.SeedSequence | None, n: int, k: int):
        self.use_loss = config.packet_loss > 0
        self.use_berr = config.bearing_noise_deg > 0
        self.use_terr = config.target_bearing_noise_deg > 0
        self.loss_thr = np.uint64(round(config.packet_loss * 2.0 ** 32))
        self.btab = noise_table(config.bearing_noise_deg) if self.use_berr else _ONE_TAB
        self.ttab = noise_table(config.target_bearing_noise_deg) if self.use_terr else _ONE_TAB
        # no seed: nothing will be drawn (the fused loops' exact percept), so no generator is seeded
        self.state = perception_streams(seed) if seed is not None else np.zeros((2, 4), dtype=np.uint64)
        self.d = _Draws(n, k)
        self.n, self.k = int(n), int(k)

    def step(self) -> _Draws:
        """Draw the next step's numbers into :attr:`d` and return it."""
        d = self.d
        draw_step(self.state, self.n, self.k, self.use_loss, self.loss_thr, self.use_berr, self.btab, self.use_terr,
                  self.ttab, d.lost, d.bc, d.bs, d.tc, d.ts)
        return d

    def kernel_args(self) -> tuple:
        d = self.d
        return (self.use_loss, self.loss_thr, self.use_berr, self.btab, self.use_terr, self.ttab, self.state, d.lost,
                d.bc, d.bs, d.tc, d.ts)


_ONE_TAB = np.array([[1.0, 0.0]])
_NO_D2 = np.zeros((1, 1))


class Perception:
    """A perception model for one world: the generator, the latency buffer and :func:`sense`.

    Args:
        config: the model and its levels.
        k: neighbour slots (the controller's k; the controller checks it).
    """

    def __init__(self, config: PerceptionConfig, k: int):
        if not isinstance(config, PerceptionConfig):
            raise TypeError(f"config must be a PerceptionConfig, got {type(config).__name__}")
        if not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"k must be an integer >= 1, got {k!r}")
        self.config = config
        self.k = int(k)
        self.draws: PerceptionDraws | None = None
        self._buf: deque[Percept] = deque(maxlen=config.latency_steps + 1)

    def check(self, scenario) -> None:
        """Refuse a scenario this model cannot perceive (ConfigError / ValueError, one line)."""
        self.config.check_scenario(scenario)
        if self.k >= scenario.N:
            raise ValueError(f"perception with k = {self.k} neighbours needs more than {self.k} agents, got N = {scenario.N}")

    def reset(self, seed: np.random.SeedSequence, obs: Observation) -> Percept:
        """A new run: the generator from the world's reset seed, the buffer filled by the reset percept."""
        self.draws = PerceptionDraws(self.config, seed, obs.n, self.k)
        self._buf.clear()
        return self.observe(obs)

    def observe(self, obs: Observation) -> Percept:
        """Sense the true state of ``obs`` (once per control step) and return the delayed percept."""
        if self.draws is None:
            raise RuntimeError("Perception.observe() before reset()")
        c, dr = self.config, self.draws
        if obs.n != dr.n:
            raise ValueError(f"the perception was reset for {dr.n} agents, this observation has {obs.n}")
        p = np.ascontiguousarray(obs.positions, dtype=np.float64)
        h = np.ascontiguousarray(obs.headings, dtype=np.float64)
        pc = _percept(p, h, obs.target, self.k, c.model == "range_bearing", float(c.range_m) ** 2, dr.use_loss,
                      dr.use_berr, dr.use_terr, dr.step(), obs.t)
        self._buf.append(pc)
        return self.current()

    def current(self) -> Percept:
        """The percept the controller acts on now: the one sensed latency_steps periods ago
        (the oldest held, the reset percept, while fewer periods have passed)."""
        return self._buf[0]

    def attach(self, obs: Observation) -> PerceivedObservation:
        """``obs`` with the current percept."""
        return PerceivedObservation(obs.t, obs.positions, obs.headings, obs.speeds, obs.target, self.current())


class KernelPerception:
    """A perception model as the fused loops take it (their ``perceive ... ring`` arguments):
    the same generators, tables and draws as :class:`Perception` on the World path, advanced
    inside the loops a step at a time.

    ``KernelPerception(None, ...)`` (or an exact config) is the exact percept: ``perceive`` False."""

    def __init__(self, config: PerceptionConfig | None, seed: np.random.SeedSequence, n: int, k: int):
        self.config = config
        self.perceive = config is not None and not config.exact
        self.n, self.k = int(n), int(k)
        c = config if self.perceive else PerceptionConfig()
        self.use_range = c.model == "range_bearing"
        self.r2 = float(c.range_m) ** 2 if self.use_range else 0.0
        self.lat = int(c.latency_steps)
        self.ring = np.zeros((self.lat + 1, self.n, 6)) if self.perceive else np.zeros((1, 1, 6))
        self.nd2 = np.zeros((self.n, self.k)) if self.perceive and self.use_range else np.zeros((1, 1))
        self.draws = (PerceptionDraws(c, seed, self.n, self.k) if self.perceive
                      else PerceptionDraws(c, None, 1, 1))

    def record(self):
        """The loops' perception record, a :class:`pssim.fast.records.Sensing` (the same arrays
        every call: the generators' state and the latency ring persist across chunks)."""
        from .fast.records import Sensing

        return Sensing(self.perceive, self.use_range, self.r2, *self.draws.kernel_args(), self.nd2, self.lat,
                       self.ring)


def make_perception(config: PerceptionConfig | None, k: int) -> Perception | None:
    """A :class:`Perception`, or None for the paper's exact perception (nothing to apply)."""
    if config is None or config.exact:
        return None
    return Perception(config, k)


def percept_of(obs, k: int) -> Percept | None:
    """``obs.percept`` if it has one (checked against the controller's k), else None."""
    pc = getattr(obs, "percept", None)
    if pc is not None and pc.k != k:
        raise ValueError(f"the world perceives k = {pc.k} neighbours, the controller uses k = {k}")
    return pc


def decide_from_percept(pc: Percept, H: np.ndarray, turns_tab: np.ndarray, theta_th_rad: float, u: np.ndarray,
                        noise: np.ndarray | None):
    """A frozen PS decision from a percept: (turns, states, actions), the action drawn as
    :func:`pssim.fast.decide.decide` draws it (one uniform per agent)."""
    n = pc.heading.shape[0]
    h, nb, w = pc.heading, pc.neighbour, pc.target
    states = np.empty(n, dtype=np.int64)
    actions = np.empty(n, dtype=np.int64)
    turns = np.empty(n)
    use_noise = noise is not None
    nz = np.ascontiguousarray(noise, dtype=np.float64) if use_noise else np.zeros((1, 2))
    c = np.ascontiguousarray
    vector_states(c(h[:, 0]), c(h[:, 1]), c(nb[:, 0]), c(nb[:, 1]), c(w[:, 0]), c(w[:, 1]),
                  math.cos(theta_th_rad), theta_th_rad, nz, use_noise, states)
    draw_actions(H, states, np.ascontiguousarray(u, dtype=np.float64), turns_tab, actions, turns)
    return turns, states, actions


__all__ = ["PERCEPTION_SPAWN_KEY", "Percept", "PerceivedObservation", "Perception", "decide_from_percept",
           "KernelPerception", "PERCEPTION_DRAWS_VERSION", "PerceptionDraws", "make_perception", "noise_table", "percept_of", "perception_seed", "perception_streams", "sense"]
