"""What every config section shares: the one-line :class:`ConfigError`, the section base
class with ``to_dict`` / ``from_dict``, the frozen :class:`Table`, the value checks and the
validating builder."""

from __future__ import annotations

import math
from numbers import Real
from collections.abc import Mapping
from dataclasses import fields
from typing import Any, Iterator

from ..errors import PssimError


class ConfigError(PssimError, ValueError):
    """A configuration value, key or preset is invalid (one-line message)."""


def check(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


class Section:
    """``to_dict()`` / ``from_dict()`` of a section dataclass (tuples become lists and back)."""

    def to_dict(self) -> dict[str, Any]:
        return section_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None):
        return build(cls, data, source or f"[{SECTION_NAMES.get(cls.__name__, cls.__name__)}]")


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
            items[key] = plain(val, f"{source}: {key}")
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


def plain(val: Any, where: str) -> Any:
    items = val if isinstance(val, (list, tuple)) else [val]
    if all(isinstance(v, (bool, int, float, str)) for v in items):
        if any(isinstance(v, float) and not math.isfinite(v) for v in items):
            raise ConfigError(f"{where} must hold finite numbers, got {val!r}")
        if any(isinstance(v, int) and not -INT_LIMIT <= v < INT_LIMIT for v in items):
            raise ConfigError(f"{where}: an integer out of range (a 64-bit integer)")
        return tuple(val) if isinstance(val, (list, tuple)) else val
    raise ConfigError(f"{where} must be a number, string, boolean or a list of those, got {val!r}")


def pairs(val: Any, name: str, width: int) -> tuple:
    check(isinstance(val, (tuple, list)), f"arena.{name} must be a list of [{', '.join(['x'] * width)}] lists, got {val!r}")
    out = []
    for item in val:
        check(isinstance(item, (tuple, list)) and len(item) == width
               and all(is_number(x) for x in item),
               f"arena.{name} entries must be lists of {width} finite numbers, got {item!r}")
        out.append(tuple(float(x) for x in item))
    return tuple(out)


def numbers(val: Any, name: str) -> tuple:
    check(isinstance(val, (tuple, list)) and all(is_number(x) for x in val),
           f"arena.{name} must be a list of finite numbers, got {val!r}")
    return tuple(float(x) for x in val)


def is_number(x: Any) -> bool:
    """A finite real number (numpy's too) that is not a boolean; an integer too large for a float is not."""
    if isinstance(x, bool) or not isinstance(x, Real):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def finite(val: Any, where: str) -> float:
    check(is_number(val),
           f"{where} must be a finite number, got {val!r}")
    return float(val)


def indices(val: Any, name: str) -> tuple:
    check(isinstance(val, (tuple, list)) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0
                                                  for x in val),
           f"faults.{name} must be a list of robot indices (integers >= 0), got {val!r}")
    check(len(set(val)) == len(val), f"faults.{name} lists a robot twice: {list(val)!r}")
    return tuple(sorted(int(x) for x in val))


SECTION_NAMES = {"AgentConfig": "agent", "ScenarioConfig": "scenario", "TrainingConfig": "training",
                  "PerceptionConfig": "perception", "ArenaConfig": "arena", "ActuationConfig": "actuation",
                  "FaultConfig": "faults", "SafetyConfig": "safety"}
SECTIONS = ("agent", "scenario", "training", "robot", "physics", "perception", "arena", "actuation", "faults",
            "safety")


def section_dict(obj: Any) -> dict[str, Any]:
    out = {}
    for f in fields(obj):
        val = getattr(obj, f.name)
        out[f.name] = list(val) if isinstance(val, tuple) else val
    return out


#: integers in a config are 64-bit (seeds, counts and steps reach numpy and the kernels as int64)
INT_LIMIT = 2 ** 63


def shown_number(val: int) -> str:
    """An integer for a message: as it is, or its digit count when it is long."""
    if val.bit_length() > 100:  # str() of a huge integer is slow, and refused past 4300 digits
        return f"{'-' if val < 0 else ''}an integer of about {int((val.bit_length() - 1) * 0.30103) + 1} digits"
    return str(val)


#: keys renamed to carry their unit, still read from older config files and training folders
RENAMED = {"AgentConfig": {"dtheta": "dtheta_deg", "theta_th": "theta_th_deg", "sigma": "sigma_deg"}}


def build(cls: type, data: Any, source: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a table")
    names = {f.name: f for f in fields(cls)}
    renamed = RENAMED.get(cls.__name__, {})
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
            if not -INT_LIMIT <= val < INT_LIMIT:
                raise ConfigError(f"{source}: {key} = {shown_number(val)} is out of range (a 64-bit integer)")
        elif isinstance(default, float):
            if not isinstance(val, (int, float)):
                raise ConfigError(f"{source}: {key} must be a number, got {val!r}")
            if isinstance(val, int) and not -INT_LIMIT <= val < INT_LIMIT:
                raise ConfigError(f"{source}: {key} = {shown_number(val)} is out of range")
            val = float(val)
            if not math.isfinite(val):
                raise ConfigError(f"{source}: {key} must be a finite number, got {val!r}")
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


