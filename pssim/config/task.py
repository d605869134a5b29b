"""``[scenario]`` and ``[training]``: the navigation task and the training protocol."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import Section, check, is_number


#: the largest length or speed a scenario may give (R0, target, target velocity, v, arrival
#: radius, separation; and a step v * dt): far beyond any task (the paper's target is 3000 away), and small enough
#: that positions and squared distances stay finite (1e308 gave inf distances and an
#: OverflowError in the figures)
MAX_LENGTH = 1e9


@dataclass(frozen=True)
class ScenarioConfig(Section):
    """The navigation task. Units are the paper's (v = 1 per step) or metres for robots.

    Attributes:
        N: number of agents.
        R0: radius of the start disc around the origin; positions uniform in area.
        target: target position (x, y) at t = 0.
        target_velocity: target velocity (per unit time), (0, 0) for a static target.
        v: constant speed of every agent (units per unit time).
        dt: control period; one step moves an agent by v * dt.
        steps: episode length in steps (the paper: 10,000, no early stop).
        arrival_radius: an agent "arrives" when it first comes this close to the target.
        min_separation: smallest distance between start positions (0 = none; robots need
            their body diameter).
    """

    N: int = 50
    R0: float = 300.0
    target: tuple[float, float] = (3000.0, 3000.0)
    target_velocity: tuple[float, float] = (0.0, 0.0)
    v: float = 1.0
    dt: float = 1.0
    steps: int = 10_000
    arrival_radius: float = 20.0
    min_separation: float = 0.0

    def __post_init__(self) -> None:
        check(isinstance(self.N, int) and self.N >= 2, f"scenario.N must be an integer >= 2, got {self.N!r}")
        check(self.R0 > 0 and math.isfinite(self.R0), f"scenario.R0 must be > 0, got {self.R0!r}")
        for name in ("target", "target_velocity"):
            val = getattr(self, name)
            check(isinstance(val, (tuple, list)) and len(val) == 2 and all(is_number(x) for x in val),
                   f"scenario.{name} must be two finite numbers, got {val!r}")
            object.__setattr__(self, name, (float(val[0]), float(val[1])))
        check(self.v > 0 and math.isfinite(self.v), f"scenario.v must be > 0, got {self.v!r}")
        check(self.dt > 0 and math.isfinite(self.dt), f"scenario.dt must be > 0, got {self.dt!r}")
        check(isinstance(self.steps, int) and self.steps >= 1, f"scenario.steps must be an integer >= 1, got {self.steps!r}")
        check(self.arrival_radius > 0, f"scenario.arrival_radius must be > 0, got {self.arrival_radius!r}")
        check(self.min_separation >= 0, f"scenario.min_separation must be >= 0, got {self.min_separation!r}")
        for name in ("R0", "target", "target_velocity", "v", "arrival_radius", "min_separation"):
            val = getattr(self, name)
            check(all(abs(x) <= MAX_LENGTH for x in (val if isinstance(val, tuple) else (val,))),
                  f"scenario.{name} must be within {MAX_LENGTH:g} (squared distances must stay finite), got {val!r}")
        check(self.v * self.dt <= MAX_LENGTH, f"scenario: a step of v * dt = {self.v * self.dt:g} is over {MAX_LENGTH:g}")
        if self.min_separation > 0:
            # random sequential packing jams near 55% area fraction; stay well below
            ratio = self.min_separation / 2 / self.R0  # > 1: no two agents fit (and the square could overflow)
            frac = self.N * ratio ** 2 if ratio <= 1 else math.inf
            check(frac < 0.35, f"scenario: {self.N} agents {self.min_separation:g} apart do not fit in a disc "
                                f"of radius {self.R0:g} (area fraction {frac:.2f}); enlarge R0")


@dataclass(frozen=True)
class TrainingConfig(Section):
    """The training protocol.

    Attributes:
        episodes: episodes per run (the paper: 5000); H is kept across episodes.
        runs: independent training runs (the paper: 30).
        seed: root seed; run r, episode e draws from SeedSequence([seed, r, e]).
        snapshots: episodes after which H is saved (besides the last).
        checkpoint_every: episodes between atomic checkpoints (resume granularity).
    """

    episodes: int = 5000
    runs: int = 30
    seed: int = 0
    snapshots: tuple[int, ...] = (100, 500, 1000, 2000, 3000, 4000)
    checkpoint_every: int = 10

    def __post_init__(self) -> None:
        check(isinstance(self.episodes, int) and self.episodes >= 1, f"training.episodes must be >= 1, got {self.episodes!r}")
        check(isinstance(self.runs, int) and self.runs >= 1, f"training.runs must be >= 1, got {self.runs!r}")
        check(isinstance(self.seed, int) and self.seed >= 0, f"training.seed must be an integer >= 0, got {self.seed!r}")
        check(isinstance(self.snapshots, (tuple, list)) and all(isinstance(s, int) and not isinstance(s, bool) and s >= 1
                                                                 for s in self.snapshots),
               f"training.snapshots must be a list of positive episode numbers, got {self.snapshots!r}")
        object.__setattr__(self, "snapshots", tuple(sorted(set(self.snapshots))))
        check(isinstance(self.checkpoint_every, int) and self.checkpoint_every >= 1,
               f"training.checkpoint_every must be >= 1, got {self.checkpoint_every!r}")
