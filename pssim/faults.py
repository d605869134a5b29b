"""Actuation, body variation and faults, shared by both worlds (docs/physics.md, section 17).

:class:`Actuation` (:class:`~pssim.config.ActuationConfig`) and :class:`Faults`
(:class:`~pssim.config.FaultConfig`) hold what is drawn for one run and say, per control
period, what each robot's wheels do. Both worlds (:class:`pssim.kinematic.KinematicWorld`,
``robots.world.PyBulletWorld``) build them from the same config and the same reset seed, so the
twin and the robots get the same draws: the same robots fail, the same wheels are biased, the
same gain noise per period.

Random numbers: every quantity has its own stream, derived from the world's reset seed (the
first of :func:`pssim.episode.rollout_seeds`) by extending its spawn key with
(:data:`ACTUATION_SPAWN_KEY`, j) or (:data:`FAULT_SPAWN_KEY`, j); the start, action, noise and
perception streams are untouched, and changing one level (say the gain noise) leaves every
other draw where it was (common random numbers across a sweep). Streams, j:

- actuation: 0 wheel radius bias (N, 2) uniform in +-1, once; 1 mass factors (N,) uniform in
  +-1, once; 2 friction factors (N,) uniform in +-1, once; 3 wheel gain noise (N, 2) standard
  normal, every period. Each is drawn only when its level is above 0; the once-per-run draws
  happen in both worlds (the point world has no use for mass and friction, but draws the same).
- faults: 0 stopping robots, 1 one-way turners, 2 pushed robots: each ``rng.permutation(N)``,
  the first ``floor(share x N + 1/2)`` of it (sorted), when the share is above 0.

The point-agent rule (:func:`point_motion`): the commanded turn dtheta over T at speed v is the
pair of wheel ground speeds of the robot's track b, ``u_l = v - (dtheta / T) b / 2`` and
``u_r = v + (dtheta / T) b / 2``; each is multiplied by its gain (1 + noise) x (1 + radius
bias) x the speed-drop factor, and the agent turns by ``(u_r - u_l) T / b`` and moves
``(u_l + u_r) T / 2`` (the ideal wheel model of :mod:`robots.drive`, without the wheel limit:
the twin never saturates). The track must be given for gain noise and radius bias; the speed
drop needs none.
"""

from __future__ import annotations

import math

import numpy as np

from .config import ActuationConfig, FaultConfig, ScenarioConfig

#: spawn-key elements of the actuation and fault streams (see the module docstring)
ACTUATION_SPAWN_KEY = 0x4143_5455  # "ACTU"
FAULT_SPAWN_KEY = 0x4641_554C  # "FAUL"
#: the point world's push: the sliding distance of a body on wheels of this friction coefficient
POINT_PUSH_FRICTION = 1.0
GRAVITY_M_S2 = 9.81


def stream(seed: np.random.SeedSequence, key: int, j: int) -> np.random.Generator:
    """The generator of stream ``j`` under ``key`` from a world's reset seed."""
    ss = np.random.SeedSequence(entropy=seed.entropy, spawn_key=tuple(seed.spawn_key) + (key, j),
                                pool_size=seed.pool_size)
    return np.random.default_rng(ss)


def fault_count(share: float, n: int) -> int:
    """How many of n robots a share selects (rounded half up)."""
    return int(math.floor(share * n + 0.5))


