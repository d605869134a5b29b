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

Random numbers: three generators per rollout (:func:`perception_streams`: packet loss,
bearing errors, target errors), spawned from the world's reset seed (the first of
:func:`pssim.episode.rollout_seeds`) extended by :data:`PERCEPTION_SPAWN_KEY`, so the action
and sensory-noise streams are untouched. Per step each draws only when its level is above 0:
packet-loss uniforms (N, k), bearing errors (N, k), target errors (N,); a chunk of steps drawn
at once (the fused loops, :func:`draw_perception`) gives the same numbers.
Slots are the k nearest in ascending agent index (the order of the percept sum).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numba import njit

from .config import PerceptionConfig
from .fast.knn import knn
from .fast.sense import sense_one
from .fast.step import percept_state, pick_action, row_cumsums
from .world import Observation

#: the spawn-key element that derives the perception stream from the world's reset seed
PERCEPTION_SPAWN_KEY = 0x5045_5243  # "PERC"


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
    nbrs = knn(p, k)  # (N, k) ascending index; the k nearest in range are those of these within range
    z2 = np.zeros((1, 1))
    use_loss, use_bear, use_targ = loss_u is not None, bearing_err is not None, target_err is not None
    lu = np.ascontiguousarray(loss_u, dtype=np.float64) if use_loss else z2
    be = np.ascontiguousarray(bearing_err, dtype=np.float64) if use_bear else z2
    te = np.ascontiguousarray(target_err, dtype=np.float64) if use_targ else z2[0]
    if (use_loss and lu.shape != (n, k)) or (use_bear and be.shape != (n, k)) or (use_targ and te.shape != (n,)):
        raise ValueError(f"draws must be (N, k) = {(n, k)} for loss and bearing, (N,) for the target")
    u = np.empty((n, 2))
    w = np.empty((n, 2))
    heard = np.empty(n, dtype=np.int64)
    tg = np.asarray(target, dtype=np.float64)
    _sense(p, h, float(tg[0]), float(tg[1]), nbrs, model == "range_bearing", float(range_m) ** 2, lu, use_loss,
           float(packet_loss), be, use_bear, te, use_targ, u, w, heard)
    return Percept(int(t), int(k), h.copy(), u, w, heard)


@njit(cache=True)
def _sense(p, h, tx, ty, nbrs, use_range, r2, loss_u, use_loss, p_loss, berr, use_berr, terr, use_terr, u, w, heard):
    """The percept sums of :func:`sense` (numba), in place: u, w (N, 2), heard (N,), by
    :func:`pssim.fast.sense.sense_one` (the fused loops' own)."""
    px = np.ascontiguousarray(p[:, 0])
    py = np.ascontiguousarray(p[:, 1])
    hx = np.ascontiguousarray(h[:, 0])
    hy = np.ascontiguousarray(h[:, 1])
    for i in range(p.shape[0]):
        ux, uy, wx, wy, cnt = sense_one(i, px, py, hx, hy, nbrs, tx, ty, use_range, r2, loss_u, use_loss, p_loss,
                                        berr, use_berr, terr, use_terr)
        u[i, 0] = ux
        u[i, 1] = uy
        w[i, 0] = wx
        w[i, 1] = wy
        heard[i] = cnt


def perception_streams(seed: np.random.SeedSequence) -> tuple[np.random.Generator, ...]:
    """The (packet loss, bearing error, target error) generators of one run: three streams
    spawned from :func:`perception_seed`, so that drawing a chunk of steps at once (the fused
    loops) gives the same numbers as drawing step by step (the World path)."""
    return tuple(np.random.default_rng(ss) for ss in perception_seed(seed).spawn(3))


