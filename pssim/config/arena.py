"""``[arena]``: walls, obstacles and dense starts (docs/model.md section 16.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .base import Section, check, is_number, numbers, pairs, section_dict

if TYPE_CHECKING:  # annotations only
    from .task import ScenarioConfig


WALL_SHAPES = ("none", "square", "circle")


@dataclass(frozen=True)
class ArenaConfig(Section):
    """Walls, static obstacles and the start layout (docs/model.md, section 16).

    Lengths are in the scenario's length unit (metres for robots); the PyBullet world builds
    them as fixed collision bodies, the point-agent world stops an agent at them
    (:mod:`pssim.arena`).

    Attributes:
        wall: "none", "square" or "circle".
        wall_center_m: the wall's centre (x, y).
        wall_radius_m: the circle's radius, or half the square's side (the inner faces).
        wall_thickness_m, wall_height_m: the PyBullet wall bodies' size.
        box_centers_m: [[x, y], ...] centres of box obstacles.
        box_half_sizes_m: [[half_x, half_y], ...], one per box (in the box's own frame).
        box_yaws_deg: the boxes' rotations, degrees (empty: all 0; else one per box).
        cylinder_centers_m: [[x, y], ...] centres of cylinder obstacles.
        cylinder_radii_m: one radius per cylinder.
        obstacle_height_m: the PyBullet obstacle bodies' height.
        agent_radius_m: the body radius the point-agent world keeps between an agent's centre
            and every wall and obstacle (0 = points; a robot's twin: its footprint radius).
        dense_start: start on a hexagonal lattice at the spacing scenario.min_separation (the
            N lattice points nearest the origin) instead of uniformly in the start disc.
    """

    wall: str = "none"
    wall_center_m: tuple[float, float] = (0.0, 0.0)
    wall_radius_m: float = 0.0
    wall_thickness_m: float = 0.02
    wall_height_m: float = 0.1
    box_centers_m: tuple = ()
    box_half_sizes_m: tuple = ()
    box_yaws_deg: tuple = ()
    cylinder_centers_m: tuple = ()
    cylinder_radii_m: tuple = ()
    obstacle_height_m: float = 0.1
    agent_radius_m: float = 0.0
    dense_start: bool = False

    def __post_init__(self) -> None:
        check(self.wall in WALL_SHAPES, f"arena.wall must be one of {', '.join(WALL_SHAPES)}, got {self.wall!r}")
        c = pairs([self.wall_center_m], "wall_center_m", 2)[0] if isinstance(self.wall_center_m, (tuple, list)) \
            and len(self.wall_center_m) == 2 else None
        check(c is not None, f"arena.wall_center_m must be two finite numbers, got {self.wall_center_m!r}")
        object.__setattr__(self, "wall_center_m", c)
        for name in ("wall_radius_m", "wall_thickness_m", "wall_height_m", "obstacle_height_m", "agent_radius_m"):
            val = getattr(self, name)
            check(is_number(val) and val >= 0,
                   f"arena.{name} must be a finite number >= 0, got {val!r}")
            object.__setattr__(self, name, float(val))
        if self.wall != "none":
            check(self.wall_radius_m > 0, f"arena.wall_radius_m must be > 0 for a {self.wall} wall, got {self.wall_radius_m!r}")
            check(self.wall_thickness_m > 0 and self.wall_height_m > 0,
                   "arena.wall_thickness_m and arena.wall_height_m must be > 0")
        object.__setattr__(self, "box_centers_m", pairs(self.box_centers_m, "box_centers_m", 2))
        object.__setattr__(self, "box_half_sizes_m", pairs(self.box_half_sizes_m, "box_half_sizes_m", 2))
        object.__setattr__(self, "box_yaws_deg", numbers(self.box_yaws_deg, "box_yaws_deg"))
        object.__setattr__(self, "cylinder_centers_m", pairs(self.cylinder_centers_m, "cylinder_centers_m", 2))
        object.__setattr__(self, "cylinder_radii_m", numbers(self.cylinder_radii_m, "cylinder_radii_m"))
        nb = len(self.box_centers_m)
        check(len(self.box_half_sizes_m) == nb,
               f"arena.box_half_sizes_m must give one [half_x, half_y] per box ({nb}), got {len(self.box_half_sizes_m)}")
        check(len(self.box_yaws_deg) in (0, nb),
               f"arena.box_yaws_deg must be empty or give one angle per box ({nb}), got {len(self.box_yaws_deg)}")
        check(all(hx > 0 and hy > 0 for hx, hy in self.box_half_sizes_m), "arena.box_half_sizes_m must be > 0")
        check(len(self.cylinder_radii_m) == len(self.cylinder_centers_m),
               f"arena.cylinder_radii_m must give one radius per cylinder ({len(self.cylinder_centers_m)}), "
               f"got {len(self.cylinder_radii_m)}")
        check(all(r > 0 for r in self.cylinder_radii_m), "arena.cylinder_radii_m must be > 0")
        check(isinstance(self.dense_start, bool), f"arena.dense_start must be true or false, got {self.dense_start!r}")

    def to_dict(self) -> dict[str, Any]:
        out = section_dict(self)
        for name in ("box_centers_m", "box_half_sizes_m", "cylinder_centers_m"):
            out[name] = [list(p) for p in getattr(self, name)]
        return out

    @property
    def empty(self) -> bool:
        """No wall, no obstacle, random starts: the paper's unbounded plane."""
        return self.wall == "none" and not self.box_centers_m and not self.cylinder_centers_m and not self.dense_start

    @property
    def box_yaws(self) -> tuple:
        """One yaw (degrees) per box (0 where ``box_yaws_deg`` is empty)."""
        return self.box_yaws_deg or (0.0,) * len(self.box_centers_m)

    def obstacle_distance(self, x: float, y: float) -> tuple[float, str]:
        """Smallest distance from a point to any obstacle's surface (0 inside one) and its field name."""
        best, which = math.inf, ""
        for i, ((cx, cy), (hx, hy), yaw) in enumerate(zip(self.box_centers_m, self.box_half_sizes_m, self.box_yaws)):
            c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
            dx, dy = x - cx, y - cy
            lx, ly = abs(c * dx + s * dy) - hx, abs(-s * dx + c * dy) - hy
            d = math.hypot(max(lx, 0.0), max(ly, 0.0))
            if d < best:
                best, which = d, f"box_centers_m[{i}]"
        for i, ((cx, cy), r) in enumerate(zip(self.cylinder_centers_m, self.cylinder_radii_m)):
            d = max(0.0, math.hypot(x - cx, y - cy) - r)
            if d < best:
                best, which = d, f"cylinder_centers_m[{i}]"
        return best, which

    def wall_clearance(self, x: float, y: float) -> float:
        """Distance from a point to the wall, negative outside it (inf without a wall)."""
        cx, cy = self.wall_center_m
        if self.wall == "circle":
            return self.wall_radius_m - math.hypot(x - cx, y - cy)
        if self.wall == "square":
            return self.wall_radius_m - max(abs(x - cx), abs(y - cy))
        return math.inf

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario (ConfigError, one line naming the field): the wall
        encloses the start disc and the target, no obstacle overlaps the start disc or lies on
        the target, dense starts have a spacing."""
        r0, r = scenario.R0, self.agent_radius_m
        if self.wall != "none":
            cx, cy = self.wall_center_m
            if self.wall == "circle":
                reach = math.hypot(cx, cy) + r0 + r
            else:
                reach = max(abs(cx), abs(cy)) + r0 + r
            check(reach <= self.wall_radius_m,
                   f"arena.wall_radius_m = {self.wall_radius_m:g}: the {self.wall} wall does not enclose the start "
                   f"disc (radius scenario.R0 = {r0:g} about the origin; it needs {reach:g})")
            tx, ty = scenario.target
            check(self.wall_clearance(tx, ty) > r,
                   f"arena.wall_radius_m = {self.wall_radius_m:g}: the target {scenario.target} is outside the {self.wall} wall")
        for x, y, what in ((0.0, 0.0, "start"), (*scenario.target, "target")):
            d, which = self.obstacle_distance(x, y)
            if what == "start":
                check(d >= r0 + r, f"arena.{which}: the obstacle overlaps the start disc (radius scenario.R0 = {r0:g})")
            else:
                check(d > scenario.arrival_radius,
                       f"arena.{which}: the obstacle lies on the target (within scenario.arrival_radius = "
                       f"{scenario.arrival_radius:g} of {scenario.target})")
        if self.dense_start:
            check(scenario.min_separation > 0,
                   "arena.dense_start needs scenario.min_separation > 0 (the lattice spacing)")
