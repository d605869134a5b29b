"""Frozen-policy rollouts through the World interface, with per-step metrics and observers.

The same function runs the point-agent world and the PyBullet world; recorders (video,
logs, physics monitors) are observers with optional methods ``on_reset(world, obs)``,
``on_step(world, obs, states, actions)``, ``on_close(world)`` and ``result() -> dict``, whose
items are merged into :attr:`RolloutResult.extra` (and so into its summary) at the end.

Windows used in summaries (see model.md: the peak elongation comes just before arrival, so
a steady navigation window is reported as well):
- alignment time: polarization is read at ``align_step`` (100 by default, the paper's t=100)
  and reported as ``polarization_aligned`` (with ``align_step`` beside it);
- steady window: from ``align_step`` to 80% of the first arrival (to the end if nobody
  arrives); its median elongation is ``elongation_steady``;
- navigation phase: from ``align_step`` to the first arrival; its maximum is
  ``elongation_peak``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
from numba import njit

from .kernels import (GRID_THRESHOLD, _knn_brute_all, _knn_grid_all, percept_from_neighbours,
                      sample_actions_kernel)
from .learning import noise_for, sample_actions
from .metrics import elongation, polarization
from .percept import observe_states
from .policy import Policy
from .world import Observation, World


def rollout_seeds(seed: int | np.random.SeedSequence) -> tuple[np.random.SeedSequence, ...]:
    """(init, actions, noise) seed sequences of an evaluation rollout."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return tuple(ss.spawn(3))


@dataclass
class RolloutResult:
    """Per-step metrics of one rollout (index 0 is the state after reset)."""

    seed: int | None
    t: np.ndarray
    polarization: np.ndarray
    elongation: np.ndarray
    centroid_distance: np.ndarray
    arrival_step: np.ndarray  # (N,), -1 = never arrived
    path_length: np.ndarray  # (N,) over the whole run
    state_counts: np.ndarray  # (9,)
    action_counts: np.ndarray  # (m,)
    positions: np.ndarray | None = None  # (K, N, 2) every record_positions_every steps
    headings: np.ndarray | None = None
    position_steps: np.ndarray | None = None
    align_step: int = 100
    path_to_arrival: np.ndarray | None = None  # (N,) path walked until arriving, nan if never
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return int(self.t[-1])

    def summary(self) -> dict[str, Any]:
        arr = self.arrival_step
        arrived = arr >= 0
        first = int(arr[arrived].min()) if arrived.any() else None
        last = int(arr.max()) if arrived.all() else None
        a = min(self.align_step, self.steps)
        end_nav = first if first is not None else self.steps
        end_steady = max(a + 1, int(0.8 * end_nav)) if first is not None else self.steps
        steady = self.elongation[a:end_steady + 1]
        nav = self.elongation[a:end_nav + 1]
        pol_steady = self.polarization[a:end_steady + 1]
        out = {
            "seed": self.seed,
            "steps": self.steps,
            "polarization_t0": float(self.polarization[0]),
            "align_step": a,
            "polarization_aligned": float(self.polarization[a]),
            "polarization_steady_mean": float(pol_steady.mean()) if pol_steady.size else None,
            "polarization_final": float(self.polarization[-1]),
            "elongation_steady": float(np.median(steady)) if steady.size else None,
            "elongation_peak": float(nav.max()) if nav.size else None,
            "elongation_peak_step": int(a + np.argmax(nav)) if nav.size else None,
            "steady_window": [a, int(end_steady)],
            "first_arrival": first,
            "last_arrival": last,
            "arrived_fraction": float(arrived.mean()),
            "success": bool(arrived.all()),
            "final_centroid_distance": float(self.centroid_distance[-1]),
            "mean_path_length": float(self.path_length.mean()),
            "mean_path_to_arrival": (float(np.nanmean(self.path_to_arrival))
                                     if self.path_to_arrival is not None and arrived.any() else None),
        }
        out.update(self.extra)
        return out


