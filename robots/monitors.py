"""Safety and fidelity monitors of a PyBullet run, as rollout observers.

Each monitor has ``on_reset(world, obs)``, ``on_step(world, obs, states, actions)`` and
``result() -> dict``, the observer protocol of :func:`pssim.rollout.rollout` (which merges
``result()`` into :attr:`~pssim.rollout.RolloutResult.extra`). They read the world, never
change it, so attaching them leaves the trajectory as it is.

- :class:`TurnMonitor`: wheel-command saturation and planned vs achieved heading change.
- :class:`ContactMonitor`: robot-robot contact onsets per robot-minute, and the relative speed
  of the two bodies at each onset (impact speed).
- :class:`TippedMonitor`: robots whose body z axis leans beyond a tip angle.
- :class:`StuckMonitor`: robots that moved less than a fraction of the commanded distance, and
  the share of robot-periods spent so (stuck time share).
- :class:`DistanceMonitor`: the smallest centre distance between any two robots, every period
  (its distribution over the run), and on a world with ``footprint_hull`` (a PyBullet world)
  the smallest gap between their collision footprints (:func:`footprint_gaps`). Reads
  positions and headings only, so it runs on any world (the twin too: centre distances only).
- :class:`SpeedMonitor`: the mean forward speed over robots and periods (any world).

A :class:`~robots.world.PyBulletWorld` runs :func:`default_monitors` itself (its
``physics_summary()`` reports them); a world built with ``monitors=()`` leaves them to the
caller: ``rollout(world, policy, observers=default_monitors(world))`` gives the same figures.
The blow-up stop (non-finite state, a body thrown away) is not a monitor: it stays in the
world, since a run must end there whether anyone watches or not.

What a monitor reads from the world: ``world.command`` (the last :class:`DriveCommand`, None
before the first ``apply_turns`` after reset), ``world.up_z`` (the z component of each body's
z axis, cos of its tilt), ``world.robot_contacts(max_distance)``, ``world.scenario``,
``world.n_agents``, ``world.footprint_hull`` (optional); impact speeds use the observations' velocities (heading x speed).
"""

from __future__ import annotations

import logging
import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

log = logging.getLogger(__name__)

#: every key of :meth:`PyBulletWorld.physics_summary`, in its order
SUMMARY_KEYS = ("periods", "saturated_fraction", "turn_achieved_over_commanded", "turn_planned_over_commanded",
                "turn_achieved_over_planned", "feasible_turn_achieved_over_commanded", "contact_onsets",
                "contacts_per_robot_minute", "contact_pair_periods", "tipped_robots", "stuck_robots",
                "stuck_robot_periods", "impact_speeds_m_s", "impact_speed_median_m_s", "impact_speed_p95_m_s",
                "stuck_time_share", "min_centre_distance_min_m", "min_centre_distance_p5_m",
                "min_centre_distance_median_m", "min_gap_min_m", "min_gap_p5_m", "min_gap_median_m",
                "mean_speed_m_s")


class DriveCommand(NamedTuple):
    """The wheel command of one control period (what :meth:`PyBulletWorld.apply_turns` sent).

    Attributes:
        turn_rad: (N,) commanded heading changes, radians, + = left.
        planned_turn_rad: (N,) the heading changes the saturated wheel speeds give (ideal kinematics).
        saturated: (N,) bool, the commands beyond the wheel limit.
    """

    turn_rad: np.ndarray
    planned_turn_rad: np.ndarray
    saturated: np.ndarray


def _ratio(a: float, b: float) -> float | None:
    return float(a / b) if b > 0 else None


class Monitor:
    """Base class: counts the control periods it saw (``periods`` in its result)."""

    def __init__(self) -> None:
        self.periods = 0

    def on_reset(self, world, obs) -> None:
        self.periods = 0

    def on_step(self, world, obs, states=None, actions=None) -> None:
        self.periods += 1

    def result(self) -> dict[str, Any]:
        return {"periods": self.periods}


