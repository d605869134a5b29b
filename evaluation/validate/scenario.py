"""A validation scenario that can be decided: sized by the robot, long enough for the twin to arrive."""

from __future__ import annotations

import logging
import math
from typing import Any


from pssim.config import ScenarioConfig
from robots.spec import RobotSpec
from robots.world import robot_scenario

from .common import ValidationError

log = logging.getLogger(__name__)

#: the run must be this much longer than the straight-line time of the twin's farthest agent
#: to the arrival circle (alignment and curved paths cost time)
TRAVEL_MARGIN = 1.2
#: default run length: this many times the twin's needed steps (PyBullet robots may be slower)
DEFAULT_LENGTH_FACTOR = 2.0
#: default target: (a, a) with a = max(v x this, sqrt(2) (R0 + arrival radius)); e-puck (3, 3) m
TARGET_SECONDS = 30.0
SHORT_RUN = ("refuse", "extend", "warn")


# -- the scenario --------------------------------------------------------------------------------
def _ceil_to(x: float, step: float) -> float:
    return round(math.ceil(round(x / step, 6)) * step, 6)


def decidable_scenario(spec: RobotSpec, n: int, *, v: float | None = None, dt: float = 0.1,
                       steps: int | None = None, target: tuple[float, float] | None = None,
                       R0: float | None = None, arrival_radius: float | None = None,
                       min_separation: float | None = None, short_run: str = "refuse"
                       ) -> tuple[ScenarioConfig, dict]:
    """A validation scenario whose verdicts can be decided, and the notes on how it was made.

    Defaults scale with the robot: v, R0, arrival radius and start spacing from
    :func:`robots.world.robot_scenario` (its footprint and top speed); the target at (a, a)
    with a = max(v x 30 s, sqrt(2) (R0 + arrival radius)) rounded up to 5 cm (e-puck: (3, 3) m);
    the run :data:`DEFAULT_LENGTH_FACTOR` times the steps the twin needs, rounded up to 100.

    The twin needs about ``TRAVEL_MARGIN x (|target| + R0 - arrival radius) / v`` seconds for
    its farthest agent to reach the arrival circle. A shorter ``steps`` is refused
    (``short_run="refuse"``), extended to that with a warning (``"extend"``), or kept with a
    warning (``"warn"``: the arrival verdicts will then likely be INCONCLUSIVE).

    Raises:
        ValidationError: a target inside the start disc plus the arrival radius, a run too
            short (with ``"refuse"``), or a bad ``short_run``.
    """
    if short_run not in SHORT_RUN:
        raise ValidationError(f"short_run must be one of {', '.join(SHORT_RUN)}, got {short_run!r}")
    base = robot_scenario(spec, n, v=v, dt=dt, steps=1, target=(0.0, 0.0), R0=R0,
                          arrival_radius=arrival_radius, min_separation=min_separation)
    v, R0, arr = base.v, base.R0, base.arrival_radius
    if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
        raise ValidationError(f"speed must be > 0 m/s, got {v!r}")
    notes: dict[str, Any] = {"target_default": target is None, "steps_default": steps is None}
    if target is None:
        a = _ceil_to(max(v * TARGET_SECONDS, math.sqrt(2) * (R0 + arr)), 0.05)
        target = (a, a)
    target = (float(target[0]), float(target[1]))
    dist = math.hypot(*target)
    if dist <= R0 + arr:
        raise ValidationError(
            f"target ({target[0]:g}, {target[1]:g}) m is {dist:.3g} m from the start centre, within the start disc "
            f"plus the arrival radius ({R0:g} + {arr:.3g} m): robots would start arrived; put it beyond "
            f"{R0 + arr:.3g} m")
    need_s = TRAVEL_MARGIN * (dist + R0 - arr) / v
    need = int(math.ceil(round(need_s / base.dt, 6)))
    notes.update({"target_distance_m": dist, "twin_needs_s": need_s, "twin_needs_steps": need})
    if steps is None:
        steps = int(_ceil_to(DEFAULT_LENGTH_FACTOR * need, 100))
    elif steps < need:
        why = (f"{steps} steps ({steps * base.dt:g} s) are too few for the twin to arrive: its farthest agent is "
               f"{dist + R0 - arr:.3g} m from the arrival circle at {v:g} m/s, which takes about {need} steps "
               f"({need_s:.3g} s, with {TRAVEL_MARGIN - 1:.0%} for turning)")
        if short_run == "refuse":
            raise ValidationError(f"{why}; give --steps >= {need}, or --short-run extend (or warn)")
        if short_run == "extend":
            log.warning("%s: extended to %d steps", why, need)
            notes["short_run"] = f"{why}: extended to {need} steps"
            steps = need
        else:
            log.warning("%s: kept as asked; the arrival figures may be undecidable", why)
            notes["short_run"] = f"{why}: kept as asked, so the arrival figures may be undecidable"
    sc = ScenarioConfig(N=n, R0=R0, target=target, v=v, dt=base.dt, steps=int(steps), arrival_radius=arr,
                        min_separation=base.min_separation)
    return sc, notes


