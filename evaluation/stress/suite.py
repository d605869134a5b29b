"""A stress suite: perturbations (one config field each, with levels), thresholds and settings.

A suite is TOML (:mod:`evaluation.stress.suites` holds the shipped ones, ``default`` and
``quick``); every problem with one is a :class:`StressError` with one line naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pssim.config import ActuationConfig, ArenaConfig, ConfigError, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.errors import PssimError

from .suites import SHIPPED


class StressError(PssimError, ValueError):
    """A bad suite, level, threshold or argument of the stress suite (one-line message)."""


#: the config sections a perturbation may change, and their classes
SECTIONS = {"perception": PerceptionConfig, "actuation": ActuationConfig, "faults": FaultConfig, "arena": ArenaConfig}
SCALES = ("none", "diameter")
#: checks: (label, at_most, what the threshold multiplies: "" or "v" or "diameter")
CHECKS = {
    "healthy_arrived": ("healthy robots that arrived (share)", False),
    "healthy_success": ("seeds in which every healthy robot arrived (share)", False),
    "arrival_time": ("first arrival (s)", True),
    "contacts": ("robot-robot contacts per robot-minute, navigating", True),
    "impact_speed": ("impact speed, 95th percentile (m/s)", True),
    "min_distance": ("closest robots, 5th percentile (body diameters)", False),
    "stuck": ("robot time stuck, navigating (share)", True),
    "tipped": ("tipped robots (all seeds)", True),
}
_SUITE_KEYS = {"name", "description", "settings", "thresholds", "perturbation"}
_SETTINGS = {"n": 20, "seeds": 10, "steps": 0, "target_seconds": 0.0}
_PERT_KEYS = {"name", "label", "field", "levels", "scale", "unit", "percent", "base", "skip_checks"}


@dataclass(frozen=True)
class Threshold:
    """A check's limit: ``value`` itself, or ``value`` x the nominal run's figure (``times_nominal``)."""

    value: float
    times_nominal: bool = False

    def to_dict(self) -> dict:
        return {"value": self.value, "times_nominal": self.times_nominal}


@dataclass(frozen=True)
class Perturbation:
    """One config field swept over levels (mild to severe).

    Attributes:
        name, label: a short identifier and the words for the report.
        section, field: the config field (``perception.packet_loss``).
        levels: the values as written in the suite (body diameters with ``scale = "diameter"``).
        scale: "none" or "diameter" (levels times the robot's body diameter; ``*_m`` fields only).
        unit, percent: how levels are written in the report (``percent``: 0.2 -> 20%).
        base: other fields set with the perturbation (a level equal to the field's default runs
            the nominal configuration instead, without them).
        skip_checks: checks that do not apply (a stopped robot is stuck by definition).
    """

    name: str
    section: str
    field: str
    levels: tuple
    label: str = ""
    scale: str = "none"
    unit: str = ""
    percent: bool = False
    base: dict = dataclasses.field(default_factory=dict)
    skip_checks: tuple = ()

    @property
    def path(self) -> str:
        return f"{self.section}.{self.field}"

    def default(self) -> Any:
        return getattr(SECTIONS[self.section](), self.field)

    def value(self, level: Any, diameter: float) -> Any:
        """The field's value at a level (in metres for ``scale = "diameter"``)."""
        return float(level) * diameter if self.scale == "diameter" else level

    def overrides(self, level: Any, diameter: float) -> dict:
        """{section: {field: value, ...}} of a level; {} when it is the field's default (the nominal run)."""
        val = self.value(level, diameter)
        default = self.default()
        if val == default and isinstance(val, bool) == isinstance(default, bool):
            return {}
        out: dict = {}
        for sec, vals in self.base.items():
            out.setdefault(sec, {}).update(vals)
        out.setdefault(self.section, {})[self.field] = val
        return out

    def format(self, level: Any, diameter: float | None = None) -> str:
        """A level for the report: 40%, 2 periods, 0.35 m (5 diameters), true."""
        if isinstance(level, bool):
            return "on" if level else "off"
        if self.percent:
            return f"{100 * float(level):.4g}%"
        if self.scale == "diameter":
            m = f"{float(level) * diameter:.3g} m " if diameter else ""
            return f"{m}({float(level):g} diameters)"
        unit = self.unit
        if unit == "periods" and float(level) == 1:
            unit = "period"
        return f"{float(level):g}" + (f" {unit}" if unit and unit != "%" else unit)

    def to_dict(self) -> dict:
        return {"name": self.name, "label": self.label, "field": self.path, "levels": list(self.levels),
                "scale": self.scale, "unit": self.unit, "percent": self.percent, "base": self.base,
                "skip_checks": list(self.skip_checks)}


@dataclass(frozen=True)
class Suite:
    name: str
    perturbations: tuple
    description: str = ""
    n: int = 20
    seeds: int = 10
    steps: int = 0
    target_seconds: float = 0.0
    thresholds: dict = field(default_factory=dict)
    source: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "source": self.source, "n": self.n,
                "seeds": self.seeds, "steps": self.steps, "target_seconds": self.target_seconds,
                "thresholds": {k: t.to_dict() for k, t in self.thresholds.items()},
                "perturbations": [p.to_dict() for p in self.perturbations]}