@njit(cache=True)
def _turn_sums(cmd, planned, saturated, h0, h1, sums, comp, counts):
    """Adds one period's turn figures to the run totals: sums += (commanded |turn|, planned turn
    along the command, achieved turn along it, then commanded and achieved over the feasible
    turning commands), counts += (saturated commands, turning commands). The achieved turn of
    robot i is the signed angle from heading h0[i] to h1[i]. Each period's terms are summed in
    turn, and the period sums added to the totals with Neumaier's compensation (``comp``), so
    that a long run keeps its sums to a few ulps."""
    part = np.zeros(5)
    for i in range(cmd.shape[0]):
        c = cmd[i]
        sign = 1.0 if c > 0 else (-1.0 if c < 0 else 0.0)
        achieved = math.atan2(h0[i, 0] * h1[i, 1] - h0[i, 1] * h1[i, 0], h0[i, 0] * h1[i, 0] + h0[i, 1] * h1[i, 1])
        part[0] += abs(c)
        part[1] += planned[i] * sign
        part[2] += achieved * sign
        if saturated[i]:
            counts[0] += 1
        if sign != 0:
            counts[1] += 1
            if not saturated[i]:
                part[3] += abs(c)
                part[4] += achieved * sign
    for k in range(5):
        t = sums[k] + part[k]
        if abs(sums[k]) >= abs(part[k]):
            comp[k] += (sums[k] - t) + part[k]
        else:
            comp[k] += (part[k] - t) + sums[k]
        sums[k] = t


class TurnMonitor(Monitor):
    """Wheel-command saturation and turn fidelity.

    Per period with a command: the share of commands beyond the wheel limit, and the heading
    change commanded, planned (after saturation, ideal kinematics) and achieved (simulated),
    summed over turning commands along the command's sign (a turn the wrong way counts
    negative). Figures: ``saturated_fraction``, ``turn_achieved_over_commanded``,
    ``turn_planned_over_commanded``, ``turn_achieved_over_planned`` and
    ``feasible_turn_achieved_over_commanded`` (commands within the limit only); None when
    there is nothing to divide by. Periods without a command (a step right after reset) are
    not counted.
    """

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        self._h = obs.headings
        self.commands = 0
        self.sums = np.zeros(5)  # commanded, planned, achieved, feasible commanded, feasible achieved (rad)
        self.comp = np.zeros(5)  # their compensation terms: the totals are sums + comp
        self.counts = np.zeros(2, dtype=np.int64)  # saturated, turning

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        cmd = world.command
        if cmd is not None:
            _turn_sums(cmd.turn_rad, cmd.planned_turn_rad, cmd.saturated, self._h, obs.headings, self.sums,
                       self.comp, self.counts)
            self.commands += cmd.turn_rad.shape[0]
        self._h = obs.headings

    def totals(self) -> tuple[float, ...]:
        """(commanded, planned, achieved, feasible commanded, feasible achieved) turn sums, rad."""
        return tuple(float(x) for x in self.sums + self.comp)

    def result(self) -> dict[str, Any]:
        c, p, a, fc, fa = self.totals()
        return {**super().result(),
                "saturated_fraction": _ratio(int(self.counts[0]), self.commands),
                "turn_achieved_over_commanded": _ratio(a, c),
                "turn_planned_over_commanded": _ratio(p, c),
                "turn_achieved_over_planned": _ratio(a, p),
                "feasible_turn_achieved_over_commanded": _ratio(fa, fc)}


def _quantile(values, q: float) -> float | None:
    return float(np.quantile(np.asarray(values, dtype=np.float64), q)) if len(values) else None


class ContactMonitor(Monitor):
    """Robot-robot contacts, sampled at the end of every control period.

    One whole-world ``getContactPoints`` per period (:meth:`PyBulletWorld.robot_contacts`):
    robot pairs with a contact distance <= ``max_distance`` metres touch. A pair touching now
    but not in the previous period is one contact onset. Figures: ``contact_onsets``,
    ``contacts_per_robot_minute`` (2 x onsets / (N x simulated minutes): each contact
    involves two robots) and ``contact_pair_periods`` (pairs touching, summed over periods).

    Impact speed: at each onset, |v_i - v_j| of the two robots' velocities in the plane at the
    end of the previous period (the observation's heading x forward speed, so a sideways slide
    does not count), i.e. the approach speed just before the period in which they met (after
    the onset the contact has already slowed them). Read from the observation, it costs no
    PyBullet call (one getBaseVelocity per robot and period was 0.5-1% of the loop). Figures:
    ``impact_speeds_m_s`` (every onset's, in order), ``impact_speed_median_m_s`` and
    ``impact_speed_p95_m_s`` (None without onsets).
    """

    def __init__(self, max_distance: float = 1.0e-4) -> None:
        super().__init__()
        self.max_distance = float(max_distance)
        self.onsets = self.pair_periods = 0
        self._n, self._dt = 1, 1.0

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        self._n, self._dt = world.n_agents, float(world.scenario.dt)
        self._prev: set = set()
        self.onsets = self.pair_periods = 0
        self.impact_speeds: list[float] = []
        self._vel = obs.velocities

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        pairs = world.robot_contacts(self.max_distance)
        self.pair_periods += len(pairs)
        new = pairs - self._prev
        self.onsets += len(new)
        vel = self._vel
        if new and vel is not None:
            for i, j in sorted(new):
                self.impact_speeds.append(float(np.linalg.norm(vel[i] - vel[j])))
        self._prev = pairs
        self._vel = obs.velocities

    def result(self) -> dict[str, Any]:
        minutes = self.periods * self._dt / 60.0
        return {**super().result(), "contact_onsets": self.onsets,
                "contacts_per_robot_minute": _ratio(2 * self.onsets, self._n * minutes),
                "contact_pair_periods": self.pair_periods,
                "impact_speeds_m_s": list(self.impact_speeds),
                "impact_speed_median_m_s": _quantile(self.impact_speeds, 0.5),
                "impact_speed_p95_m_s": _quantile(self.impact_speeds, 0.95)}


