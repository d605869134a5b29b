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
- :class:`SafetyConfig` (``[safety]``, optional): proximity sensors and the avoidance layer
  (docs/physics.md, section 19); off by default (the point-agent training world).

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

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .actuation import FAULT_KINDS, ONE_WAY_DIRECTIONS, ActuationConfig, FaultConfig
from .agent import AFTER_ARRIVAL, EPISODE_END, GLOW, REWARD_BASELINE, AgentConfig
from .arena import WALL_SHAPES, ArenaConfig
from .base import ConfigError, Table, check
from .safety import SENSOR_PRESETS, SafetyConfig
from .sensing import MAX_LATENCY_STEPS, PERCEPTION_MODELS, PerceptionConfig
from .task import ScenarioConfig, TrainingConfig

SECTIONS = ("agent", "scenario", "training", "robot", "physics", "perception", "arena", "actuation", "faults",
            "safety")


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
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        check(self.agent.k < self.scenario.N,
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
        for name, default in (("actuation", ActuationConfig()), ("faults", FaultConfig()), ("safety", SafetyConfig())):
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
            safety=SafetyConfig.from_dict(data.get("safety", {}), source=f"{source} [safety]"),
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


def preset_names() -> list[str]:
    """Names of the shipped presets (TOML files in ``pssim/presets``)."""
    return sorted(p.name[:-5] for p in resources.files("pssim.presets").iterdir() if p.name.endswith(".toml"))


def load_preset(name_or_path: str | Path) -> Config:
    """Load a shipped preset by name, or a TOML file by path."""
    data, source = _read_preset(name_or_path)
    return Config.from_dict(data, source=source)


#: the largest preset or config file read (bytes; a preset is about 1 kB); the environment
#: variable :data:`MAX_CONFIG_BYTES_ENV` sets another
MAX_CONFIG_BYTES = 1024 * 1024
MAX_CONFIG_BYTES_ENV = "PSSIM_MAX_CONFIG_BYTES"
#: the deepest nesting of tables and arrays accepted in a config file (a config nests 3 deep:
#: a section, a list of lists)
MAX_CONFIG_DEPTH = 16


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """The TOML table of ``text`` for untrusted input: not TOML, or nested deeper than
    :data:`MAX_CONFIG_DEPTH`, is a one-line :class:`ConfigError` naming ``source``."""
    too_deep = f"{source}: nested too deeply (at most {MAX_CONFIG_DEPTH} levels of tables and arrays)"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(too_deep) from None
    except ValueError as exc:  # an integer past Python's 4300-digit conversion limit
        raise ConfigError(f"{source}: not valid TOML: {str(exc)[:120]}") from None
    deepest, stack = 0, [(data, 1)]  # without recursion
    while stack:
        obj, depth = stack.pop()
        if isinstance(obj, (dict, list)):
            deepest = max(deepest, depth)
            if deepest > MAX_CONFIG_DEPTH:
                raise ConfigError(too_deep)
            stack.extend((v, depth + 1) for v in (obj.values() if isinstance(obj, dict) else obj))
    return data


def read_toml_file(path: str | Path, source: str | None = None) -> dict[str, Any]:
    """:func:`parse_toml` of a regular file of at most :data:`MAX_CONFIG_BYTES` bytes of UTF-8
    (:func:`pssim.fileio.read_bounded_text`); every problem one line."""
    from ..fileio import byte_limit, read_bounded_text

    limit = byte_limit(MAX_CONFIG_BYTES_ENV, MAX_CONFIG_BYTES, ConfigError)
    text = read_bounded_text(path, limit=limit, what="config file", error=ConfigError, limit_env=MAX_CONFIG_BYTES_ENV)
    return parse_toml(text, source or str(path))


def _read_preset(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The TOML table of a preset name or ``.toml`` path, and a label for messages."""
    name = str(name_or_path)
    if name in preset_names():
        res = resources.files("pssim.presets") / f"{name}.toml"
        return parse_toml(res.read_text(encoding="utf-8"), f"preset {name!r}"), f"preset {name!r}"
    path = Path(name_or_path)
    if path.suffix == ".toml" or "/" in name or "\\" in name:  # meant as a file
        if not path.exists():
            raise ConfigError(f"{name}: no such file")
        if not path.is_file():
            raise ConfigError(f"{name}: not a file")
        return read_toml_file(path, name), name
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


__all__ = ["Config", "AgentConfig", "ScenarioConfig", "TrainingConfig", "PerceptionConfig", "ArenaConfig",
           "ActuationConfig", "FaultConfig", "SafetyConfig", "SENSOR_PRESETS", "Table", "ConfigError", "SECTIONS", "AFTER_ARRIVAL", "EPISODE_END",
           "REWARD_BASELINE", "GLOW", "PERCEPTION_MODELS", "MAX_LATENCY_STEPS", "WALL_SHAPES", "FAULT_KINDS",
           "ONE_WAY_DIRECTIONS", "load_preset", "preset_names", "preset_info", "dumps_toml"]
