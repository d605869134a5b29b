"""``[actuation]`` and ``[faults]``: wheels, torque and robot faults (docs/physics.md section 17)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

from .base import Section, check, finite, indices

if TYPE_CHECKING:  # annotations only
    from .task import ScenarioConfig


@dataclass(frozen=True)
class ActuationConfig(Section):
    """Actuation and body variation (``[actuation]``; docs/physics.md, section 17).

    Random numbers come from their own streams, derived from the world's reset seed
    (:mod:`pssim.faults`); the defaults change nothing, and then nothing of this runs.
    Percentages are of the nominal value.

    Attributes:
        wheel_gain_noise_pct: standard deviation, in percent, of a multiplicative Gaussian gain
            on each wheel's speed, drawn per wheel and control period, in [0, 50] (a gain
            below 0 is taken as 0).
        wheel_radius_bias_pct: each robot's wheels (left and right apart) are larger or smaller
            than the controller believes by a fixed fraction drawn once per robot, uniform in
            +-this many percent, in [0, 20].
        motor_force_frac: multiplies the wheel motor torque limit (``physics.motor_force``, or
            the URDF's effort), in (0, 10] (PyBullet only).
        final_speed_frac: battery-like drop: the wheel speeds fall linearly to this fraction
            of the commanded ones, in (0, 1].
        speed_drop_duration_s: the time the drop takes, s (>= 0; 0 = the run,
            ``scenario.steps x dt``); the speeds stay at the final fraction after it.
        mass_spread_pct: each robot's link masses (and inertias) are scaled by one factor drawn
            per robot, uniform in 1 +- this many percent, in [0, 90] (PyBullet only).
        wheel_friction_spread_pct: each robot's wheel lateral friction is ``physics.wheel_friction``
            times one factor drawn per robot, uniform in 1 +- this many percent, in [0, 90]
            (PyBullet only).
    """

    wheel_gain_noise_pct: float = 0.0
    wheel_radius_bias_pct: float = 0.0
    motor_force_frac: float = 1.0
    final_speed_frac: float = 1.0
    speed_drop_duration_s: float = 0.0
    mass_spread_pct: float = 0.0
    wheel_friction_spread_pct: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, finite(getattr(self, f.name), f"actuation.{f.name}"))
        for name, lo, hi in (("wheel_gain_noise_pct", 0.0, 50.0), ("wheel_radius_bias_pct", 0.0, 20.0),
                             ("mass_spread_pct", 0.0, 90.0), ("wheel_friction_spread_pct", 0.0, 90.0)):
            val = getattr(self, name)
            check(lo <= val <= hi, f"actuation.{name} must be in [{lo:g}, {hi:g}] percent, got {val!r}")
        check(0.0 < self.motor_force_frac <= 10.0,
               f"actuation.motor_force_frac must be in (0, 10], got {self.motor_force_frac!r}")
        check(0.0 < self.final_speed_frac <= 1.0,
               f"actuation.final_speed_frac must be in (0, 1], got {self.final_speed_frac!r}")
        check(self.speed_drop_duration_s >= 0.0,
               f"actuation.speed_drop_duration_s must be >= 0 s, got {self.speed_drop_duration_s!r}")

    @property
    def nominal(self) -> bool:
        """True for the defaults: nothing to apply."""
        return self == ActuationConfig()

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario (none needed today; kept for symmetry)."""




FAULT_KINDS = ("stop", "one_way", "push")
ONE_WAY_DIRECTIONS = ("left", "right")


@dataclass(frozen=True)
class FaultConfig(Section):
    """Faults (``[faults]``; docs/physics.md, section 17): robots that stop, turn one way only,
    or are pushed.

    For each kind, the robots are either listed (``*_robots``, agent indices) or drawn, a
    share of N (rounded half up), from the kind's own random stream (:mod:`pssim.faults`);
    not both. A robot may have several faults.

    Attributes:
        stop_share, stop_robots: robots that stop at ``stop_time_s`` and stay stopped (zero
            wheel speed: obstacles that neighbours still perceive). Share in [0, 1].
        stop_time_s: s since reset (>= 0), rounded to the nearest control step.
        one_way_share, one_way_robots: robots that turn only towards ``one_way_direction``:
            a turn command the other way becomes straight.
        one_way_direction: "left" (only positive turns kept) or "right".
        push_share, push_robots: robots pushed once, at ``push_time_s``.
        push_time_s: s since reset (>= 0), rounded to the nearest control step.
        push_speed_m_s: the push's size: the velocity change it gives a free body, m/s, in
            [0, 10] (PyBullet: an impulse of the robot's mass times this, for one physics step).
        push_direction_deg: the push's direction relative to the robot's heading, degrees
            (0 = forward, 90 = to its left), in [-180, 180].
    """

    stop_share: float = 0.0
    stop_robots: tuple = ()
    stop_time_s: float = 0.0
    one_way_share: float = 0.0
    one_way_robots: tuple = ()
    one_way_direction: str = "left"
    push_share: float = 0.0
    push_robots: tuple = ()
    push_time_s: float = 0.0
    push_speed_m_s: float = 0.0
    push_direction_deg: float = 90.0

    def __post_init__(self) -> None:
        for name in ("stop_share", "stop_time_s", "one_way_share", "push_share", "push_time_s", "push_speed_m_s",
                     "push_direction_deg"):
            object.__setattr__(self, name, finite(getattr(self, name), f"faults.{name}"))
        for kind in FAULT_KINDS:
            share = getattr(self, f"{kind}_share")
            check(0.0 <= share <= 1.0, f"faults.{kind}_share must be in [0, 1], got {share!r}")
            robots = indices(getattr(self, f"{kind}_robots"), f"{kind}_robots")
            object.__setattr__(self, f"{kind}_robots", robots)
            check(not (share > 0 and robots),
                   f"faults.{kind}_share and faults.{kind}_robots: give a share or a list of robots, not both")
        for name in ("stop_time_s", "push_time_s"):
            check(getattr(self, name) >= 0.0, f"faults.{name} must be >= 0 s, got {getattr(self, name)!r}")
        check(self.one_way_direction in ONE_WAY_DIRECTIONS,
               f"faults.one_way_direction must be one of {', '.join(ONE_WAY_DIRECTIONS)}, got {self.one_way_direction!r}")
        check(0.0 <= self.push_speed_m_s <= 10.0,
               f"faults.push_speed_m_s must be in [0, 10] m/s, got {self.push_speed_m_s!r}")
        check(-180.0 <= self.push_direction_deg <= 180.0,
               f"faults.push_direction_deg must be in [-180, 180] degrees, got {self.push_direction_deg!r}")

    def active(self, kind: str) -> bool:
        """True when this kind of fault selects any robot (and, for pushes, has a size)."""
        sel = getattr(self, f"{kind}_share") > 0 or bool(getattr(self, f"{kind}_robots"))
        return sel and (kind != "push" or self.push_speed_m_s > 0)

    @property
    def empty(self) -> bool:
        """No fault at all: nothing to apply."""
        return not any(self.active(kind) for kind in FAULT_KINDS)

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario: listed robots exist (ConfigError, one line naming the field)."""
        for kind in FAULT_KINDS:
            robots = getattr(self, f"{kind}_robots")
            check(not robots or robots[-1] < scenario.N,
                   f"faults.{kind}_robots: robot {robots[-1] if robots else 0} does not exist "
                   f"(scenario.N = {scenario.N}: indices 0..{scenario.N - 1})")
