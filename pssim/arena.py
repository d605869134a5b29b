"""Walls, static obstacles and dense starts in the point-agent world (docs/model.md, section 16).

The rule (:meth:`Arena.move`): an agent turns as always, then moves ``v * dt`` along its new
heading *unless* that straight move would take its centre closer than ``agent_radius_m`` to a
wall or an obstacle; then it stops where it first reaches that distance (at the boundary of
the free space, backed off by ``1e-9`` of a step so rounding never leaves it inside) and keeps
its new heading. It does not slide: a stopped agent moves again once its heading points back
into free space (the policy turns it), and an agent on a boundary whose heading points
outward moves freely. Its observed speed is the distance moved over ``dt`` (0 when blocked).

The free space is the inside of the wall (a circle of ``wall_radius_m`` or a square of half
side ``wall_radius_m`` about ``wall_center_m``, shrunk by the agent radius) without the
obstacles grown by it: a cylinder's radius grows by it exactly; a box grows by it on each side
(square corners, so at a corner it blocks up to (sqrt 2 - 1) x agent_radius_m early; a robot
would round the corner).

PyBullet builds the same walls and obstacles as fixed collision bodies (``robots.world``);
robots stop, slide or turn at them as physics decides.
"""

from __future__ import annotations

import math

import numpy as np

from .config import ArenaConfig, ConfigError, ScenarioConfig
from .model.motion import initial_state

#: a blocked agent stops this fraction of a step before the boundary
BACKOFF = 1e-9


def hex_lattice(n: int, spacing: float) -> np.ndarray:
    """The n points of a hexagonal lattice of this spacing nearest the origin (a lattice point
    on it), ordered by distance, then angle (deterministic)."""
    m = int(math.ceil(math.sqrt(n))) + 2
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    x = spacing * (i + 0.5 * j).ravel()
    y = spacing * (math.sqrt(3) / 2 * j).ravel()
    d2 = np.round((x * x + y * y) / (spacing * spacing), 9)
    order = np.lexsort((np.round(np.arctan2(y, x), 9), d2))[:n]
    return np.column_stack([x[order], y[order]])