class TippedMonitor(Monitor):
    """Robots whose body z axis leans more than ``tip_angle_deg`` from vertical at the end of
    a period (logged once per robot). Figure: ``tipped_robots`` (how many ever tipped)."""

    def __init__(self, tip_angle_deg: float = 30.0) -> None:
        super().__init__()
        self.cos_tip = math.cos(math.radians(tip_angle_deg))
        self.tipped: set[int] = set()

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        self.tipped = set()

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        tipped = np.flatnonzero(world.up_z < self.cos_tip)
        for i in tipped.tolist():
            if i not in self.tipped:
                log.warning("robot %d tipped over at step %d", i, obs.t)
                self.tipped.add(i)

    def result(self) -> dict[str, Any]:
        return {**super().result(), "tipped_robots": len(self.tipped)}


@njit(cache=True)
def _stuck_check(hist, slot, older, pos, check, thresh, stuck):
    """hist[slot] = pos (a ring buffer of positions); when ``check``, stuck[i] = robot i moved
    less than ``thresh`` since hist[older]; returns how many are stuck."""
    nstuck = 0
    for i in range(pos.shape[0]):
        if check:
            dx = pos[i, 0] - hist[older, i, 0]
            dy = pos[i, 1] - hist[older, i, 1]
            s = math.sqrt(dx * dx + dy * dy) < thresh
            stuck[i] = s
            nstuck += s
        hist[slot, i, 0] = pos[i, 0]
        hist[slot, i, 1] = pos[i, 1]
    return nstuck


class StuckMonitor(Monitor):
    """Robots that moved less than ``fraction`` of the commanded distance v T w over the last
    w = ``window_periods`` periods (judged from period w on). Figures: ``stuck_robots`` (how
    many were ever stuck), ``stuck_robot_periods`` (stuck robots summed over periods) and
    ``stuck_time_share`` (stuck_robot_periods over N x the judged periods: the share of robot
    time spent stuck; None before a whole window)."""

    def __init__(self, window_periods: int = 20, fraction: float = 0.1) -> None:
        super().__init__()
        self.window = int(window_periods)
        self.fraction = float(fraction)
        self.stuck = np.zeros(0, dtype=bool)
        self.robot_periods = 0
        self.judged = 0

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        w, n = self.window, world.n_agents
        self._hist = np.repeat(np.ascontiguousarray(obs.positions, dtype=np.float64)[None], w + 1, axis=0)
        self._thresh = self.fraction * float(world.scenario.v) * float(world.scenario.dt) * w
        self._now = np.zeros(n, dtype=bool)
        self.stuck = np.zeros(n, dtype=bool)  # ever stuck
        self.robot_periods = 0
        self.judged = 0  # periods judged (t >= w)

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        w, t = self.window, obs.t
        # slot t % (w + 1) gets now; slot (t + 1) % (w + 1) holds step t - w
        k = _stuck_check(self._hist, t % (w + 1), (t + 1) % (w + 1), obs.positions, t >= w, self._thresh, self._now)
        if t >= w:
            self.judged += 1
        if k:
            self.robot_periods += k
            self.stuck |= self._now

    def result(self) -> dict[str, Any]:
        n = int(self.stuck.shape[0])
        return {**super().result(), "stuck_robots": int(self.stuck.sum()), "stuck_robot_periods": self.robot_periods,
                "stuck_time_share": _ratio(self.robot_periods, n * self.judged)}


