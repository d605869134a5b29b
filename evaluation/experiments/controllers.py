"""Bring your own controller (issue 26, item 3): the controller protocol and ``module:Class`` loading.

A controller decides, once per control period, how much every agent turns. pssim calls it in
every rollout (:func:`pssim.rollout.rollout`: the point-agent world, PyBullet robots, renders,
sweeps), exactly where a frozen PS policy would decide. The protocol (:class:`Controller`):

``m`` (int >= 1)
    the number of discrete actions it reports (1 for a continuous rule).
``decide(obs, act_rng, noise) -> (turns, states, actions)``
    called once per control period with

    - ``obs``: a :class:`pssim.world.Observation`: ``t`` (the step), ``positions`` (N, 2) and
      ``headings`` (N, 2, unit vectors) of every agent in world units (metres for robots),
      ``speeds`` (N,), ``target`` (2,) now, and ``percept`` where the world has a perception
      model (docs/model.md, section 16);
    - ``act_rng``: a numpy Generator, the rollout's action stream (draw from it for a
      stochastic rule, so the same seed gives the same run);
    - ``noise``: (N, 2) sensory noise in radians drawn for this step (column 0 neighbours,
      1 target), or None without ``sigma_deg``;

    and returns

    - ``turns``: (N,) float radians, positive = left, the turn of each agent this period
      (the world then moves it: point agents by v dt, robots through their wheels);
    - ``states``: (N,) int in 0..8, the PS percept state of each agent (for the state counts
      in the result; :func:`pssim.model.percept_states` computes it);
    - ``actions``: (N,) int in 0..m-1 (for the action counts; zeros for a continuous rule).

Optional: ``k`` (the neighbours it looks at; commands check k < N) and ``describe() -> dict``
(recorded in summaries).

:func:`load_controller` builds one from ``"module:Class"`` (an importable module or a ``.py``
file path) with keyword arguments, wrapped in :class:`CheckedController`, which checks every
return and says in one line what is wrong. The wrapped controller travels to worker processes
as its spec (module, class, arguments), so a controller in a plain ``.py`` file works with
``--workers`` too.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pssim.errors import PssimError


class ControllerError(PssimError, ValueError):
    """A controller cannot be loaded, or returned something outside the protocol (one line)."""


@runtime_checkable
class Controller(Protocol):
    """What pssim calls each control period (module docstring)."""

    m: int

    def decide(self, obs, act_rng: np.random.Generator, noise: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


def _import_module(name: str):
    if name.endswith(".py") or "/" in name or "\\" in name:
        path = Path(name).expanduser().resolve()
        if not path.is_file():
            raise ControllerError(f"controller module {name}: no such file")
        mod_name = "pssim_user_" + path.stem + "_" + hashlib.sha1(str(path).encode()).hexdigest()[:8]
        if mod_name in sys.modules:
            return sys.modules[mod_name]
        spec = importlib.util.spec_from_file_location(mod_name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = mod  # dataclasses and pickling look the module up by name
        try:
            spec.loader.exec_module(mod)
        except Exception as exc:
            del sys.modules[mod_name]
            raise ControllerError(f"controller module {name}: {type(exc).__name__}: {exc}") from None
        return mod
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ControllerError(f"controller module {name!r} cannot be imported: {exc}") from None


def load_controller(spec: str, kwargs: dict[str, Any] | None = None) -> "CheckedController":
    """``"module:Class"`` (or ``"path/to/file.py:Class"``) instantiated with ``kwargs``, checked."""
    if not isinstance(spec, str) or spec.count(":") < 1:
        raise ControllerError(f"--controller must look like module:Class or file.py:Class, got {spec!r}")
    mod_name, _, cls_name = spec.rpartition(":")
    if not mod_name or not cls_name:
        raise ControllerError(f"--controller must look like module:Class or file.py:Class, got {spec!r}")
    kwargs = dict(kwargs or {})
    cls = getattr(_import_module(mod_name), cls_name, None)
    if cls is None:
        raise ControllerError(f"controller {spec}: {mod_name} has no {cls_name!r}")
    try:
        inner = cls(**kwargs)
    except Exception as exc:
        raise ControllerError(f"controller {spec}({', '.join(kwargs)}): {type(exc).__name__}: {exc}") from None
    return CheckedController(inner, {"kind": "custom", "spec": spec, "kwargs": kwargs})


def parse_controller_args(text: str | None) -> dict[str, Any]:
    """``--controller-args '{"w": 0.5}'``: a JSON object of keyword arguments."""
    if not text:
        return {}
    try:
        val = json.loads(text)
    except ValueError as exc:
        raise ControllerError(f"--controller-args must be a JSON object, got {text!r} ({exc})") from None
    if not isinstance(val, dict):
        raise ControllerError(f"--controller-args must be a JSON object such as '{{\"w\": 0.5}}', got {text!r}")
    return val


class CheckedController:
    """A user's controller with every ``decide`` return checked against the protocol.

    Attributes: ``inner`` (the user's object), ``spec`` (plain data that rebuilds it: kind
    "custom", ``spec`` module:Class, ``kwargs``), ``m`` and ``k`` (the inner's; k 0 when it has none).
    """

    def __init__(self, inner: Any, spec: dict[str, Any]):
        m = getattr(inner, "m", None)
        name = spec.get("spec", type(inner).__name__)
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ControllerError(f"controller {name}: needs an integer attribute m >= 1 (its number of actions), "
                                  f"got {m!r}")
        if not callable(getattr(inner, "decide", None)):
            raise ControllerError(f"controller {name}: needs a method decide(obs, act_rng, noise) -> "
                                  "(turns, states, actions)")
        self.inner, self.spec, self.name = inner, spec, name
        self.m = int(m)
        self.k = int(getattr(inner, "k", 0) or 0)

    def describe(self) -> dict[str, Any]:
        d = {"model": "custom", "controller": self.name, "kwargs": self.spec.get("kwargs", {})}
        if callable(getattr(self.inner, "describe", None)):
            d.update(self.inner.describe())
        return d

    def decide(self, obs, act_rng, noise):
        out = self.inner.decide(obs, act_rng, noise)
        if not (isinstance(out, tuple) and len(out) == 3):
            raise ControllerError(f"controller {self.name}: decide must return (turns, states, actions), got "
                                  f"{type(out).__name__}")
        n = np.asarray(obs.positions).shape[0]
        turns = np.asarray(out[0], dtype=np.float64)
        states, actions = np.asarray(out[1]), np.asarray(out[2])
        if turns.shape != (n,) or not np.all(np.isfinite(turns)):
            raise ControllerError(f"controller {self.name}: turns must be {n} finite radians, got shape {turns.shape}"
                                  + ("" if turns.shape != (n,) else " with a non-finite value"))
        for what, arr, hi in (("states", states, 9), ("actions", actions, self.m)):
            if arr.shape != (n,) or not np.issubdtype(arr.dtype, np.integer):
                raise ControllerError(f"controller {self.name}: {what} must be {n} integers, got shape {arr.shape} "
                                      f"and dtype {arr.dtype}")
            if n and (arr.min() < 0 or arr.max() >= hi):
                raise ControllerError(f"controller {self.name}: {what} must be in 0..{hi - 1}, got {int(arr.min())}.."
                                      f"{int(arr.max())}")
        return turns, states.astype(np.int64), actions.astype(np.int64)

    def __reduce__(self):  # rebuilt from its spec in a worker process (a .py file is loaded again there)
        return (_rebuild, (self.spec,))


def _rebuild(spec: dict[str, Any]) -> CheckedController:
    return load_controller(spec["spec"], spec.get("kwargs"))


__all__ = ["CheckedController", "Controller", "ControllerError", "load_controller", "parse_controller_args"]