class PSController:
    """Turns from a frozen PS policy: percept states, then actions sampled from H.

    Any object with ``m`` and ``decide(obs, act_rng, noise) -> (turns, states, actions)`` can
    stand in for it in :func:`rollout` (the weighted Vicsek baseline does).
    """

    def __init__(self, policy: Policy):
        self.policy = policy
        self.H = policy.H.copy()
        self.m = policy.m
        self.k = policy.k
        self.turns = policy.turns_rad
        self.theta_th_rad = np.radians(policy.theta_th_deg)

    def decide(self, obs: Observation, act_rng: np.random.Generator, noise: np.ndarray | None):
        p, h, tg, k, tab = obs.positions, obs.headings, obs.target, self.k, self.turns
        n = p.shape[0]
        if (_fast_arrays(p, h, tg, tab, self.H) and h.shape == p.shape and p.shape[1] == 2 and tg.shape == (2,)
                and type(k) is int and 1 <= k < n and tab.ndim == 1 and self.H.ndim == 2
                and (noise is None or (type(noise) is np.ndarray and noise.dtype == np.float64
                                       and noise.shape == (n, 2) and noise.flags.c_contiguous))):
            # the same kernels as observe_states and sample_actions, fused into one call
            th = self.theta_th_rad
            u = act_rng.random(n)
            states = np.empty(n, dtype=np.int64)
            actions = np.empty(n, dtype=np.int64)
            turns = np.empty(n)
            _decide_kernel(p, h, float(tg[0]), float(tg[1]), k, math.cos(th), float(th),
                           _NO_NOISE if noise is None else noise, noise is not None, n > GRID_THRESHOLD,
                           self.H, u, tab, states, actions, turns)
            return turns, states, actions
        states = observe_states(obs, k, self.theta_th_rad, noise)
        u = act_rng.random(obs.n)
        if states.dtype == np.int64 and states.ndim == 1 and self.H.dtype == np.float64:
            # the numba twin of sample_actions (same sequential row sums, same picks)
            actions = np.empty(states.shape[0], dtype=np.int64)
            sample_actions_kernel(self.H, states, u, actions)
        else:
            actions = sample_actions(self.H, states, u)
        return self.turns[actions], states, actions


def _fast_arrays(*arrays) -> bool:
    """All plain C-contiguous float64 numpy arrays (the fused decide kernel's inputs)."""
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype != np.float64 or not a.flags.c_contiguous:
            return False
    return True


_NO_NOISE = np.zeros((1, 2))


