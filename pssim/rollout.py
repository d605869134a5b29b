"""Frozen-policy rollouts through the World interface, with per-step metrics and observers.

The same function runs the point-agent world and the PyBullet world; recorders (video,
logs, physics monitors) are observers with optional methods ``on_reset(world, obs)``,
``on_step(world, obs, states, actions)``, ``on_close(world)`` and ``result() -> dict``, whose
items are merged into :attr:`RolloutResult.extra` (and so into its summary) at the end.

Two paths, one result: :func:`rollout` runs a PS policy in the paper's point-agent world
(no perception model, no arena, no observers; :func:`fast_path_refusal` says when) in the
fused numba kernel :func:`pssim.fast.rollout.rollout_loop`, from the same seeds and random
numbers, with the same metric functions; everything else (the robot world, baselines,
perception models, arenas, recorders) steps through the World interface. The two give equal
results (states, actions and every per-step series bit for bit,
``tests/test_fast_rollout.py``); ``path="world"`` forces the World interface.

Windows used in summaries (see model.md: the peak elongation comes just before arrival, so
a steady navigation window is reported as well):
- alignment time: polarization is read at ``align_step`` (100 by default, the paper's t=100)
  and reported as ``polarization_aligned`` (with ``align_step`` beside it);
- steady window: from ``align_step`` to 80% of the first arrival (to the end if nobody
  arrives); its median elongation is ``elongation_steady``;
- navigation phase: from ``align_step`` to the first arrival; its maximum is
  ``elongation_peak``;
- whole run: ``polarization_mean`` is the mean over every step (the paper's Table 3 read as
  a time average);
- after arrival: ``polarization_after_arrival`` is the mean from the last arrival (the first
  when not everyone arrived) to the end, the paper's circling phase; None if nobody arrived.

Queue and circling measures (model.md section 15): ``longitudinal_order_steady`` (mean over
the steady window) and ``longitudinal_order_mean`` (whole run) of the per-step longitudinal
order; over the after-arrival window, ``circling_turn_rate`` (mean signed turn of the centroid's
displacement, radians per step, + = counter-clockwise; ``circling_turn_rate_abs`` its absolute
value, the speed of turning in either sense), ``circling_handedness`` (the share of
counter-clockwise minus clockwise turns, in [-1, 1]) and ``ring_radius`` (mean distance of the
agents from the target).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from .episode import CHUNK_STEPS, rollout_seeds
from .fast.decide import decide
from .fast.knn import GRID_THRESHOLD, knn_workspace
from .fast.measure import measure_step, order_step
from .fast.records import Metrics, Motion, Swarm
from .fast.rollout import rollout_loop
from .fast.rng import uniforms
from .kinematic import KinematicWorld
from .perception import KernelPerception, decide_from_percept, percept_of
from .policy import Policy
from .world import Observation, World, as_seed_sequence

#: the width floor of the elongation ratio (pssim.model.elongation's eps)
ELONGATION_EPS = 1e-9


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
    longitudinal_order: np.ndarray | None = None  # (steps + 1,) model.md section 15.1
    centroid: np.ndarray | None = None  # (steps + 1, 2) the group's mean position
    target_distance_mean: np.ndarray | None = None  # (steps + 1,) mean over agents of |p_i - target|
    path: str = "world"  # which implementation ran it: "world" (the World interface) or "fast" (fused)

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
        # steady window [a, 80% of the first arrival], at least [a, a + 1] while that is still
        # before the first arrival; the whole run if nobody arrives; empty (None) when the first
        # arrival comes before the window could start
        if first is None:
            end_steady = self.steps
        else:
            end_steady = max(a + 1, int(0.8 * first)) if first > a + 1 else a - 1
        steady = self.elongation[a:end_steady + 1] if end_steady >= a else self.elongation[:0]
        nav = self.elongation[a:end_nav + 1] if end_nav >= a else self.elongation[:0]
        pol_steady = self.polarization[a:end_steady + 1] if end_steady >= a else self.polarization[:0]
        # after arrival (the paper's circling phase): from the last arrival, or the first when
        # not everyone arrived, to the end
        after = last if last is not None else first
        out = {
            "seed": self.seed,
            "steps": self.steps,
            "polarization_t0": float(self.polarization[0]),
            "align_step": a,
            "polarization_aligned": float(self.polarization[a]),
            "polarization_steady_mean": float(pol_steady.mean()) if pol_steady.size else None,
            "polarization_final": float(self.polarization[-1]),
            "polarization_mean": float(self.polarization.mean()),
            "polarization_after_arrival": (float(self.polarization[after:].mean())
                                           if after is not None and after < self.steps else None),
            "elongation_steady": float(np.median(steady)) if steady.size else None,
            "elongation_peak": float(nav.max()) if nav.size else None,
            "elongation_peak_step": int(a + np.argmax(nav)) if nav.size else None,
            "steady_window": [a, int(end_steady)] if steady.size else None,
            "first_arrival": first,
            "last_arrival": last,
            "arrived_fraction": float(arrived.mean()),
            "success": bool(arrived.all()),
            "final_centroid_distance": float(self.centroid_distance[-1]),
            "mean_path_length": float(self.path_length.mean()),
            "mean_path_to_arrival": (float(np.nanmean(self.path_to_arrival))
                                     if self.path_to_arrival is not None and arrived.any() else None),
        }
        out.update(self.queue_figures(a, end_steady, after))
        out.update(self.extra)
        return out

    def queue_figures(self, a: int, end_steady: int, after: int | None) -> dict[str, Any]:
        """Longitudinal order over the steady window [a, end_steady] and the whole run, and the
        circling figures over [after, steps] (model.md section 15); None where a window is
        empty or the series was not recorded."""
        lo = self.longitudinal_order
        out: dict[str, Any] = {"longitudinal_order_steady": None, "longitudinal_order_mean": None,
                               "circling_turn_rate": None, "circling_turn_rate_abs": None,
                               "circling_handedness": None, "ring_radius": None}
        if lo is not None:
            out["longitudinal_order_steady"] = _finite_mean(lo[a:end_steady + 1]) if end_steady >= a else None
            out["longitudinal_order_mean"] = _finite_mean(lo)
        if after is None or after >= self.steps:
            return out
        if self.target_distance_mean is not None:
            out["ring_radius"] = _finite_mean(self.target_distance_mean[after:])
        if self.centroid is not None:
            turns = centroid_turns(self.centroid[after:])
            if turns.size:
                out["circling_turn_rate"] = float(turns.mean())
                out["circling_turn_rate_abs"] = abs(out["circling_turn_rate"])
                out["circling_handedness"] = float((np.count_nonzero(turns > 0) - np.count_nonzero(turns < 0))
                                                   / turns.size)
        return out


def _finite_mean(x: np.ndarray) -> float | None:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


def centroid_turns(c: np.ndarray) -> np.ndarray:
    """Signed turns (radians, + = counter-clockwise) between consecutive displacements of a path
    c (K, 2): the angle from d(t-1) to d(t), d(t) = c(t) - c(t-1), for t = 2..K-1; turns that
    involve a zero (or non-finite) displacement are left out (model.md section 15.2)."""
    c = np.asarray(c, dtype=np.float64)
    d = np.diff(c, axis=0)
    if d.shape[0] < 2:
        return np.empty(0)
    d0, d1 = d[:-1], d[1:]
    cross = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
    dot = d0[:, 0] * d1[:, 0] + d0[:, 1] * d1[:, 1]
    n = np.hypot(d[:, 0], d[:, 1])
    ok = (n[:-1] > 0) & (n[1:] > 0) & np.isfinite(cross) & np.isfinite(dot)
    return np.arctan2(cross[ok], dot[ok])


class PSController:
    """Turns from a frozen PS policy: percept states, then actions sampled from H.

    The decision is :func:`pssim.fast.decide.decide` (the fast path's kNN, percept and action
    draw, as in training). Any object with ``m`` and ``decide(obs, act_rng, noise) ->
    (turns, states, actions)`` can stand in for it in :func:`rollout` (the weighted Vicsek
    baseline does).
    """

    def __init__(self, policy: Policy):
        self.policy = policy
        self.H = np.ascontiguousarray(policy.H, dtype=np.float64).copy()
        self.m = policy.m
        self.k = int(policy.k)
        self.turns = np.ascontiguousarray(policy.turns_rad)
        self.theta_th_rad = math.radians(policy.theta_th_deg)
        self._ws: tuple | None = None

    def decide(self, obs: Observation, act_rng: np.random.Generator, noise: np.ndarray | None):
        pc = percept_of(obs, self.k)  # a world's perception model (docs/model.md, section 16)
        if pc is not None:
            return decide_from_percept(pc, self.H, self.turns, self.theta_th_rad, act_rng.random(obs.n), noise)
        p = np.asarray(obs.positions, dtype=np.float64)
        h = np.asarray(obs.headings, dtype=np.float64)
        n = p.shape[0]
        if p.shape != (n, 2) or h.shape != (n, 2) or not 1 <= self.k < n:
            raise ValueError(f"observation of {n} agents does not fit a policy with k = {self.k}")
        if self._ws is None or self._ws[0].shape[0] != n:
            self._ws = (np.empty((n, self.k), dtype=np.int64), knn_workspace(n, self.k))
        nbrs, kws = self._ws
        u = act_rng.random(n)
        states = np.empty(n, dtype=np.int64)
        actions = np.empty(n, dtype=np.int64)
        turns = np.empty(n)
        use_noise = noise is not None
        nz = np.ascontiguousarray(noise, dtype=np.float64) if use_noise else _NO_NOISE
        decide(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), np.ascontiguousarray(h[:, 0]),
               np.ascontiguousarray(h[:, 1]), float(obs.target[0]), float(obs.target[1]), nbrs, n > GRID_THRESHOLD,
               math.cos(self.theta_th_rad), self.theta_th_rad, nz, use_noise, self.H, u, self.turns,
               states, actions, turns, kws)
        return turns, states, actions


_NO_NOISE = np.zeros((1, 2))


class _Measure:
    """Rollout's per-step group metrics into preallocated arrays (:func:`pssim.fast.measure.measure_step`)."""

    def __init__(self, steps: int, n: int, arrival_radius: float):
        self.arrival_r2 = float(arrival_radius) ** 2
        self.pol = np.empty(steps + 1)
        self.elo = np.empty(steps + 1)
        self.cdist = np.empty(steps + 1)
        self.arrival = np.full(n, -1, dtype=np.int64)
        self.path = np.zeros(n)
        self.path_at_arrival = np.full(n, np.nan)
        self.order = np.empty(steps + 1)
        self.centroid = np.empty((steps + 1, 2))
        self.tdist = np.empty(steps + 1)
        self._out = np.empty(5)
        self._out2 = np.empty(2)
        self._nn = np.empty((n, 1), dtype=np.int64)
        self._grid = n > GRID_THRESHOLD

    def __call__(self, i: int, o: Observation, prev_centroid: np.ndarray | None,
                 prev_positions: np.ndarray | None = None) -> np.ndarray:
        """Metrics of step i (first adding the path walked since ``prev_positions``); returns
        the centroid (pass it back as prev_centroid next step)."""
        p = np.ascontiguousarray(o.positions, dtype=np.float64)
        h = np.ascontiguousarray(o.headings, dtype=np.float64)
        pp = p if prev_positions is None else np.ascontiguousarray(prev_positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or h.shape != p.shape or pp.shape != p.shape or p.shape[0] == 0:
            raise ValueError(f"observation arrays must be (N, 2) alike, got {p.shape}, {h.shape}, {pp.shape}")
        has_prev = prev_centroid is not None
        cx, cy = (float(prev_centroid[0]), float(prev_centroid[1])) if has_prev else (0.0, 0.0)
        out = self._out
        measure_step(p, h, float(o.target[0]), float(o.target[1]), cx, cy, has_prev, pp, prev_positions is not None,
                     self.arrival, self.path, self.path_at_arrival, i, self.arrival_r2, ELONGATION_EPS, out)
        self.pol[i] = out[2]
        self.elo[i] = out[3]
        self.cdist[i] = out[4]
        self.centroid[i] = out[0:2]
        out2 = self._out2
        order_step(p, h, float(o.target[0]), float(o.target[1]), self._grid, self._nn, out2)
        self.order[i] = out2[0]
        self.tdist[i] = out2[1]
        return out[0:2].copy()


def _call(observers: Iterable, name: str, *args) -> None:
    for ob in observers:
        fn = getattr(ob, name, None)
        if fn is not None:
            fn(*args)


#: the ``path`` values of :func:`rollout`
ROLLOUT_PATHS = ("auto", "world", "fast")
#: every attribute of a KinematicWorld that the fused rollout accounts for (state it replaces,
#: options it refuses unless nominal, and track_m, which only actuation reads); any other
#: attribute is an option added since and sends the rollout through the World interface
_KNOWN_WORLD_STATE = frozenset({"scenario", "perception", "arena", "actuation", "faults", "track_m",
                                "_pos", "_head", "_speeds", "_turns", "t"})


def fast_path_refusal(world: World, policy, observers: Iterable = ()) -> str | None:
    """Why :func:`rollout` cannot run this rollout in the fused kernel, or None when it can.

    The fused frozen rollout (:func:`pssim.fast.rollout.rollout_loop`) is the World-interface
    rollout bit for bit exactly when: the world is a :class:`pssim.kinematic.KinematicWorld`
    itself (not a subclass), with any perception model (docs/model.md 16.1: the fused loop
    senses with :mod:`pssim.fast.sense` and the same streams), no arena (no walls,
    obstacles or dense start), nominal actuation and no faults, and no attribute the fused
    rollout does not know (an option added later goes through the World interface until it is
    accounted for here); the controller is a PS :class:`Policy` or a
    :class:`PSController` itself; and nothing observes the steps (no observers or recorders).
    Sensory noise (``sigma_deg``), a moving target, recorded positions, any N and a progress
    callback are all on the fast path.
    """
    if type(world) is not KinematicWorld:
        return f"the world is a {type(world).__name__}, not the point-agent KinematicWorld"
    unknown = sorted(set(vars(world)) - _KNOWN_WORLD_STATE)
    if unknown:  # a world option added since: the World interface until the fast path knows it
        return f"the world has state the fused rollout does not know: {', '.join(unknown)}"
    if world.arena is not None:
        return "the world has an arena (docs/model.md, section 16.2)"
    if getattr(world, "actuation", None) is not None:
        return "the world has an actuation model (docs/physics.md, section 17)"
    if getattr(world, "faults", None) is not None:
        return "the world has faults (docs/physics.md, section 17)"
    if not (isinstance(policy, Policy) or type(policy) is PSController):
        return f"the controller is a {type(policy).__name__}, not a PS policy"
    if list(observers):
        return "observers watch the steps"
    return None


def rollout(world: World, policy, steps: int | None = None, seed: int | np.random.SeedSequence = 0, *,
            sigma_deg: float = 0.0, observers: Iterable = (), record_positions_every: int = 0,
            align_step: int = 100, progress=None, path: str = "auto") -> RolloutResult:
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
        progress: optional callable(n) called with the number of steps just done (1 after each
            step on the World path, a chunk of steps on the fast path): a progress bar.
        path: "auto" runs the fused kernel (:func:`pssim.fast.rollout.rollout_loop`) whenever
            :func:`fast_path_refusal` allows it, else the World interface; "world" always the
            World interface; "fast" the fused kernel or a ValueError saying why not. Both
            give the same result (``tests/test_fast_rollout.py``); ``RolloutResult.path`` says
            which ran. The fast path leaves the world as reset (it never steps it).
    """
    if path not in ROLLOUT_PATHS:
        raise ValueError(f"path must be one of {ROLLOUT_PATHS}, got {path!r}")
    if int(record_positions_every) < 0:
        raise ValueError(f"record_positions_every must be >= 0, got {record_positions_every!r}")
    observers = list(observers)
    if path != "world":
        why = fast_path_refusal(world, policy, observers)
        if why is None:
            return _fast_rollout(world, policy, steps, seed, sigma_deg, record_positions_every, align_step, progress)
        if path == "fast":
            raise ValueError(f"no fast path for this rollout: {why}")
    return _world_rollout(world, policy, steps, seed, sigma_deg, observers, record_positions_every, align_step,
                          progress)


def _fast_rollout(world: KinematicWorld, policy, steps: int | None, seed, sigma_deg: float, record_every: int,
                  align_step: int, progress) -> RolloutResult:
    """:func:`rollout` in the fused kernel: the same seeds, random numbers and result record."""
    steps = world.scenario.steps if steps is None else int(steps)
    record_every = int(record_every)
    sc = world.scenario
    init_ss, act_ss, noise_ss = rollout_seeds(seed)
    act_rng = np.random.default_rng(act_ss)
    noise_rng = np.random.default_rng(noise_ss)
    sigma = math.radians(sigma_deg)
    ctrl = PSController(policy) if isinstance(policy, Policy) else policy
    n, k, m = world.n_agents, ctrl.k, ctrl.m
    obs = world.reset(init_ss)  # the start state from the world itself
    P = np.array(obs.positions, dtype=np.float64, order="C")
    Hd = np.array(obs.headings, dtype=np.float64, order="C")
    if P.shape != (n, 2) or Hd.shape != (n, 2) or not 1 <= k < n:
        raise ValueError(f"observation of {n} agents does not fit a policy with k = {k}")
    px, py = np.ascontiguousarray(P[:, 0]), np.ascontiguousarray(P[:, 1])
    hx, hy = np.ascontiguousarray(Hd[:, 0]), np.ascontiguousarray(Hd[:, 1])
    # the world turns by np.cos/np.sin of each agent's turn tab[a]; the same values per action
    cos_a, sin_a = np.cos(ctrl.turns), np.sin(ctrl.turns)
    meas = _Measure(steps, n, sc.arrival_radius)
    scount = np.zeros(9, dtype=np.int64)
    acount = np.zeros(m, dtype=np.int64)
    nbrs = np.zeros((n, k), dtype=np.int64)
    kws = knn_workspace(n, k)
    use_grid = n > GRID_THRESHOLD
    cent = np.zeros(2)
    n_rec = steps // record_every + 1 if record_every > 0 else 0
    rec_p = np.empty((n_rec, n, 2)) if record_every > 0 else np.zeros((1, 1, 2))
    rec_h = np.empty((n_rec, n, 2)) if record_every > 0 else np.zeros((1, 1, 2))
    tx, ty = (float(v) for v in sc.target)
    vx, vy = (float(v) for v in sc.target_velocity)
    chunk = max(1, min(CHUNK_STEPS, steps, (1 << 21) // n))
    no_noise = np.zeros((chunk, 1, 2))
    H = np.ascontiguousarray(ctrl.H, dtype=np.float64)
    Pold = np.empty_like(P)
    if world.perception is not None and world.perception.k != k:
        raise ValueError(f"the world perceives k = {world.perception.k} neighbours, the controller uses k = {k}")
    sn = KernelPerception(None if world.perception is None else world.perception.config, as_seed_sequence(init_ss),
                          n, k).record()
    sw = Swarm(px, py, hx, hy, nbrs, np.zeros(1, dtype=np.int64), scount, acount)
    mo = Motion(cos_a, sin_a, tx, ty, vx, vy, float(sc.dt), float(sc.v * sc.dt), math.cos(ctrl.theta_th_rad),
                float(ctrl.theta_th_rad))
    me = Metrics(P, Hd, Pold, meas.arrival, meas.path, meas.path_at_arrival, meas.arrival_r2, ELONGATION_EPS, cent,
                 meas.pol, meas.elo, meas.cdist, meas.centroid, meas.order, meas.tdist, meas._nn, record_every, rec_p,
                 rec_h)
    t = 0
    while True:
        c = min(chunk, steps - t)
        nz = noise_rng.normal(0.0, sigma, size=(c, n, 2)) if sigma > 0 else no_noise
        U = uniforms(act_rng, (c, n))  # act_rng.random((c, n)), compiled
        rollout_loop(H, sw, mo, me, U, nz, sigma > 0, t, c, use_grid, kws, sn)
        t += c
        if progress is not None and c > 0:
            progress(c)
        if t >= steps:
            break
    res = RolloutResult(
        seed=None if isinstance(seed, np.random.SeedSequence) else int(seed),
        t=np.arange(steps + 1), polarization=meas.pol, elongation=meas.elo, centroid_distance=meas.cdist,
        arrival_step=meas.arrival, path_length=meas.path, state_counts=scount, action_counts=acount,
        align_step=align_step, path_to_arrival=meas.path_at_arrival,
        longitudinal_order=meas.order, centroid=meas.centroid, target_distance_mean=meas.tdist, path="fast",
    )
    if record_every > 0:
        res.positions, res.headings = rec_p, rec_h
        res.position_steps = np.arange(0, steps + 1, record_every)
    return res


def _world_rollout(world: World, policy, steps: int | None, seed, sigma_deg: float, observers: list,
                   record_positions_every: int, align_step: int, progress) -> RolloutResult:
    """:func:`rollout` through the World interface: one Python step per control step."""
    steps = world.scenario.steps if steps is None else int(steps)
    init_ss, act_ss, noise_ss = rollout_seeds(seed)
    act_rng = np.random.default_rng(act_ss)
    noise_rng = np.random.default_rng(noise_ss)
    sigma = math.radians(sigma_deg)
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
            noise = noise_rng.normal(0.0, sigma, size=(n, 2)) if sigma > 0 else None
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
        longitudinal_order=meas.order, centroid=meas.centroid, target_distance_mean=meas.tdist,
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
