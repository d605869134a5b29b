"""Frozen, validated configuration named after the paper's symbols.

Three sections, each a frozen dataclass:

- :class:`AgentConfig`: the PS agent (percept, actions, learning rule, reward).
- :class:`ScenarioConfig`: the navigation task (group, start disc, target, speed, time).
- :class:`TrainingConfig`: the training protocol (episodes, runs, seed, snapshots).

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


_SECTION_NAMES = {"AgentConfig": "agent", "ScenarioConfig": "scenario", "TrainingConfig": "training"}
SECTIONS = ("agent", "scenario", "training", "robot", "physics")


@dataclass(frozen=True)
class Config:
    """A whole experiment: agent, scenario and training sections, and the robot and physics
    tables of a PyBullet validation (empty unless a preset gives them)."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    robot: Table = field(default_factory=Table)
    physics: Table = field(default_factory=Table)

    def __post_init__(self) -> None:
        _check(self.agent.k < self.scenario.N,
               f"agent.k = {self.agent.k} must be smaller than scenario.N = {self.scenario.N}")
        for name in ("robot", "physics"):
            val = getattr(self, name)
            if not isinstance(val, Table):
                object.__setattr__(self, name, Table(val, source=f"[{name}]"))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, numbers, strings); ``[robot]``/``[physics]`` only when not empty."""
        out = {name: getattr(self, name).to_dict() for name in ("agent", "scenario", "training")}
        for name in ("robot", "physics"):
            if len(getattr(self, name)):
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


__all__ = ["AgentConfig", "ScenarioConfig", "TrainingConfig", "Config", "ConfigError", "Table",
           "load_preset", "preset_info", "preset_names", "dumps_toml"]