@njit(cache=True)
def _decide_kernel(p, h, tx, ty, k, cos_th, theta_th, noise, use_noise, use_grid, H, u, tab, states, actions,
                   turns):
    """:func:`pssim.kernels.percept_states` (kNN: brute force, or the grid above
    ``GRID_THRESHOLD`` agents) then :func:`pssim.kernels.sample_actions_kernel` and the turns
    ``tab[actions]``: the same kernels on the same numbers, so the same states and actions."""
    n = p.shape[0]
    px = np.empty(n)
    py = np.empty(n)
    hx = np.empty(n)
    hy = np.empty(n)
    for i in range(n):
        px[i] = p[i, 0]
        py[i] = p[i, 1]
        hx[i] = h[i, 0]
        hy[i] = h[i, 1]
    nbrs = np.empty((n, k), dtype=np.int64)
    if use_grid:
        _knn_grid_all(px, py, k, nbrs, False, np.empty(n + 1), np.empty(n + 1, dtype=np.int64), np.empty(k),
                      np.empty(k, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
                      np.empty(4 * n + 17, dtype=np.int64), np.empty(n), np.empty(n))
    else:
        _knn_brute_all(px, py, k, nbrs, False, np.empty(n), np.empty(n + 16), np.empty(n + 1, dtype=np.int64),
                       np.empty(k), np.empty(k, dtype=np.int64))
    percept_from_neighbours(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, states)
    sample_actions_kernel(H, states, u, actions)
    for i in range(n):
        turns[i] = tab[actions[i]]


_MEASURE_SIG = ("void(float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], boolean, float64[:, ::1], "
                "boolean, int64[::1], float64[::1], float64[::1], int64, float64, float64[::1])")


@njit(_MEASURE_SIG, cache=True)
def _measure_kernel(p, h, target, prev_c, has_prev, prev_p, has_prev_p, arrival, path, path_at_arrival, i,
                    arrival_r2, out):
    """The elementwise part of rollout's per-step metrics, bit-identical to the numpy code
    (:meth:`_Measure._numpy`) for C-contiguous (N, 2) p and h: path += hypot(p - prev_p)
    (math.hypot and np.hypot are both libm's hypot), out[0:2] = centroid (p.mean(axis=0):
    sequential column sums / N), out[2:4] = the motion direction d (centroid step, or the mean
    heading when there is no previous centroid or the step is zero), out[4:6] = polarization's
    mean unit heading, out[6] = |target - centroid| (hypot); marks arrivals."""
    n = p.shape[0]
    sx = 0.0
    sy = 0.0
    hx = 0.0
    hy = 0.0
    ux = 0.0
    uy = 0.0
    for j in range(n):
        if has_prev_p:
            path[j] += math.hypot(p[j, 0] - prev_p[j, 0], p[j, 1] - prev_p[j, 1])
        sx += p[j, 0]
        sy += p[j, 1]
        a = h[j, 0]
        b = h[j, 1]
        hx += a
        hy += b
        norm = math.sqrt(a * a + b * b)
        if norm == 0:
            norm = 1.0
        ux += a / norm
        uy += b / norm
        wx = p[j, 0] - target[0]
        wy = p[j, 1] - target[1]
        if wx * wx + wy * wy <= arrival_r2 and arrival[j] < 0:
            arrival[j] = i
            path_at_arrival[j] = path[j]
    cx = sx / n
    cy = sy / n
    out[0] = cx
    out[1] = cy
    if has_prev:
        dx = cx - prev_c[0]
        dy = cy - prev_c[1]
    else:
        dx = hx / n
        dy = hy / n
    if not (dx != 0 or dy != 0):  # not np.any(d) (NaN counts as non-zero)
        dx = hx / n
        dy = hy / n
    out[2] = dx
    out[3] = dy
    out[4] = ux / n
    out[5] = uy / n
    out[6] = math.hypot(target[0] - cx, target[1] - cy)


@njit("float64(float64[::1], float64[::1], float64)", cache=True)
def _box_ratio(a, b, eps):
    """(a.max() - a.min()) / max(b.max() - b.min(), eps) with numpy's NaN propagation; NaN
    flags a zero length (a.max() == a.min() == 0), whose sign the caller takes from numpy."""
    amax = amin = a[0]
    bmax = bmin = b[0]
    nan_a = amax != amax
    nan_b = bmax != bmax
    for j in range(1, a.shape[0]):
        x = a[j]
        y = b[j]
        nan_a |= x != x
        nan_b |= y != y
        if x > amax:
            amax = x
        if x < amin:
            amin = x
        if y > bmax:
            bmax = y
        if y < bmin:
            bmin = y
    if nan_a or nan_b:
        return amax - amin + bmax - bmin + math.nan  # NaN, as numpy gives
    if amax == 0.0 and amin == 0.0:
        return math.nan
    width = bmax - bmin  # its sign of zero does not matter: max(+-0, eps) = eps
    return (amax - amin) / (width if width > eps else eps)


def _elongation(p: np.ndarray, d0: float, d1: float, eps: float = 1e-9) -> float:
    """:func:`pssim.metrics.elongation` along (d0, d1) without the box corners (same numbers)."""
    nd = float(np.hypot(d0, d1))
    if nd == 0:
        d, perp = _E0, _E1
    else:
        u0, u1 = d0 / nd, d1 / nd
        d, perp = np.array([u0, u1]), np.array([-u1, u0])
    a = p @ d
    b = p @ perp
    r = _box_ratio(a, b, eps)
    if r != r and not (np.isnan(a).any() or np.isnan(b).any()):
        return float(a.max() - a.min()) / max(float(b.max() - b.min()), eps)
    return r


_E0, _E1 = np.array([1.0, 0.0]), np.array([-0.0, 1.0])


class _Measure:
    """Rollout's per-step group metrics into preallocated arrays (see :func:`rollout`)."""

    def __init__(self, steps: int, n: int, arrival_radius: float):
        self.arrival_r2 = arrival_radius ** 2
        self.pol = np.empty(steps + 1)
        self.elo = np.empty(steps + 1)
        self.cdist = np.empty(steps + 1)
        self.arrival = np.full(n, -1, dtype=np.int64)
        self.path = np.zeros(n)
        self.path_at_arrival = np.full(n, np.nan)
        self._out = np.empty(8)

    def __call__(self, i: int, o: Observation, prev_centroid: np.ndarray | None,
                 prev_positions: np.ndarray | None = None) -> np.ndarray:
        """Metrics of step i (first adding the path walked since ``prev_positions``); returns
        the centroid (pass it back as prev_centroid next step)."""
        p, h, tg = o.positions, o.headings, o.target
        try:
            if not (p.shape == h.shape and p.shape[1] == 2 and p.shape[0] > 0 and tg.shape == (2,)
                    and (prev_positions is None or prev_positions.shape == p.shape)):
                raise TypeError
            out = self._out
            _measure_kernel(p, h, tg, out if prev_centroid is None else prev_centroid, prev_centroid is not None,
                            p if prev_positions is None else prev_positions, prev_positions is not None,
                            self.arrival, self.path, self.path_at_arrival, i, self.arrival_r2, out)
        except (TypeError, AttributeError, IndexError):  # another dtype or layout: the numpy code
            if prev_positions is not None:
                self.path += np.hypot(*(p - prev_positions).T)
            return self._numpy(i, o, prev_centroid)
        m = out[4:6].copy()
        self.pol[i] = float(np.sqrt(m @ m))
        self.elo[i] = _elongation(p, out[2], out[3])
        self.cdist[i] = out[6]
        return out[0:2].copy()

    def _numpy(self, i: int, o: Observation, prev_centroid: np.ndarray | None) -> np.ndarray:
        """The numpy reference of :meth:`__call__` (any array layout)."""
        c = o.positions.mean(axis=0)
        d = o.headings.mean(axis=0) if prev_centroid is None else c - prev_centroid
        if not np.any(d):
            d = o.headings.mean(axis=0)
        self.pol[i] = polarization(o.headings)
        self.elo[i] = elongation(o.positions, d)
        self.cdist[i] = float(np.hypot(*(o.target - c)))
        w = o.positions - o.target[None, :]
        inside = (w[:, 0] ** 2 + w[:, 1] ** 2 <= self.arrival_r2) & (self.arrival < 0)
        self.arrival[inside] = i
        self.path_at_arrival[inside] = self.path[inside]
        return c


def _call(observers: Iterable, name: str, *args) -> None:
    for ob in observers:
        fn = getattr(ob, name, None)
        if fn is not None:
            fn(*args)


def rollout(world: World, policy, steps: int | None = None, seed: int | np.random.SeedSequence = 0, *,
            sigma_deg: float = 0.0, observers: Iterable = (), record_positions_every: int = 0,
            align_step: int = 100, progress=None) -> RolloutResult:
    """Run a frozen policy for ``steps`` control steps and measure the group every step.

    Args:
        world: any World; it is reset with the first of :func:`rollout_seeds` (seed).
        policy: a frozen :class:`Policy` (never modified) or a controller (see
            :class:`PSController`).
        steps: control steps (default: the world's scenario.steps).
        seed: rollout seed; the same seed gives the same run in the same world.
        sigma_deg: sensory noise on both perceived angles, degrees.
        observers: recorders called after reset and after every step.
        record_positions_every: keep positions/headings every this many steps (0 = never).
        align_step: step at which "polarization after alignment" is read (paper: 100).
        progress: optional callable(n) called with 1 after each step (a progress bar).
    """
    observers = list(observers)
    steps = world.scenario.steps if steps is None else int(steps)
    init_ss, act_ss, noise_ss = rollout_seeds(seed)
    act_rng = np.random.default_rng(act_ss)
    noise_rng = np.random.default_rng(noise_ss)
    sigma = np.radians(sigma_deg)
    n = world.n_agents
    ctrl = PSController(policy) if isinstance(policy, Policy) else policy
    meas = _Measure(steps, n, world.scenario.arrival_radius)
    pol, elo, cdist = meas.pol, meas.elo, meas.cdist
    arrival, path, path_at_arrival = meas.arrival, meas.path, meas.path_at_arrival
    scount = np.zeros(9, dtype=np.int64)
    acount = np.zeros(ctrl.m, dtype=np.int64)
    rec_pos, rec_head, rec_t = [], [], []

    obs = world.reset(init_ss)
    _call(observers, "on_reset", world, obs)

    def measure(i: int, o: Observation, prev_centroid: np.ndarray | None,
                prev_positions: np.ndarray | None = None) -> np.ndarray:
        c = meas(i, o, prev_centroid, prev_positions)
        if record_positions_every and i % record_positions_every == 0:
            rec_pos.append(o.positions.copy())
            rec_head.append(o.headings.copy())
            rec_t.append(i)
        return c

    centroid = measure(0, obs, None)
    try:
        for i in range(1, steps + 1):
            noise = noise_for(noise_rng, sigma, n)
            turns, states, actions = ctrl.decide(obs, act_rng, noise)
            scount += np.bincount(states, minlength=9)
            acount += np.bincount(actions, minlength=ctrl.m)
            world.apply_turns(turns)
            new = world.step()
            centroid = measure(i, new, centroid, obs.positions)  # path += |new - old| first
            obs = new
            _call(observers, "on_step", world, obs, states, actions)
            if progress is not None:
                progress(1)
    finally:
        _call(observers, "on_close", world)
    res = RolloutResult(
        seed=None if isinstance(seed, np.random.SeedSequence) else int(seed),
        t=np.arange(steps + 1), polarization=pol, elongation=elo, centroid_distance=cdist,
        arrival_step=arrival, path_length=path, state_counts=scount, action_counts=acount,
        align_step=align_step, path_to_arrival=path_at_arrival,
    )
    for ob in observers:  # monitors report their figures into the result
        fn = getattr(ob, "result", None)
        if fn is not None:
            res.extra.update(fn())
    if record_positions_every:
        res.positions = np.array(rec_pos)
        res.headings = np.array(rec_head)
        res.position_steps = np.array(rec_t)
    return res