class Actuation:
    """The actuation draws of one run and the per-period wheel factors.

    Attributes (after :meth:`reset`):
        radius_factor: (N, 2) each robot's (left, right) wheel radius over the nominal one.
        mass_factor: (N,) each robot's mass scale (ones when not randomised).
        friction_factor: (N,) each robot's wheel-friction scale.
    """

    def __init__(self, config: ActuationConfig, scenario: ScenarioConfig):
        if not isinstance(config, ActuationConfig):
            raise TypeError(f"actuation must be an ActuationConfig, got {type(config).__name__}")
        config.check_scenario(scenario)
        self.config = config
        self.n = scenario.N
        self.dt = float(scenario.dt)
        self.drop_s = config.speed_drop_duration_s or scenario.steps * scenario.dt
        self._gain_rng: np.random.Generator | None = None
        ones = np.ones(self.n)
        self.radius_factor = np.ones((self.n, 2))
        self.mass_factor, self.friction_factor = ones, ones.copy()

    @property
    def wheel_noise(self) -> bool:
        """True when the wheels carry gain noise or a radius bias (the part that needs a track)."""
        return self.config.wheel_gain_noise_pct > 0 or self.config.wheel_radius_bias_pct > 0

    def reset(self, seed: np.random.SeedSequence) -> None:
        c, n = self.config, self.n
        self.radius_factor = (1.0 + c.wheel_radius_bias_pct / 100.0 * stream(seed, ACTUATION_SPAWN_KEY, 0).uniform(
            -1.0, 1.0, (n, 2))) if c.wheel_radius_bias_pct > 0 else np.ones((n, 2))
        self.mass_factor = (1.0 + c.mass_spread_pct / 100.0 * stream(seed, ACTUATION_SPAWN_KEY, 1).uniform(-1.0, 1.0, n)
                            ) if c.mass_spread_pct > 0 else np.ones(n)
        self.friction_factor = (1.0 + c.wheel_friction_spread_pct / 100.0 * stream(
            seed, ACTUATION_SPAWN_KEY, 2).uniform(-1.0, 1.0, n)) if c.wheel_friction_spread_pct > 0 else np.ones(n)
        self._gain_rng = stream(seed, ACTUATION_SPAWN_KEY, 3) if c.wheel_gain_noise_pct > 0 else None
        self._gain_t, self._gain = -1, np.ones((n, 2))

    def speed_factor(self, t: int) -> float:
        """The battery factor in the period starting at step t: 1 falling linearly to
        ``final_speed_frac`` over ``speed_drop_duration_s`` (the run when 0), then flat."""
        f = self.config.final_speed_frac
        if f == 1.0:
            return 1.0
        return 1.0 - (1.0 - f) * min(1.0, t * self.dt / self.drop_s)

    def gain_noise(self, t: int) -> np.ndarray:
        """(N, 2) the (left, right) gain factors 1 + noise of the period starting at step t,
        floored at 0 (ones without noise). Periods are drawn in order, one (N, 2) draw each; asking
        again for the same period gives the same gains (PyBullet's reset sends a first command)."""
        if self._gain_rng is None:
            return np.ones((self.n, 2))
        if self._gain_t != t:
            g = 1.0 + self.config.wheel_gain_noise_pct / 100.0 * self._gain_rng.standard_normal((self.n, 2))
            self._gain, self._gain_t = np.maximum(g, 0.0), t
        return self._gain


