"""``[safety]``: proximity sensors and the avoidance layer between the policy's turn and the
wheels (docs/physics.md, section 19; :mod:`pssim.safety` is the law, the same in both worlds).

Lengths are metres (the robot's world); the defaults ask for the robot's own sensor preset
(``sensors = "auto"``: the e-puck's eight infrared sensors on the e-puck, a ring derived from
the footprint on any other robot) and leave the layer off (``enabled = false``), which is the
point-agent training world. ``pssim validate`` through :mod:`evaluation.safety` turns it on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import Section, check, is_number

#: sensor presets: "auto" (the robot's own), "epuck" (its 8 IR sensors), "ring" (``count`` evenly spaced)
SENSOR_PRESETS = ("auto", "epuck", "ring")


@dataclass(frozen=True)
class SafetyConfig(Section):
    """Proximity sensing and the avoidance layer.

    Attributes:
        enabled: run the avoidance layer (it reads the sensors every ``period_steps``).
        sensors: "auto", "epuck" or "ring" (see :data:`SENSOR_PRESETS`).
        angles_deg: sensor directions from the heading, degrees, + = left; given, they replace
            the preset's.
        count: sensors of a "ring" (evenly spaced, none straight ahead: two flank the nose).
        range_m: the longest reading, from the body's edge (0: the preset's).
        noise_m: standard deviation of the Gaussian error on a reading that sees something.
        period_steps: the sensors are read every this many control periods (held between).
        act_distance_m: the layer acts when a front or side reading is below this (0: the
            preset's, 0.7 x range).
        stop_distance_m: at or below this front reading the robot's forward speed is 0
            (0: the preset's, 0.2 x range).
        avoid_turn_deg_s: the turn rate away from what it sees, degrees per second (before
            the wheel limit, which always wins).
    """

    enabled: bool = False
    sensors: str = "auto"
    angles_deg: tuple = ()
    count: int = 8
    range_m: float = 0.0
    noise_m: float = 0.002
    period_steps: int = 1
    act_distance_m: float = 0.0
    stop_distance_m: float = 0.0
    avoid_turn_deg_s: float = 90.0

    def __post_init__(self) -> None:
        check(isinstance(self.enabled, bool), f"safety.enabled must be true or false, got {self.enabled!r}")
        check(self.sensors in SENSOR_PRESETS,
              f"safety.sensors must be one of {', '.join(SENSOR_PRESETS)}, got {self.sensors!r}")
        angles = tuple(self.angles_deg)
        check(all(is_number(a) for a in angles),
              f"safety.angles_deg must be a list of finite numbers (degrees), got {list(angles)!r}")
        check(len(angles) <= 32, f"safety.angles_deg: at most 32 sensors, got {len(angles)}")
        object.__setattr__(self, "angles_deg", tuple(float(a) for a in angles))
        check(isinstance(self.count, int) and not isinstance(self.count, bool) and 1 <= self.count <= 32,
              f"safety.count must be an integer in [1, 32], got {self.count!r}")
        check(isinstance(self.period_steps, int) and not isinstance(self.period_steps, bool)
              and 1 <= self.period_steps <= 100,
              f"safety.period_steps must be an integer in [1, 100], got {self.period_steps!r}")
        for name in ("range_m", "noise_m", "act_distance_m", "stop_distance_m", "avoid_turn_deg_s"):
            val = getattr(self, name)
            check(is_number(val) and val >= 0,
                  f"safety.{name} must be a finite number >= 0, got {val!r}")
            object.__setattr__(self, name, float(val))
        check(self.range_m <= 2.0, f"safety.range_m must be at most 2 m, got {self.range_m!r}")
        if self.range_m > 0 and self.act_distance_m > 0:
            check(self.act_distance_m <= self.range_m,
                  f"safety.act_distance_m = {self.act_distance_m:g} is beyond the sensors' range_m = {self.range_m:g}")
        if self.act_distance_m > 0 and self.stop_distance_m > 0:
            check(self.stop_distance_m < self.act_distance_m,
                  f"safety.stop_distance_m = {self.stop_distance_m:g} must be below act_distance_m = "
                  f"{self.act_distance_m:g}")

    def check_scenario(self, scenario) -> None:  # the same hook as the other optional sections
        return None
