"""``[perception]``: sensing models (docs/model.md section 16.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .base import Section, check, is_number

if TYPE_CHECKING:  # annotations only
    from .task import ScenarioConfig


@dataclass(frozen=True)
class PerceptionConfig(Section):
    """How an agent senses its neighbours and the target (docs/model.md, section 16).

    Both worlds apply it to their observation through :mod:`pssim.perception`, so the twin and
    the robots perceive alike. Lengths are in the scenario's length unit (metres for robots).

    Attributes:
        model: "global" (the paper's k nearest neighbours, exact) or "range_bearing" (an
            e-puck range-and-bearing board: only neighbours within ``range_m``).
        range_m: the board's range (range_bearing only; > 0 there).
        bearing_noise_deg: standard deviation of the Gaussian error on each received
            neighbour's bearing, degrees; it turns that neighbour's perceived heading by the
            same angle (range_bearing only).
        packet_loss: probability that a neighbour's packet is lost, per neighbour and step,
            in [0, 1] (range_bearing only).
        latency_steps: the controller acts on the percept of this many control periods ago.
        target_bearing_noise_deg: standard deviation of the Gaussian error on the perceived
            target direction, degrees.
    """

    model: str = "global"
    range_m: float = 0.0
    bearing_noise_deg: float = 0.0
    packet_loss: float = 0.0
    latency_steps: int = 0
    target_bearing_noise_deg: float = 0.0

    def __post_init__(self) -> None:
        check(self.model in PERCEPTION_MODELS,
               f"perception.model must be one of {', '.join(PERCEPTION_MODELS)}, got {self.model!r}")
        for name in ("range_m", "bearing_noise_deg", "packet_loss", "target_bearing_noise_deg"):
            val = getattr(self, name)
            check(is_number(val),
                   f"perception.{name} must be a finite number, got {val!r}")
            object.__setattr__(self, name, float(val))
        check(self.range_m >= 0, f"perception.range_m must be > 0, got {self.range_m!r}")
        check(0.0 <= self.bearing_noise_deg <= 180.0,
               f"perception.bearing_noise_deg must be in [0, 180] degrees, got {self.bearing_noise_deg!r}")
        check(0.0 <= self.target_bearing_noise_deg <= 180.0,
               f"perception.target_bearing_noise_deg must be in [0, 180] degrees, got {self.target_bearing_noise_deg!r}")
        check(0.0 <= self.packet_loss <= 1.0, f"perception.packet_loss must be in [0, 1], got {self.packet_loss!r}")
        check(isinstance(self.latency_steps, int) and not isinstance(self.latency_steps, bool)
               and 0 <= self.latency_steps <= MAX_LATENCY_STEPS,
               f"perception.latency_steps must be an integer in [0, {MAX_LATENCY_STEPS}], got {self.latency_steps!r}")
        if self.model == "range_bearing":
            check(self.range_m > 0, f"perception.range_m must be > 0 for the range_bearing model, got {self.range_m!r}")
        else:
            for name in ("range_m", "bearing_noise_deg", "packet_loss"):
                check(getattr(self, name) == 0.0,
                       f"perception.{name} applies to the range_bearing model only (model = {self.model!r})")

    @property
    def exact(self) -> bool:
        """True for the paper's perception (global, no latency, no target noise): nothing to apply."""
        return self.model == "global" and self.latency_steps == 0 and self.target_bearing_noise_deg == 0.0

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario (ConfigError, one line naming the field)."""
        if self.model == "range_bearing" and scenario.min_separation > 0:
            check(self.range_m >= scenario.min_separation,
                   f"perception.range_m = {self.range_m:g} is shorter than the start spacing "
                   f"scenario.min_separation = {scenario.min_separation:g}: nobody would be in range")


PERCEPTION_MODELS = ("global", "range_bearing")
#: the longest latency accepted (control periods)
MAX_LATENCY_STEPS = 1000