@njit(cache=True)
def _min_pair_distance(pos):
    """The smallest distance between two rows of pos (N, 2); inf for N < 2."""
    best = np.inf
    n = pos.shape[0]
    for i in range(n):
        xi, yi = pos[i, 0], pos[i, 1]
        for j in range(i + 1, n):
            dx = pos[j, 0] - xi
            dy = pos[j, 1] - yi
            d = dx * dx + dy * dy
            if d < best:
                best = d
    return math.sqrt(best)


@njit(cache=True)
def _polygon_gap(a, b):
    """The signed gap between two convex polygons ((K, 2) counter-clockwise vertices): their
    distance when apart, minus the penetration depth (the smallest overlap of their projections
    over both polygons' edge normals: the separating-axis test) when they overlap."""
    depth = np.inf
    for poly in (a, b):
        k = poly.shape[0]
        for e in range(k):
            ex = poly[(e + 1) % k, 0] - poly[e, 0]
            ey = poly[(e + 1) % k, 1] - poly[e, 1]
            ln = math.sqrt(ex * ex + ey * ey)
            if ln == 0.0:
                continue
            nx, ny = ey / ln, -ex / ln  # outward for counter-clockwise vertices
            lo_a = hi_a = a[0, 0] * nx + a[0, 1] * ny
            for v in range(1, a.shape[0]):
                p = a[v, 0] * nx + a[v, 1] * ny
                lo_a, hi_a = min(lo_a, p), max(hi_a, p)
            lo_b = hi_b = b[0, 0] * nx + b[0, 1] * ny
            for v in range(1, b.shape[0]):
                p = b[v, 0] * nx + b[v, 1] * ny
                lo_b, hi_b = min(lo_b, p), max(hi_b, p)
            depth = min(depth, min(hi_a, hi_b) - max(lo_a, lo_b))
    if depth > 0.0:
        return -depth
    best = np.inf  # apart: the smallest distance from a vertex of one to an edge of the other
    for p, q in ((a, b), (b, a)):
        k = q.shape[0]
        for e in range(k):
            qx, qy = q[e, 0], q[e, 1]
            ex, ey = q[(e + 1) % k, 0] - qx, q[(e + 1) % k, 1] - qy
            ee = ex * ex + ey * ey
            for v in range(p.shape[0]):
                dx, dy = p[v, 0] - qx, p[v, 1] - qy
                t = 0.0 if ee == 0.0 else min(1.0, max(0.0, (dx * ex + dy * ey) / ee))
                rx, ry = dx - t * ex, dy - t * ey
                best = min(best, rx * rx + ry * ry)
    return math.sqrt(best)


def footprint_gaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m,) signed gaps, metres, between m pairs of convex polygons ``a[i]`` and ``b[i]`` ((m, K,
    2) counter-clockwise vertices): the distance between them when apart, minus the penetration
    depth when they overlap; 0 when they touch (:func:`_polygon_gap`)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return np.array([_polygon_gap(np.ascontiguousarray(a[i]), np.ascontiguousarray(b[i])) for i in range(len(a))])


@njit(cache=True)
def _min_footprint_gap(pos, head, hull, reach):
    """The smallest signed gap between two robots' footprints: ``hull`` ((K, 2), counter-clockwise,
    robot frame) turned by each unit heading and moved to each position ((N, 2) each). Broad phase:
    the pair nearest by centre bounds the answer, and only pairs whose centres are closer than
    that bound plus ``2 reach`` (the hull's largest distance from the reference point, twice)
    are measured."""
    n, k = pos.shape[0], hull.shape[0]
    world = np.empty((n, k, 2))
    for i in range(n):
        c, s = head[i, 0], head[i, 1]
        for v in range(k):
            world[i, v, 0] = pos[i, 0] + c * hull[v, 0] - s * hull[v, 1]
            world[i, v, 1] = pos[i, 1] + s * hull[v, 0] + c * hull[v, 1]
    d2min, bi, bj = np.inf, 0, 1
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
            d2 = dx * dx + dy * dy
            if d2 < d2min:
                d2min, bi, bj = d2, i, j
    best = _polygon_gap(world[bi], world[bj])
    for i in range(n):
        for j in range(i + 1, n):
            lim = best + 2.0 * reach  # a pair's gap is at least its centre distance - 2 reach
            if lim <= 0.0:
                continue
            dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
            if dx * dx + dy * dy < lim * lim:
                best = min(best, _polygon_gap(world[i], world[j]))
    return best