def draw_perception(config: PerceptionConfig, streams, steps: int, n: int, k: int):
    """``steps`` steps of draws, (loss (steps, N, k), bearing (steps, N, k), target (steps, N)),
    each None when its level is 0."""
    loss_rng, bear_rng, targ_rng = streams
    loss = loss_rng.random((steps, n, k)) if config.packet_loss > 0 else None
    bear = (bear_rng.normal(0.0, math.radians(config.bearing_noise_deg), (steps, n, k))
            if config.bearing_noise_deg > 0 else None)
    targ = (targ_rng.normal(0.0, math.radians(config.target_bearing_noise_deg), (steps, n))
            if config.target_bearing_noise_deg > 0 else None)
    return loss, bear, targ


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
        self.bearing_rad = math.radians(config.bearing_noise_deg)
        self.target_rad = math.radians(config.target_bearing_noise_deg)
        self.rng: tuple[np.random.Generator, ...] | None = None
        self._buf: deque[Percept] = deque(maxlen=config.latency_steps + 1)

    def check(self, scenario) -> None:
        """Refuse a scenario this model cannot perceive (ConfigError / ValueError, one line)."""
        self.config.check_scenario(scenario)
        if self.k >= scenario.N:
            raise ValueError(f"perception with k = {self.k} neighbours needs more than {self.k} agents, got N = {scenario.N}")

    def reset(self, seed: np.random.SeedSequence, obs: Observation) -> Percept:
        """A new run: the generator from the world's reset seed, the buffer filled by the reset percept."""
        self.rng = perception_streams(seed)
        self._buf.clear()
        return self.observe(obs)

    def observe(self, obs: Observation) -> Percept:
        """Sense the true state of ``obs`` (once per control step) and return the delayed percept."""
        if self.rng is None:
            raise RuntimeError("Perception.observe() before reset()")
        c, n, k = self.config, obs.n, self.k
        loss, bear, targ = (None if x is None else x[0] for x in draw_perception(c, self.rng, 1, n, k))
        pc = sense(obs.positions, obs.headings, obs.target, k, model=c.model, range_m=c.range_m, loss_u=loss,
                   packet_loss=c.packet_loss, bearing_err=bear, target_err=targ, t=obs.t)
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
    the same streams and draws as :class:`Perception` on the World path, a chunk at a time.

    ``KernelPerception(None, ...)`` (or an exact config) is the exact percept: ``perceive`` False."""

    _D3 = np.zeros((1, 1, 1))
    _D2 = np.zeros((1, 1))

    def __init__(self, config: PerceptionConfig | None, seed: np.random.SeedSequence, n: int, k: int):
        self.config = config
        self.perceive = config is not None and not config.exact
        self.n, self.k = int(n), int(k)
        c = config if self.perceive else PerceptionConfig()
        self.use_range = c.model == "range_bearing"
        self.r2 = float(c.range_m) ** 2 if self.use_range else 0.0
        self.p_loss = float(c.packet_loss)
        self.lat = int(c.latency_steps)
        self.ring = np.zeros((self.lat + 1, self.n, 6)) if self.perceive else np.zeros((1, 1, 6))
        self.streams = perception_streams(seed) if self.perceive else None

    def args(self, steps: int) -> tuple:
        """The loops' perception arguments for the next ``steps`` steps (draws included)."""
        if not self.perceive:
            return (False, False, 0.0, self._D3, False, 0.0, self._D3, False, self._D2, False, 0, self.ring)
        loss, bear, targ = draw_perception(self.config, self.streams, steps, self.n, self.k)
        return (True, self.use_range, self.r2, self._D3 if loss is None else loss, loss is not None, self.p_loss,
                self._D3 if bear is None else bear, bear is not None, self._D2 if targ is None else targ,
                targ is not None, self.lat, self.ring)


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


@njit(cache=True)
def percept_states(hx, hy, ux, uy, wx, wy, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) from perceived vectors, binned by :func:`pssim.fast.step.percept_state`
    (the same function :func:`pssim.fast.step.percept_all` uses)."""
    for i in range(hx.shape[0]):
        if use_noise:
            out[i] = percept_state(hx[i], hy[i], ux[i], uy[i], wx[i], wy[i], cos_th, theta_th, noise[i, 0],
                                   noise[i, 1], True)
        else:
            out[i] = percept_state(hx[i], hy[i], ux[i], uy[i], wx[i], wy[i], cos_th, theta_th, 0.0, 0.0, False)


@njit(cache=True)
def _actions(H, states, u, tab, actions, turns):
    ns, m = H.shape
    cum = np.empty(ns * m)
    row_cumsums(H.reshape(ns * m), cum, ns, m)
    for i in range(states.shape[0]):
        a = pick_action(cum, states[i] * m, m, u[i])
        actions[i] = a
        turns[i] = tab[a]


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
    percept_states(c(h[:, 0]), c(h[:, 1]), c(nb[:, 0]), c(nb[:, 1]), c(w[:, 0]), c(w[:, 1]),
                   math.cos(theta_th_rad), theta_th_rad, nz, use_noise, states)
    _actions(H, states, np.ascontiguousarray(u, dtype=np.float64), turns_tab, actions, turns)
    return turns, states, actions


__all__ = ["PERCEPTION_SPAWN_KEY", "Percept", "PerceivedObservation", "Perception", "decide_from_percept",
           "KernelPerception", "draw_perception", "make_perception", "percept_of", "perception_seed", "perception_streams", "sense"]
