"""Frozen, validated configuration named after the paper's symbols.

Three sections, each a frozen dataclass:

- :class:`AgentConfig`: the PS agent (percept, actions, learning rule, reward).
- :class:`ScenarioConfig`: the navigation task (group, start disc, target, speed, time).
- :class:`TrainingConfig`: the training protocol (episodes, runs, seed, snapshots).
- :class:`PerceptionConfig` and :class:`ArenaConfig` (``[perception]``, ``[arena]``, optional):
  sensing models, walls, obstacles and dense starts (docs/model.md, section 16); their
  defaults are the paper's exact perception in an empty plane.
- :class:`ActuationConfig` and :class:`FaultConfig` (``[actuation]``, ``[faults]``, optional):
  wheel gain noise and radius bias, torque limits, a speed drop, per-robot mass and friction;
  robots that stop, turn one way or are pushed (docs/physics.md, section 17); their defaults
  change nothing.

Presets are TOML files with the sections ``[agent]``, ``[scenario]`` and ``[training]``
(see ``pssim/presets/paper.toml``), and optionally ``[robot]`` and ``[physics]`` for the
PyBullet validation (``pssim/presets/validate_epuck.toml``). The core does not know robots:
those two sections are kept as plain, frozen tables (:class:`Table`) of scalars and lists
and are validated by the robots layer when used (``pssim validate --preset``).

Configs cross process boundaries one way only: ``to_dict()`` (plain JSON/TOML data) and
``from_dict()`` (validated) on :class:`Config` and on every section class. Unknown keys, wrong types and out-of-range values raise
:class:`ConfigError` with one line naming the problem. Angles are given in degrees in configs
and files (the paper's unit); the ``*_rad`` properties give radians.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Iterator


from .errors import PssimError


class ConfigError(PssimError, ValueError):
    """A configuration value, key or preset is invalid (one-line message)."""


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


class _Section:
    """``to_dict()`` / ``from_dict()`` of a section dataclass (tuples become lists and back)."""

    def to_dict(self) -> dict[str, Any]:
        return _section_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None):
        return _build(cls, data, source or f"[{_SECTION_NAMES.get(cls.__name__, cls.__name__)}]")


class Table(Mapping):
    """A frozen table of plain values (str, int, float, bool, None-free lists of those).

    Holds the ``[robot]`` and ``[physics]`` sections for the layer that validates them.
    """

    __slots__ = ("_items",)

    def __init__(self, data: Mapping[str, Any] | None = None, *, source: str = "table"):
        items = {}
        for key, val in dict(data or {}).items():
            if not isinstance(key, str):
                raise ConfigError(f"{source}: keys must be strings, got {key!r}")
            items[key] = _plain(val, f"{source}: {key}")
        object.__setattr__(self, "_items", tuple(items.items()))  # in the file's order

    def __setattr__(self, name, value):  # frozen
        raise AttributeError("Table is frozen")

    def __getitem__(self, key: str) -> Any:
        for k, v in self._items:
            if k == key:
                return list(v) if isinstance(v, tuple) else v
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._items)))

    def __reduce__(self):
        return (Table, (self.to_dict(),))

    def __repr__(self) -> str:
        return f"Table({self.to_dict()!r})"

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self._items}


def _plain(val: Any, where: str) -> Any:
    if isinstance(val, (bool, int, float, str)):
        return val
    if isinstance(val, (list, tuple)) and all(isinstance(v, (bool, int, float, str)) for v in val):
        return tuple(val)
    raise ConfigError(f"{where} must be a number, string, boolean or a list of those, got {val!r}")


#: the training readings' allowed values (AgentConfig; the first of each is the default)
AFTER_ARRIVAL = ("learn", "stop", "remove")
EPISODE_END = ("steps", "first_arrival", "last_arrival")
REWARD_BASELINE = ("none", "running_mean", "cone")
GLOW = ("agent", "shared")


@dataclass(frozen=True)
class AgentConfig(_Section):
    """The PS agent shared by every individual (one H-matrix for the whole group).

    Attributes:
        k: number of topological neighbours (the k nearest other agents).
        m: number of steering actions, odd so that one action goes straight.
        dtheta_deg: basic steering unit, degrees; action a turns by (a - (m-1)/2) * dtheta.
        theta_th_deg: percept threshold, degrees; |theta| <= theta_th is "aligned".
        eta: glow damping; g <- (1 - eta) g, then g[s, a] += 1 for the pair just used.
        gamma: forgetting (damping) of H towards 1 per step: h <- h - gamma (h - 1) + ...
        h_min: floor on h after each update (rewards can be negative).
        w_d: weight of the distance-change reward, w_d * (d_prev - d_now) / (v dt).
        w_o: weight of the orientation reward, w_o * cos(heading, direction to target).
        reward_aggregation: "sum" adds R_i g_i over agents (learning rate grows with N);
            "mean" divides that sum by N. The paper does not say which; "sum" is default.
        sigma_deg: sensory noise, degrees; Gaussian noise of this standard deviation is added
            to both perceived angles (theta_n and theta_t) before binning. 0 = none.
        gamma_per: when the damping acts: "step" (every step, the default) or "episode"
            (h <- h - gamma (h - 1) once after each training episode).
        distance_reward: the distance term's form: "scaled" (d_prev - d_now) / (v dt), the
            default, or "sign", +1 / -1 / 0 as the distance shrinks / grows / stays.
        cosine_heading: the heading the orientation term uses: "after" this step's turn and
            move (with the direction from the new position, the default) or "before" them
            (the heading the agent perceived with, direction from the old position).

    Training readings (docs/model.md section 6.1; they change how an episode teaches H, not
    the percept, so a policy file does not carry them and frozen rollouts ignore them):

        after_arrival: what an agent does once it has arrived (first within
            ``scenario.arrival_radius`` of the target): "learn" (as before, the default),
            "stop" (its reward no longer enters H and it no longer marks a shared glow) or
            "remove" (it leaves the world: no longer anybody's neighbour, no learning; the
            episode ends when k or fewer agents remain).
        episode_end: "steps" (the full ``scenario.steps``, the default), "first_arrival"
            (after the step at which the first agent arrives) or "last_arrival" (after the
            step at which every agent has arrived).
        reward_baseline: "none" (the default); "running_mean": each learning reward minus
            b, the running mean of the learning agents' rewards (b = the first step's mean,
            then b <- b + baseline_rate (mean - b) after each step); "cone": a reward only
            when the target lies inside the aligned cone (theta_th) after the move, else 0.
        baseline_rate: the running mean's rate per step (0, 1].
        glow: "agent" (each agent its own glow matrix, the default) or "shared" (one
            G-matrix damped once per step and marked by every learning agent, H updated
            with the sum of their rewards).
    """

    k: int = 7
    m: int = 15
    dtheta_deg: float = 5.0
    theta_th_deg: float = 10.0
    eta: float = 0.5
    gamma: float = 1e-4
    h_min: float = 1e-3
    w_d: float = 0.5
    w_o: float = 0.5
    reward_aggregation: str = "sum"
    sigma_deg: float = 0.0
    gamma_per: str = "step"
    distance_reward: str = "scaled"
    cosine_heading: str = "after"
    after_arrival: str = "learn"
    episode_end: str = "steps"
    reward_baseline: str = "none"
    baseline_rate: float = 0.01
    glow: str = "agent"

    def __post_init__(self) -> None:
        _check(isinstance(self.k, int) and self.k >= 1, f"agent.k must be an integer >= 1, got {self.k!r}")
        _check(isinstance(self.m, int) and self.m >= 1 and self.m % 2 == 1,
               f"agent.m must be a positive odd integer (one action goes straight), got {self.m!r}")
        _check(0.0 < self.dtheta_deg <= 180.0, f"agent.dtheta_deg must be in (0, 180] degrees, got {self.dtheta_deg!r}")
        _check((self.m - 1) / 2 * self.dtheta_deg <= 180.0,
               f"agent: the largest turn (m-1)/2*dtheta = {(self.m - 1) / 2 * self.dtheta_deg:g} deg exceeds 180 deg")
        _check(0.0 <= self.theta_th_deg < 180.0, f"agent.theta_th_deg must be in [0, 180) degrees, got {self.theta_th_deg!r}")
        _check(0.0 < self.eta <= 1.0, f"agent.eta must be in (0, 1], got {self.eta!r}")
        _check(0.0 <= self.gamma < 1.0, f"agent.gamma must be in [0, 1), got {self.gamma!r}")
        _check(0.0 < self.h_min <= 1.0, f"agent.h_min must be in (0, 1], got {self.h_min!r}")
        _check(math.isfinite(self.w_d) and math.isfinite(self.w_o), "agent.w_d and agent.w_o must be finite")
        _check(self.reward_aggregation in ("sum", "mean"),
               f"agent.reward_aggregation must be 'sum' or 'mean', got {self.reward_aggregation!r}")
        _check(self.sigma_deg >= 0.0 and math.isfinite(self.sigma_deg), f"agent.sigma_deg must be >= 0 degrees, got {self.sigma_deg!r}")
        _check(self.gamma_per in ("step", "episode"), f"agent.gamma_per must be 'step' or 'episode', got {self.gamma_per!r}")
        _check(self.distance_reward in ("scaled", "sign"),
               f"agent.distance_reward must be 'scaled' or 'sign', got {self.distance_reward!r}")
        _check(self.cosine_heading in ("after", "before"),
               f"agent.cosine_heading must be 'after' or 'before', got {self.cosine_heading!r}")
        for name, allowed in (("after_arrival", AFTER_ARRIVAL), ("episode_end", EPISODE_END),
                              ("reward_baseline", REWARD_BASELINE), ("glow", GLOW)):
            val = getattr(self, name)
            _check(val in allowed, f"agent.{name} must be one of {', '.join(repr(a) for a in allowed)}, got {val!r}")
        _check(isinstance(self.baseline_rate, (int, float)) and not isinstance(self.baseline_rate, bool)
               and 0.0 < self.baseline_rate <= 1.0, f"agent.baseline_rate must be in (0, 1], got {self.baseline_rate!r}")

    @property
    def n_states(self) -> int:
        return 9

    @property
    def dtheta_rad(self) -> float:
        return math.radians(self.dtheta_deg)

    @property
    def theta_th_rad(self) -> float:
        return math.radians(self.theta_th_deg)

    @property
    def sigma_rad(self) -> float:
        return math.radians(self.sigma_deg)

    @property
    def theta_max_deg(self) -> float:
        """Largest turn, degrees: (m - 1) / 2 * dtheta."""
        return (self.m - 1) / 2 * self.dtheta_deg


@dataclass(frozen=True)
class ScenarioConfig(_Section):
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
        _check(isinstance(self.N, int) and self.N >= 2, f"scenario.N must be an integer >= 2, got {self.N!r}")
        _check(self.R0 > 0 and math.isfinite(self.R0), f"scenario.R0 must be > 0, got {self.R0!r}")
        for name in ("target", "target_velocity"):
            val = getattr(self, name)
            _check(isinstance(val, (tuple, list)) and len(val) == 2 and all(math.isfinite(float(x)) for x in val),
                   f"scenario.{name} must be two finite numbers, got {val!r}")
            object.__setattr__(self, name, (float(val[0]), float(val[1])))
        _check(self.v > 0 and math.isfinite(self.v), f"scenario.v must be > 0, got {self.v!r}")
        _check(self.dt > 0 and math.isfinite(self.dt), f"scenario.dt must be > 0, got {self.dt!r}")
        _check(isinstance(self.steps, int) and self.steps >= 1, f"scenario.steps must be an integer >= 1, got {self.steps!r}")
        _check(self.arrival_radius > 0, f"scenario.arrival_radius must be > 0, got {self.arrival_radius!r}")
        _check(self.min_separation >= 0, f"scenario.min_separation must be >= 0, got {self.min_separation!r}")
        if self.min_separation > 0:
            # random sequential packing jams near 55% area fraction; stay well below
            frac = self.N * (self.min_separation / 2) ** 2 / self.R0 ** 2
            _check(frac < 0.35, f"scenario: {self.N} agents {self.min_separation:g} apart do not fit in a disc "
                                f"of radius {self.R0:g} (area fraction {frac:.2f}); enlarge R0")


@dataclass(frozen=True)
class TrainingConfig(_Section):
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
        _check(isinstance(self.episodes, int) and self.episodes >= 1, f"training.episodes must be >= 1, got {self.episodes!r}")
        _check(isinstance(self.runs, int) and self.runs >= 1, f"training.runs must be >= 1, got {self.runs!r}")
        _check(isinstance(self.seed, int) and self.seed >= 0, f"training.seed must be an integer >= 0, got {self.seed!r}")
        _check(isinstance(self.snapshots, (tuple, list)) and all(isinstance(s, int) and s >= 1 for s in self.snapshots),
               f"training.snapshots must be a list of positive episode numbers, got {self.snapshots!r}")
        object.__setattr__(self, "snapshots", tuple(sorted(set(self.snapshots))))
        _check(isinstance(self.checkpoint_every, int) and self.checkpoint_every >= 1,
               f"training.checkpoint_every must be >= 1, got {self.checkpoint_every!r}")


@dataclass(frozen=True)
class PerceptionConfig(_Section):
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
        _check(self.model in PERCEPTION_MODELS,
               f"perception.model must be one of {', '.join(PERCEPTION_MODELS)}, got {self.model!r}")
        for name in ("range_m", "bearing_noise_deg", "packet_loss", "target_bearing_noise_deg"):
            val = getattr(self, name)
            _check(isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val),
                   f"perception.{name} must be a finite number, got {val!r}")
            object.__setattr__(self, name, float(val))
        _check(self.range_m >= 0, f"perception.range_m must be > 0, got {self.range_m!r}")
        _check(0.0 <= self.bearing_noise_deg <= 180.0,
               f"perception.bearing_noise_deg must be in [0, 180] degrees, got {self.bearing_noise_deg!r}")
        _check(0.0 <= self.target_bearing_noise_deg <= 180.0,
               f"perception.target_bearing_noise_deg must be in [0, 180] degrees, got {self.target_bearing_noise_deg!r}")
        _check(0.0 <= self.packet_loss <= 1.0, f"perception.packet_loss must be in [0, 1], got {self.packet_loss!r}")
        _check(isinstance(self.latency_steps, int) and not isinstance(self.latency_steps, bool)
               and 0 <= self.latency_steps <= MAX_LATENCY_STEPS,
               f"perception.latency_steps must be an integer in [0, {MAX_LATENCY_STEPS}], got {self.latency_steps!r}")
        if self.model == "range_bearing":
            _check(self.range_m > 0, f"perception.range_m must be > 0 for the range_bearing model, got {self.range_m!r}")
        else:
            for name in ("range_m", "bearing_noise_deg", "packet_loss"):
                _check(getattr(self, name) == 0.0,
                       f"perception.{name} applies to the range_bearing model only (model = {self.model!r})")

    @property
    def exact(self) -> bool:
        """True for the paper's perception (global, no latency, no target noise): nothing to apply."""
        return self.model == "global" and self.latency_steps == 0 and self.target_bearing_noise_deg == 0.0

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario (ConfigError, one line naming the field)."""
        if self.model == "range_bearing" and scenario.min_separation > 0:
            _check(self.range_m >= scenario.min_separation,
                   f"perception.range_m = {self.range_m:g} is shorter than the start spacing "
                   f"scenario.min_separation = {scenario.min_separation:g}: nobody would be in range")


PERCEPTION_MODELS = ("global", "range_bearing")
#: the longest latency accepted (control periods)
MAX_LATENCY_STEPS = 1000
WALL_SHAPES = ("none", "square", "circle")


def _pairs(val: Any, name: str, width: int) -> tuple:
    _check(isinstance(val, (tuple, list)), f"arena.{name} must be a list of [{', '.join(['x'] * width)}] lists, got {val!r}")
    out = []
    for item in val:
        _check(isinstance(item, (tuple, list)) and len(item) == width
               and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in item),
               f"arena.{name} entries must be lists of {width} finite numbers, got {item!r}")
        out.append(tuple(float(x) for x in item))
    return tuple(out)


def _numbers(val: Any, name: str) -> tuple:
    _check(isinstance(val, (tuple, list)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                  and math.isfinite(x) for x in val),
           f"arena.{name} must be a list of finite numbers, got {val!r}")
    return tuple(float(x) for x in val)


@dataclass(frozen=True)
class ArenaConfig(_Section):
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
        _check(self.wall in WALL_SHAPES, f"arena.wall must be one of {', '.join(WALL_SHAPES)}, got {self.wall!r}")
        c = _pairs([self.wall_center_m], "wall_center_m", 2)[0] if isinstance(self.wall_center_m, (tuple, list)) \
            and len(self.wall_center_m) == 2 else None
        _check(c is not None, f"arena.wall_center_m must be two finite numbers, got {self.wall_center_m!r}")
        object.__setattr__(self, "wall_center_m", c)
        for name in ("wall_radius_m", "wall_thickness_m", "wall_height_m", "obstacle_height_m", "agent_radius_m"):
            val = getattr(self, name)
            _check(isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val) and val >= 0,
                   f"arena.{name} must be a finite number >= 0, got {val!r}")
            object.__setattr__(self, name, float(val))
        if self.wall != "none":
            _check(self.wall_radius_m > 0, f"arena.wall_radius_m must be > 0 for a {self.wall} wall, got {self.wall_radius_m!r}")
            _check(self.wall_thickness_m > 0 and self.wall_height_m > 0,
                   "arena.wall_thickness_m and arena.wall_height_m must be > 0")
        object.__setattr__(self, "box_centers_m", _pairs(self.box_centers_m, "box_centers_m", 2))
        object.__setattr__(self, "box_half_sizes_m", _pairs(self.box_half_sizes_m, "box_half_sizes_m", 2))
        object.__setattr__(self, "box_yaws_deg", _numbers(self.box_yaws_deg, "box_yaws_deg"))
        object.__setattr__(self, "cylinder_centers_m", _pairs(self.cylinder_centers_m, "cylinder_centers_m", 2))
        object.__setattr__(self, "cylinder_radii_m", _numbers(self.cylinder_radii_m, "cylinder_radii_m"))
        nb = len(self.box_centers_m)
        _check(len(self.box_half_sizes_m) == nb,
               f"arena.box_half_sizes_m must give one [half_x, half_y] per box ({nb}), got {len(self.box_half_sizes_m)}")
        _check(len(self.box_yaws_deg) in (0, nb),
               f"arena.box_yaws_deg must be empty or give one angle per box ({nb}), got {len(self.box_yaws_deg)}")
        _check(all(hx > 0 and hy > 0 for hx, hy in self.box_half_sizes_m), "arena.box_half_sizes_m must be > 0")
        _check(len(self.cylinder_radii_m) == len(self.cylinder_centers_m),
               f"arena.cylinder_radii_m must give one radius per cylinder ({len(self.cylinder_centers_m)}), "
               f"got {len(self.cylinder_radii_m)}")
        _check(all(r > 0 for r in self.cylinder_radii_m), "arena.cylinder_radii_m must be > 0")
        _check(isinstance(self.dense_start, bool), f"arena.dense_start must be true or false, got {self.dense_start!r}")

    def to_dict(self) -> dict[str, Any]:
        out = _section_dict(self)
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
            _check(reach <= self.wall_radius_m,
                   f"arena.wall_radius_m = {self.wall_radius_m:g}: the {self.wall} wall does not enclose the start "
                   f"disc (radius scenario.R0 = {r0:g} about the origin; it needs {reach:g})")
            tx, ty = scenario.target
            _check(self.wall_clearance(tx, ty) > r,
                   f"arena.wall_radius_m = {self.wall_radius_m:g}: the target {scenario.target} is outside the {self.wall} wall")
        for x, y, what in ((0.0, 0.0, "start"), (*scenario.target, "target")):
            d, which = self.obstacle_distance(x, y)
            if what == "start":
                _check(d >= r0 + r, f"arena.{which}: the obstacle overlaps the start disc (radius scenario.R0 = {r0:g})")
            else:
                _check(d > scenario.arrival_radius,
                       f"arena.{which}: the obstacle lies on the target (within scenario.arrival_radius = "
                       f"{scenario.arrival_radius:g} of {scenario.target})")
        if self.dense_start:
            _check(scenario.min_separation > 0,
                   "arena.dense_start needs scenario.min_separation > 0 (the lattice spacing)")


def _finite(val: Any, where: str) -> float:
    _check(isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val),
           f"{where} must be a finite number, got {val!r}")
    return float(val)


@dataclass(frozen=True)
class ActuationConfig(_Section):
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
            object.__setattr__(self, f.name, _finite(getattr(self, f.name), f"actuation.{f.name}"))
        for name, lo, hi in (("wheel_gain_noise_pct", 0.0, 50.0), ("wheel_radius_bias_pct", 0.0, 20.0),
                             ("mass_spread_pct", 0.0, 90.0), ("wheel_friction_spread_pct", 0.0, 90.0)):
            val = getattr(self, name)
            _check(lo <= val <= hi, f"actuation.{name} must be in [{lo:g}, {hi:g}] percent, got {val!r}")
        _check(0.0 < self.motor_force_frac <= 10.0,
               f"actuation.motor_force_frac must be in (0, 10], got {self.motor_force_frac!r}")
        _check(0.0 < self.final_speed_frac <= 1.0,
               f"actuation.final_speed_frac must be in (0, 1], got {self.final_speed_frac!r}")
        _check(self.speed_drop_duration_s >= 0.0,
               f"actuation.speed_drop_duration_s must be >= 0 s, got {self.speed_drop_duration_s!r}")

    @property
    def nominal(self) -> bool:
        """True for the defaults: nothing to apply."""
        return self == ActuationConfig()

    def check_scenario(self, scenario: "ScenarioConfig") -> None:
        """Cross-checks against a scenario (none needed today; kept for symmetry)."""


FAULT_KINDS = ("stop", "one_way", "push")
ONE_WAY_DIRECTIONS = ("left", "right")


def _indices(val: Any, name: str) -> tuple:
    _check(isinstance(val, (tuple, list)) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0
                                                  for x in val),
           f"faults.{name} must be a list of robot indices (integers >= 0), got {val!r}")
    _check(len(set(val)) == len(val), f"faults.{name} lists a robot twice: {list(val)!r}")
    return tuple(sorted(int(x) for x in val))


@dataclass(frozen=True)
class FaultConfig(_Section):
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
            object.__setattr__(self, name, _finite(getattr(self, name), f"faults.{name}"))
        for kind in FAULT_KINDS:
            share = getattr(self, f"{kind}_share")
            _check(0.0 <= share <= 1.0, f"faults.{kind}_share must be in [0, 1], got {share!r}")
            robots = _indices(getattr(self, f"{kind}_robots"), f"{kind}_robots")
            object.__setattr__(self, f"{kind}_robots", robots)
            _check(not (share > 0 and robots),
                   f"faults.{kind}_share and faults.{kind}_robots: give a share or a list of robots, not both")
        for name in ("stop_time_s", "push_time_s"):
            _check(getattr(self, name) >= 0.0, f"faults.{name} must be >= 0 s, got {getattr(self, name)!r}")
        _check(self.one_way_direction in ONE_WAY_DIRECTIONS,
               f"faults.one_way_direction must be one of {', '.join(ONE_WAY_DIRECTIONS)}, got {self.one_way_direction!r}")
        _check(0.0 <= self.push_speed_m_s <= 10.0,
               f"faults.push_speed_m_s must be in [0, 10] m/s, got {self.push_speed_m_s!r}")
        _check(-180.0 <= self.push_direction_deg <= 180.0,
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
            _check(not robots or robots[-1] < scenario.N,
                   f"faults.{kind}_robots: robot {robots[-1] if robots else 0} does not exist "
                   f"(scenario.N = {scenario.N}: indices 0..{scenario.N - 1})")


_SECTION_NAMES = {"AgentConfig": "agent", "ScenarioConfig": "scenario", "TrainingConfig": "training",
                  "PerceptionConfig": "perception", "ArenaConfig": "arena", "ActuationConfig": "actuation",
                  "FaultConfig": "faults"}
SECTIONS = ("agent", "scenario", "training", "robot", "physics", "perception", "arena", "actuation", "faults")


@dataclass(frozen=True)
class Config:
    """A whole experiment: agent, scenario and training sections, and the robot and physics
    tables of a PyBullet validation (empty unless a preset gives them)."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    robot: Table = field(default_factory=Table)
    physics: Table = field(default_factory=Table)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    actuation: ActuationConfig = field(default_factory=ActuationConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        _check(self.agent.k < self.scenario.N,
               f"agent.k = {self.agent.k} must be smaller than scenario.N = {self.scenario.N}")
        for name in ("robot", "physics"):
            val = getattr(self, name)
            if not isinstance(val, Table):
                object.__setattr__(self, name, Table(val, source=f"[{name}]"))
        self.perception.check_scenario(self.scenario)
        self.arena.check_scenario(self.scenario)
        self.actuation.check_scenario(self.scenario)
        self.faults.check_scenario(self.scenario)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, numbers, strings); ``[robot]``/``[physics]`` only when not empty,
        ``[perception]``/``[arena]`` only when not the defaults (the paper's exact perception in
        an empty plane)."""
        out = {name: getattr(self, name).to_dict() for name in ("agent", "scenario", "training")}
        for name in ("robot", "physics"):
            if len(getattr(self, name)):
                out[name] = getattr(self, name).to_dict()
        if self.perception != PerceptionConfig():
            out["perception"] = self.perception.to_dict()
        if self.arena != ArenaConfig():
            out["arena"] = self.arena.to_dict()
        for name, default in (("actuation", ActuationConfig()), ("faults", FaultConfig())):
            if getattr(self, name) != default:  # [actuation], [faults]: only when not the defaults
                out[name] = getattr(self, name).to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "config") -> "Config":
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a table of sections")
        unknown = set(data) - set(SECTIONS) - {"name", "description"}
        if unknown:
            raise ConfigError(f"{source}: unknown section(s) {sorted(unknown)}; expected {', '.join(SECTIONS)}")
        tables = {}
        for name in ("robot", "physics"):
            val = data.get(name, {})
            if not isinstance(val, Mapping):
                raise ConfigError(f"{source} [{name}]: expected a table")
            tables[name] = Table(val, source=f"{source} [{name}]")
        return cls(
            agent=AgentConfig.from_dict(data.get("agent", {}), source=f"{source} [agent]"),
            scenario=ScenarioConfig.from_dict(data.get("scenario", {}), source=f"{source} [scenario]"),
            training=TrainingConfig.from_dict(data.get("training", {}), source=f"{source} [training]"),
            perception=PerceptionConfig.from_dict(data.get("perception", {}), source=f"{source} [perception]"),
            arena=ArenaConfig.from_dict(data.get("arena", {}), source=f"{source} [arena]"),
            actuation=ActuationConfig.from_dict(data.get("actuation", {}), source=f"{source} [actuation]"),
            faults=FaultConfig.from_dict(data.get("faults", {}), source=f"{source} [faults]"),
            **tables,
        )

    def replace(self, **sections: dict[str, Any]) -> "Config":
        """Return a copy with fields overridden, e.g. ``cfg.replace(scenario={"N": 20})``."""
        data = self.to_dict()
        for sec, over in sections.items():
            if sec not in SECTIONS:
                raise ConfigError(f"unknown section {sec!r}")
            data.setdefault(sec, {}).update(over)
        return Config.from_dict(data, source="override")


def _section_dict(obj: Any) -> dict[str, Any]:
    out = {}
    for f in fields(obj):
        val = getattr(obj, f.name)
        out[f.name] = list(val) if isinstance(val, tuple) else val
    return out


#: keys renamed to carry their unit, still read from older config files and training folders
_RENAMED = {"AgentConfig": {"dtheta": "dtheta_deg", "theta_th": "theta_th_deg", "sigma": "sigma_deg"}}


def _build(cls: type, data: Any, source: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a table")
    names = {f.name: f for f in fields(cls)}
    renamed = _RENAMED.get(cls.__name__, {})
    for old, new in renamed.items():  # files written before the unit suffixes (pssim 0.1)
        if old in data and new not in data:
            data = {(new if k == old else k): v for k, v in data.items()}
    unknown = set(data) - set(names)
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {sorted(unknown)}; known: {sorted(names)}")
    kwargs = {}
    for key, val in data.items():
        default = getattr(cls(), key) if key in names else None
        if isinstance(default, bool) or isinstance(val, bool):
            if not isinstance(val, bool) or not isinstance(default, bool):
                raise ConfigError(f"{source}: {key} must be {type(default).__name__}, got {val!r}")
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(val, float) and val.is_integer():
                val = int(val)
            if not isinstance(val, int):
                raise ConfigError(f"{source}: {key} must be an integer, got {val!r}")
        elif isinstance(default, float):
            if not isinstance(val, (int, float)):
                raise ConfigError(f"{source}: {key} must be a number, got {val!r}")
            val = float(val)
        elif isinstance(default, str):
            if not isinstance(val, str):
                raise ConfigError(f"{source}: {key} must be a string, got {val!r}")
        elif isinstance(default, tuple):
            if not isinstance(val, (list, tuple)):
                raise ConfigError(f"{source}: {key} must be a list, got {val!r}")
            val = tuple(val)
        kwargs[key] = val
    try:
        return cls(**kwargs)
    except TypeError as exc:  # pragma: no cover - guarded above
        raise ConfigError(f"{source}: {exc}") from None


def preset_names() -> list[str]:
    """Names of the shipped presets (TOML files in ``pssim/presets``)."""
    return sorted(p.name[:-5] for p in resources.files("pssim.presets").iterdir() if p.name.endswith(".toml"))


def load_preset(name_or_path: str | Path) -> Config:
    """Load a shipped preset by name, or a TOML file by path."""
    data, source = _read_preset(name_or_path)
    return Config.from_dict(data, source=source)


def _read_preset(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The TOML table of a preset name or ``.toml`` path, and a label for messages."""
    text, source = _preset_text(name_or_path)
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