class DistanceMonitor(Monitor):
    """How close the robots come, at the end of every period.

    - Centre distance: the smallest distance between two robots' reference points (on a
      PyBullet world the axle midpoint, ``spec.axle_midpoint_m``; the twin's agent positions):
      ``min_centre_distance_min_m``, ``min_centre_distance_p5_m`` (5th percentile),
      ``min_centre_distance_median_m``; :attr:`per_period` keeps the series.
    - Footprint gap, on a world with ``footprint_hull`` ((K, 2) vertices, counter-clockwise,
      in the robot's frame about its reference point: the convex hull of its collision shapes
      in the ground plane, ``spec.footprint_hull_m``): the smallest gap between two robots'
      hulls, each placed at its pose (:func:`_min_footprint_gap`; negative = overlapping):
      ``min_gap_min_m``, ``min_gap_p5_m``, ``min_gap_median_m``; :attr:`gap_per_period`.
      Broad phase first: the pair nearest by centre gives an upper bound, and only pairs whose
      centres are within it plus the hull's diameter are measured exactly.

    Runs on any world (positions and headings only): the twin's point agents may come closer
    than a body diameter (no hull, no gap), robots may not without pressing into each other."""

    def __init__(self) -> None:
        super().__init__()
        self.per_period: list[float] = []
        self.gap_per_period: list[float] = []
        self._hull: np.ndarray | None = None
        self._reach = 0.0

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        self.per_period, self.gap_per_period = [], []
        hull = getattr(world, "footprint_hull", None)
        self._hull = None if hull is None or len(hull) < 3 else np.ascontiguousarray(hull, dtype=np.float64)
        self._reach = 0.0 if self._hull is None else float(np.hypot(self._hull[:, 0], self._hull[:, 1]).max())

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        if obs.positions.shape[0] >= 2:
            pos = np.ascontiguousarray(obs.positions, dtype=np.float64)
            self.per_period.append(float(_min_pair_distance(pos)))
            if self._hull is not None:
                head = np.ascontiguousarray(obs.headings, dtype=np.float64)
                self.gap_per_period.append(float(_min_footprint_gap(pos, head, self._hull, self._reach)))

    def result(self) -> dict[str, Any]:
        d, g = self.per_period, self.gap_per_period
        return {**super().result(), "min_centre_distance_min_m": float(min(d)) if d else None,
                "min_centre_distance_p5_m": _quantile(d, 0.05), "min_centre_distance_median_m": _quantile(d, 0.5),
                "min_gap_min_m": float(min(g)) if g else None, "min_gap_p5_m": _quantile(g, 0.05),
                "min_gap_median_m": _quantile(g, 0.5)}


class SpeedMonitor(Monitor):
    """The mean forward speed (``obs.speeds``: the base velocity along the heading), over
    robots and periods: ``mean_speed_m_s``. Any world (the twin's agents move at v)."""

    def __init__(self) -> None:
        super().__init__()
        self._sum, self._count = 0.0, 0

    def on_reset(self, world, obs) -> None:
        super().on_reset(world, obs)
        self._sum = 0.0
        self._count = 0

    def on_step(self, world, obs, states=None, actions=None) -> None:
        super().on_step(world, obs)
        sp = np.asarray(obs.speeds, dtype=np.float64)
        self._sum += math.fsum(sp.tolist())
        self._count += sp.shape[0]

    def result(self) -> dict[str, Any]:
        return {**super().result(), "mean_speed_m_s": _ratio(self._sum, self._count)}


def default_monitors(physics) -> list[Monitor]:
    """The monitors of ``physics_summary()``: turn, contacts (if ``count_contacts``), tipped, stuck,
    centre distance and speed.

    Args:
        physics: a :class:`~robots.physics.PhysicsConfig`, or a world with a ``physics`` one
            (its thresholds: contact_distance, tip_angle_deg, stuck_window_periods, stuck_fraction).
    """
    ph = getattr(physics, "physics", physics)
    mons: list[Monitor] = [TurnMonitor()]
    if ph.count_contacts:
        mons.append(ContactMonitor(ph.contact_distance))
    mons += [TippedMonitor(ph.tip_angle_deg), StuckMonitor(ph.stuck_window_periods, ph.stuck_fraction),
             DistanceMonitor(), SpeedMonitor()]
    return mons


def summarize(monitors, periods: int) -> dict[str, Any]:
    """Every key of :data:`SUMMARY_KEYS` (None where no monitor measured it), then the monitors' figures."""
    out: dict[str, Any] = dict.fromkeys(SUMMARY_KEYS)
    out["periods"] = periods
    for m in monitors:
        out.update(m.result())
    return out