def suite_names() -> list[str]:
    return sorted(SHIPPED)


def suite_text(name_or_path: str | Path) -> tuple[str, str]:
    """The TOML text of a shipped suite or a file, and a label for messages."""
    name = str(name_or_path)
    if name in SHIPPED:
        return SHIPPED[name], f"suite {name!r}"
    path = Path(name)
    if path.suffix == ".toml" or "/" in name or "\\" in name:
        if not path.is_file():
            raise StressError(f"suite {name}: no such file")
        try:
            return path.read_text(encoding="utf-8"), f"suite {name}"
        except (OSError, UnicodeDecodeError) as exc:
            raise StressError(f"suite {name}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    raise StressError(f"unknown suite {name!r}; shipped: {', '.join(suite_names())} (or a path to a .toml file)")


def load_suite(name_or_path: str | Path) -> Suite:
    """Parse and check a suite (shipped name or TOML path); levels are checked against the
    scenario later, by :func:`resolve_levels`."""
    text, src = suite_text(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StressError(f"{src}: not valid TOML: {exc}") from None
    return parse_suite(data, src)


def _fail(msg: str):
    raise StressError(msg)


def parse_suite(data: dict, src: str = "suite") -> Suite:
    unknown = sorted(set(data) - _SUITE_KEYS)
    if unknown:
        _fail(f"{src}: unknown key {unknown[0]!r}; known: {', '.join(sorted(_SUITE_KEYS))}")
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        _fail(f"{src}: [settings] must be a table")
    unknown = sorted(set(settings) - set(_SETTINGS))
    if unknown:
        _fail(f"{src}: unknown setting {unknown[0]!r}; known: {', '.join(_SETTINGS)}")
    st = dict(_SETTINGS, **settings)
    for key in ("n", "seeds", "steps"):
        val = st[key]
        low = {"n": 2, "seeds": 1, "steps": 0}[key]
        if not (isinstance(val, int) and not isinstance(val, bool) and val >= low):
            _fail(f"{src}: settings.{key} must be an integer >= {low}, got {val!r}")
    ts = st["target_seconds"]
    if not (isinstance(ts, (int, float)) and not isinstance(ts, bool) and math.isfinite(ts) and ts >= 0):
        _fail(f"{src}: settings.target_seconds must be a number >= 0 (0: pssim validate's target), got {ts!r}")
    thresholds = _thresholds(data.get("thresholds", {}), src)
    perts = data.get("perturbation", [])
    if not isinstance(perts, list) or not perts:
        _fail(f"{src}: give at least one [[perturbation]]")
    out, names = [], set()
    for i, p in enumerate(perts):
        pert = _perturbation(p, f"{src}: perturbation {i + 1}")
        if pert.name in names:
            _fail(f"{src}: perturbation name {pert.name!r} appears twice")
        names.add(pert.name)
        out.append(pert)
    name = data.get("name", Path(src).stem if src.endswith(".toml") else src)
    return Suite(name=str(name), description=str(data.get("description", "")), perturbations=tuple(out),
                 n=st["n"], seeds=st["seeds"], steps=st["steps"], target_seconds=float(ts),
                 thresholds=thresholds, source=src)


def _thresholds(data: Any, src: str) -> dict:
    if not isinstance(data, dict):
        _fail(f"{src}: [thresholds] must be a table")
    unknown = sorted(set(data) - set(CHECKS))
    if unknown:
        _fail(f"{src}: unknown threshold {unknown[0]!r}; known: {', '.join(CHECKS)}")
    out = {}
    for key, val in data.items():
        times = False
        if isinstance(val, dict):
            if set(val) != {"times_nominal"}:
                _fail(f"{src}: thresholds.{key} must be a number or {{times_nominal = x}}, got {val!r}")
            val, times = val["times_nominal"], True
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val) and val >= 0):
            _fail(f"{src}: thresholds.{key} must be a finite number >= 0, got {val!r}")
        if times and key == "tipped":
            _fail(f"{src}: thresholds.tipped is a count; give a number, not times_nominal")
        if key in ("healthy_arrived", "healthy_success") and not times and val > 1:
            _fail(f"{src}: thresholds.{key} is a share: it must be in [0, 1], got {val!r}")
        out[key] = Threshold(float(val), times)
    return out