def _preset_text(name_or_path: str | Path) -> tuple[str, str]:
    name = str(name_or_path)
    path = Path(name_or_path)
    if name in preset_names():
        res = resources.files("pssim.presets") / f"{name}.toml"
        return res.read_text(encoding="utf-8"), f"preset {name!r}"
    if path.suffix == ".toml" or "/" in name or "\\" in name:  # meant as a file
        if not path.exists():
            raise ConfigError(f"{name}: no such file")
        if not path.is_file():
            raise ConfigError(f"{name}: not a file")
        try:
            return path.read_text(encoding="utf-8"), name
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{name}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    raise ConfigError(f"unknown preset {name!r}; available: {', '.join(preset_names())} "
                      "(or a path to a .toml file)")


def preset_info(name_or_path: str | Path) -> dict[str, Any]:
    """``name``, ``description``, ``path`` and ``sections`` (the tables it sets) of a preset."""
    data, _ = _read_preset(name_or_path)
    name = str(name_or_path)
    if name in preset_names():
        path = str(resources.files("pssim.presets") / f"{name}.toml")
    else:
        path = str(Path(name))
    return {"name": str(data.get("name", Path(name).stem)), "description": str(data.get("description", "")),
            "path": path, "sections": [k for k in data if k in SECTIONS]}


def dumps_toml(cfg: Config) -> str:
    """Write a config as TOML (flat scalars and lists only, which is all configs hold)."""
    lines = []
    for sec, vals in cfg.to_dict().items():
        lines.append(f"[{sec}]")
        for key, val in vals.items():
            lines.append(f"{key} = {_toml_value(val)}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(val: Any) -> str:
    if isinstance(val, bool):
        return "true" if val else "false"
    if isinstance(val, str):
        return '"' + val.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(val, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in val) + "]"
    if isinstance(val, float):
        return repr(val)
    return str(val)


__all__ = ["AgentConfig", "ScenarioConfig", "TrainingConfig", "PerceptionConfig", "ArenaConfig", "ActuationConfig",
           "FaultConfig", "Config", "ConfigError", "Table",
           "load_preset", "preset_info", "preset_names", "dumps_toml"]