class Arena:
    """An :class:`ArenaConfig` checked against a scenario, ready to constrain moves."""

    def __init__(self, config: ArenaConfig, scenario: ScenarioConfig):
        if not isinstance(config, ArenaConfig):
            raise TypeError(f"config must be an ArenaConfig, got {type(config).__name__}")
        config.check_scenario(scenario)
        self.config = config
        self.scenario = scenario
        r = config.agent_radius_m
        self.r = r
        self.wall = config.wall
        self.wall_c = np.array(config.wall_center_m, dtype=np.float64)
        self.wall_free = config.wall_radius_m - r  # the centre's reach inside the wall
        self.cyl_c = np.array(config.cylinder_centers_m, dtype=np.float64).reshape(-1, 2)
        self.cyl_r = np.array(config.cylinder_radii_m, dtype=np.float64) + r
        self.box_c = np.array(config.box_centers_m, dtype=np.float64).reshape(-1, 2)
        self.box_h = np.array(config.box_half_sizes_m, dtype=np.float64).reshape(-1, 2) + r
        yaw = np.radians(np.array(config.box_yaws, dtype=np.float64))
        self.box_cs = np.column_stack([np.cos(yaw), np.sin(yaw)]).reshape(-1, 2)
        if config.dense_start:
            pts = hex_lattice(scenario.N, scenario.min_separation)
            far = float(np.hypot(pts[:, 0], pts[:, 1]).max())
            if far > scenario.R0:
                raise ConfigError(f"arena.dense_start: {scenario.N} agents {scenario.min_separation:g} apart reach "
                                  f"{far:g} from the origin, beyond scenario.R0 = {scenario.R0:g}")
            self.lattice = pts
        else:
            self.lattice = None

    @property
    def bounded(self) -> bool:
        """True when there is a wall or an obstacle to stop at."""
        return self.wall != "none" or self.cyl_c.shape[0] > 0 or self.box_c.shape[0] > 0

    def start_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Start positions and headings: :func:`initial_state`, or the dense lattice with headings
        drawn as :func:`initial_state` draws them."""
        if self.lattice is None:
            return initial_state(self.scenario, rng)
        n = self.scenario.N
        ang = np.pi - rng.uniform(0.0, 2 * np.pi, n)
        return self.lattice.copy(), np.column_stack([np.cos(ang), np.sin(ang)])

    def hit_fraction(self, p: np.ndarray, d: np.ndarray) -> np.ndarray:
        """(N,) the fraction in [0, 1] of the move p -> p + d done before the first boundary (1: free)."""
        n = p.shape[0]
        t = np.ones(n)
        eps = 1e-12
        if self.wall == "circle":
            q = p - self.wall_c
            a = np.einsum("ij,ij->i", d, d)
            b = np.einsum("ij,ij->i", q, d)
            c = np.einsum("ij,ij->i", q, q) - self.wall_free ** 2
            with np.errstate(invalid="ignore", divide="ignore"):
                root = (-b + np.sqrt(np.maximum(b * b - a * c, 0.0))) / a  # leaving time (a > 0)
            out = c >= 0  # on or beyond the wall: blocked when moving outward
            tt = np.where(out, np.where(b > 0, 0.0, 1.0), np.where(a > 0, root, 1.0))
            t = np.minimum(t, np.clip(tt, 0.0, 1.0))
        elif self.wall == "square":
            q = p - self.wall_c
            for ax in range(2):
                qa, da = q[:, ax], d[:, ax]
                with np.errstate(invalid="ignore", divide="ignore"):
                    tp = np.where(da > 0, (self.wall_free - qa) / da, 1.0)
                    tn = np.where(da < 0, (-self.wall_free - qa) / da, 1.0)
                t = np.minimum(t, np.clip(np.minimum(tp, tn), 0.0, 1.0))
        for c0, rad in zip(self.cyl_c, self.cyl_r):
            q = p - c0
            a = np.einsum("ij,ij->i", d, d)
            b = np.einsum("ij,ij->i", q, d)
            c = np.einsum("ij,ij->i", q, q) - rad * rad
            disc = b * b - a * c
            with np.errstate(invalid="ignore", divide="ignore"):
                enter = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
            inside = c <= 0  # on or inside: blocked when moving inward
            tt = np.where(inside, np.where(b < 0, 0.0, 1.0),
                          np.where((disc > 0) & (a > 0) & (enter >= 0) & (enter <= 1), enter, 1.0))
            t = np.minimum(t, tt)
        for c0, hh, cs in zip(self.box_c, self.box_h, self.box_cs):
            co, si = cs
            q = p - c0
            ql = np.column_stack([co * q[:, 0] + si * q[:, 1], -si * q[:, 0] + co * q[:, 1]])
            dl = np.column_stack([co * d[:, 0] + si * d[:, 1], -si * d[:, 0] + co * d[:, 1]])
            t_in = np.full(n, -np.inf)
            t_out = np.full(n, np.inf)
            for ax in range(2):
                qa, da, ha = ql[:, ax], dl[:, ax], hh[ax]
                moving = np.abs(da) > eps
                with np.errstate(invalid="ignore", divide="ignore"):
                    t1 = np.where(moving, (-ha - qa) / da, -np.inf)
                    t2 = np.where(moving, (ha - qa) / da, np.inf)
                lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
                outside_slab = ~moving & (np.abs(qa) > ha)
                lo = np.where(outside_slab, np.inf, lo)
                hi = np.where(outside_slab, -np.inf, hi)
                t_in = np.maximum(t_in, lo)
                t_out = np.minimum(t_out, hi)
            # the move enters the box when its slab interval [t_in, t_out] meets [0, 1] with
            # room inside (t_out > 0: a point on a face moving outward is free)
            hit = (t_in < t_out) & (t_out > 1e-9) & (t_in <= 1.0)
            t = np.minimum(t, np.where(hit, np.clip(t_in, 0.0, 1.0), 1.0))
        return t

    def move(self, positions: np.ndarray, new_headings: np.ndarray, step_length: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """The stop rule: (new positions, distance each agent moved)."""
        d = step_length * new_headings
        t = self.hit_fraction(positions, d)
        t = np.where(t < 1.0, np.maximum(t - BACKOFF, 0.0), 1.0)
        return positions + t[:, None] * d, t * step_length

    def violations(self, positions: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """(N,) True where an agent's centre is closer than agent_radius_m (- tol) to a wall or
        an obstacle (the rule keeps this False; a test's check)."""
        cfg, r = self.config, self.r
        out = np.zeros(positions.shape[0], dtype=bool)
        for i, (x, y) in enumerate(np.asarray(positions, dtype=np.float64)):
            if cfg.wall_clearance(x, y) < r - tol or cfg.obstacle_distance(x, y)[0] < r - tol:
                out[i] = True
        return out


def make_arena(config: ArenaConfig | None, scenario: ScenarioConfig) -> Arena | None:
    """An :class:`Arena`, or None for the paper's empty plane with random starts."""
    if config is None or config.empty:
        return None
    return Arena(config, scenario)


__all__ = ["Arena", "BACKOFF", "hex_lattice", "make_arena"]