def _perturbation(p: Any, where: str) -> Perturbation:
    if not isinstance(p, dict):
        _fail(f"{where}: must be a table")
    unknown = sorted(set(p) - _PERT_KEYS)
    if unknown:
        _fail(f"{where}: unknown key {unknown[0]!r}; known: {', '.join(sorted(_PERT_KEYS))}")
    for key in ("name", "field", "levels"):
        if key not in p:
            _fail(f"{where}: missing {key!r}")
    name = p["name"]
    if not (isinstance(name, str) and name and name.replace("_", "").replace("-", "").isalnum()):
        _fail(f"{where}: name must be letters, digits, _ or -, got {name!r}")
    where = f"{where} ({name})"
    fld = p["field"]
    sec, _, fname = str(fld).partition(".")
    if sec not in SECTIONS:
        _fail(f"{where}: field {fld!r}: the section must be one of {', '.join(SECTIONS)}")
    cls = SECTIONS[sec]
    known = [f.name for f in dataclasses.fields(cls)]
    if fname not in known:
        _fail(f"{where}: unknown field {fld!r}; [{sec}] has {', '.join(known)}")
    default = getattr(cls(), fname)
    if not isinstance(default, (bool, int, float)):
        _fail(f"{where}: field {fld!r} is not a number or a boolean; it cannot be swept")
    levels = p["levels"]
    if not isinstance(levels, list) or not levels:
        _fail(f"{where}: levels must be a non-empty list")
    for lv in levels:
        if isinstance(default, bool):
            ok = isinstance(lv, bool)
        elif isinstance(default, int):
            ok = isinstance(lv, int) and not isinstance(lv, bool)
        else:
            ok = isinstance(lv, (int, float)) and not isinstance(lv, bool) and math.isfinite(lv)
        if not ok:
            kind = "true or false" if isinstance(default, bool) else ("integers" if isinstance(default, int)
                                                                      else "finite numbers")
            _fail(f"{where}: {fld} levels must be {kind}, got {lv!r}")
    if len(set(levels)) != len(levels):
        _fail(f"{where}: {fld} lists a level twice: {levels!r}")
    scale = p.get("scale", "none")
    if scale not in SCALES:
        _fail(f"{where}: scale must be one of {', '.join(SCALES)}, got {scale!r}")
    if scale == "diameter" and not fname.endswith("_m"):
        _fail(f"{where}: scale = \"diameter\" applies to lengths (fields ending in _m), not {fld}")
    base = p.get("base", {})
    if not isinstance(base, dict) or any(s not in SECTIONS or not isinstance(v, dict) for s, v in base.items()):
        _fail(f"{where}: base must be a table of sections ({', '.join(SECTIONS)}) of fields")
    for s, vals in base.items():
        bad = [k for k in vals if k not in [f.name for f in dataclasses.fields(SECTIONS[s])]]
        if bad:
            _fail(f"{where}: base: unknown field '{s}.{bad[0]}'")
    skip = p.get("skip_checks", [])
    if not isinstance(skip, list) or any(c not in CHECKS for c in skip):
        _fail(f"{where}: skip_checks must list checks among {', '.join(CHECKS)}, got {skip!r}")
    for key in ("label", "unit"):
        if not isinstance(p.get(key, ""), str):
            _fail(f"{where}: {key} must be a string")
    if not isinstance(p.get("percent", False), bool):
        _fail(f"{where}: percent must be true or false")
    return Perturbation(name=name, section=sec, field=fname, levels=tuple(levels), label=p.get("label") or name,
                        scale=scale, unit=p.get("unit", ""), percent=p.get("percent", False),
                        base={s: dict(v) for s, v in base.items()}, skip_checks=tuple(skip))


def resolve_levels(suite: Suite, scenario: ScenarioConfig, diameter: float) -> list[list[dict]]:
    """The overrides of every level (``[pert][level] -> {section: {field: value}}``), each
    built into its config sections and checked against the scenario (a level outside its
    range, a range shorter than the start spacing: StressError, one line naming the field)."""
    out = []
    for p in suite.perturbations:
        row = []
        for lv in p.levels:
            over = p.overrides(lv, diameter)
            try:
                build_sections(over, scenario)
            except ConfigError as exc:
                shown = p.format(lv, diameter)
                raise StressError(f"{suite.source}: perturbation {p.name!r} ({p.path}) level {shown}: {exc}") from None
            row.append(over)
        out.append(row)
    return out


def build_sections(over: dict, scenario: ScenarioConfig) -> dict:
    """{section: config object} for a level's overrides, checked against the scenario."""
    secs = {}
    for name, cls in SECTIONS.items():
        obj = cls.from_dict(dict(over.get(name, {})), source=f"[{name}]")
        obj.check_scenario(scenario)
        secs[name] = obj
    return secs


def suites_text(name: str) -> str:
    """The TOML of a shipped suite (``pssim stress --show-suite``)."""
    return suite_text(name)[0] if name in SHIPPED else _fail(
        f"unknown suite {name!r}; shipped: {', '.join(suite_names())}")