class Faults:
    """Which robots fail in one run, and what that does to their commands.

    Attributes (after :meth:`reset`):
        stopped, one_way, pushed: sorted index arrays of the robots with each fault.
        stop_step, push_step: the control steps of the stop and of the push.
    """

    def __init__(self, config: FaultConfig, scenario: ScenarioConfig):
        if not isinstance(config, FaultConfig):
            raise TypeError(f"faults must be a FaultConfig, got {type(config).__name__}")
        config.check_scenario(scenario)
        self.config = config
        self.n = scenario.N
        self.stop_step = int(round(config.stop_time_s / scenario.dt))
        self.push_step = int(round(config.push_time_s / scenario.dt))
        self.sign = 1.0 if config.one_way_direction == "left" else -1.0
        empty = np.zeros(0, dtype=np.int64)
        self.stopped, self.one_way, self.pushed = empty, empty, empty
        self._stop_mask = np.zeros(self.n, dtype=bool)
        self._one_way_mask = np.zeros(self.n, dtype=bool)

    def _select(self, seed, kind: str, j: int) -> np.ndarray:
        c = self.config
        if not c.active(kind):
            return np.zeros(0, dtype=np.int64)
        listed = getattr(c, f"{kind}_robots")
        if listed:
            return np.array(listed, dtype=np.int64)
        k = fault_count(getattr(c, f"{kind}_share"), self.n)
        return np.sort(stream(seed, FAULT_SPAWN_KEY, j).permutation(self.n)[:k]).astype(np.int64)

    def reset(self, seed: np.random.SeedSequence) -> None:
        self.stopped = self._select(seed, "stop", 0)
        self.one_way = self._select(seed, "one_way", 1)
        self.pushed = self._select(seed, "push", 2)
        self._stop_mask = np.zeros(self.n, dtype=bool)
        self._stop_mask[self.stopped] = True
        self._one_way_mask = np.zeros(self.n, dtype=bool)
        self._one_way_mask[self.one_way] = True

    def stopped_mask(self, t: int) -> np.ndarray:
        """(N,) True for the robots stopped in the period starting at step t."""
        return self._stop_mask if t >= self.stop_step else np.zeros(self.n, dtype=bool)

    def turns(self, turns: np.ndarray, t: int) -> np.ndarray:
        """The turns the robots execute in the period starting at step t: a one-way turner's
        turn the forbidden way becomes 0 (straight); a stopped robot's is 0."""
        out = np.array(turns, dtype=np.float64)
        if self.one_way.size:
            bad = self._one_way_mask & (self.sign * out < 0)
            out[bad] = 0.0
        out[self.stopped_mask(t)] = 0.0
        return out

    def push_now(self, t: int) -> np.ndarray:
        """The robots pushed in the period starting at step t (empty in every other period)."""
        return self.pushed if t == self.push_step else np.zeros(0, dtype=np.int64)

    def push_directions(self, headings: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """(len(idx), 2) unit push directions: each robot's heading turned by ``push_direction_deg``."""
        a = math.radians(self.config.push_direction_deg)
        c, s = math.cos(a), math.sin(a)
        h = headings[idx]
        return np.column_stack([c * h[:, 0] - s * h[:, 1], s * h[:, 0] + c * h[:, 1]])

    def point_push_distance(self) -> float:
        """The point world's push displacement: the Coulomb sliding distance ``dv^2 / (2 mu g)``
        of a body given the velocity change ``push_speed_m_s`` on wheels of friction
        :data:`POINT_PUSH_FRICTION` (docs/physics.md, section 17, compares it with PyBullet)."""
        dv = self.config.push_speed_m_s
        return dv * dv / (2.0 * POINT_PUSH_FRICTION * GRAVITY_M_S2)


def make_actuation(config: ActuationConfig | None, scenario: ScenarioConfig) -> Actuation | None:
    """An :class:`Actuation`, or None for the nominal one (nothing to apply)."""
    if config is None or config.nominal:
        return None
    return Actuation(config, scenario)


def make_faults(config: FaultConfig | None, scenario: ScenarioConfig) -> Faults | None:
    """A :class:`Faults`, or None when no robot fails."""
    if config is None or config.empty:
        return None
    return Faults(config, scenario)


def point_motion(v: float, turns: np.ndarray, dt: float, track_m: float | None, gains: np.ndarray | None,
                 speed_factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(turns, step lengths) of the point-agent rule (module docstring): the commanded turns at
    speed v through the ideal wheel model of a robot of track ``track_m`` with per-wheel
    ``gains`` (N, 2) (None: ones) and the battery factor."""
    turns = np.asarray(turns, dtype=np.float64)
    if gains is None:
        return turns * speed_factor, np.full(turns.shape[0], v * dt * speed_factor)
    if not (track_m and track_m > 0):
        raise ValueError("actuation gain noise and radius bias need the robot's track (track_m > 0)")
    half = 0.5 * turns / dt * track_m
    ul = (v - half) * gains[:, 0] * speed_factor
    ur = (v + half) * gains[:, 1] * speed_factor
    return (ur - ul) * dt / track_m, 0.5 * (ul + ur) * dt


__all__ = ["ACTUATION_SPAWN_KEY", "FAULT_SPAWN_KEY", "POINT_PUSH_FRICTION", "Actuation", "Faults", "fault_count",
           "make_actuation", "make_faults", "point_motion", "stream"]
