"""Argument converters and output helpers shared by the subcommand modules."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ..fileio import json_default


def checked_number(name: str, cast, ok, must: str, kind: str):
    """argparse type: ``cast(text)`` accepted when ``ok(value)``, else one line naming the option."""
    def conv(text: str):
        try:
            val = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {kind}, got {text!r}") from None
        if not ok(val):
            raise argparse.ArgumentTypeError(f"{name} must be {must}, got {text if cast is float else val}")
        return val
    return conv


def positive_int(name: str):
    """argparse type: an integer >= 1."""
    return checked_number(name, int, lambda v: v >= 1, ">= 1", "an integer")


def nonneg_int(name: str):
    """argparse type: an integer >= 0."""
    return checked_number(name, int, lambda v: v >= 0, ">= 0", "an integer")


#: the largest seed an option takes (numpy's legacy generators and many tools take 32 bits)
MAX_SEED = 2**32 - 1


def seed_int(name: str):
    """argparse type: a seed, an integer in [0, 2**32 - 1] (numpy refuses negative seeds)."""
    return checked_number(name, int, lambda v: 0 <= v <= MAX_SEED, f"an integer in [0, {MAX_SEED}]", "an integer")


def positive_float(name: str):
    """argparse type: a finite number > 0 (a period, a speed, a length)."""
    return checked_number(name, float, lambda v: 0 < v < math.inf, "a finite number > 0", "a number")


def nonneg_float(name: str):
    """argparse type: a finite number >= 0."""
    return checked_number(name, float, lambda v: 0 <= v < math.inf, "a finite number >= 0", "a number")


def emit_json(obj: Any) -> None:
    """Print one JSON object on stdout (the ``--json`` summary)."""
    print(json.dumps(obj, default=json_default))


#: numba kernels each command compiles on its first run (module, function): the point-agent
#: fast path, and the robots layer's kernels for the PyBullet commands
_FAST_KERNELS = (("pssim.fast.episode", "episode_loop"), ("pssim.fast.decide", "decide"),
                 ("pssim.fast.measure", "measure_step"), ("pssim.fast.rollout", "rollout_loop"))
_ROBOT_KERNELS = (("robots.drive", "wheel_speeds_into"), ("robots.world_kernels", "read_poses"))
_COMPILING = {"train": _FAST_KERNELS[:1], "evaluate": _FAST_KERNELS[1:], "rank": _FAST_KERNELS[1:],
              "experiment": _FAST_KERNELS, "bench": _FAST_KERNELS,
              "validate": _FAST_KERNELS[1:] + _ROBOT_KERNELS, "render": _FAST_KERNELS[1:] + _ROBOT_KERNELS,
              "demo": _FAST_KERNELS[1:] + _ROBOT_KERNELS, "robots calibrate": _ROBOT_KERNELS,
              "reproduce": _FAST_KERNELS, "stress": _FAST_KERNELS[1:] + _ROBOT_KERNELS}

COMPILE_NOTICE = "pssim: compiling the numba kernels (first run only, ~30 s; cached afterwards)"


def numba_cache_cold(command: str) -> bool:
    """Whether a main kernel of ``command`` has no numba cache index yet (its first run compiles).

    Reads where numba's own cache locator puts each kernel's ``.nbi`` index (``__pycache__``
    beside the source, or ``NUMBA_CACHE_DIR``); anything unexpected (numba internals changed,
    an optional layer missing) counts as warm, so the notice is never wrong by excess.
    """
    import importlib
    from pathlib import Path

    cold = False
    for module, name in _COMPILING.get(command, ()):  # imports every module (eager kernels compile here)
        try:
            cache = getattr(importlib.import_module(module), name)._cache
            index = Path(cache._cache_file._index_path)
        except Exception:  # noqa: BLE001 - a missing layer or other numba internals: say nothing
            continue
        cold |= not index.exists()
    return cold


def _compiles_for_real(ev) -> bool:
    """Whether a "numba:compile" event is one of pssim's kernels compiling (no cache index yet)."""
    from pathlib import Path

    try:
        disp = ev.data["dispatcher"]
        module = disp.py_func.__module__ or ""
        if not module.startswith(("pssim", "robots")):
            return False
        cache = getattr(disp, "_cache", None)
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        return index is None or not Path(index).exists()
    except Exception:  # noqa: BLE001 - numba internals changed: say it rather than stay silent
        return True


class _CompileNotice:
    """Prints :data:`COMPILE_NOTICE` once, when numba starts its first compilation (a numba
    event listener); ``cancel()`` unregisters it."""

    def __init__(self, stream):
        from numba.core import event

        self.stream, self.done, self._event = stream, False, event
        outer = self

        class _Listener(event.Listener):
            def on_start(self, ev):
                # numba announces cache loads as compilations too: only one of our kernels
                # without an on-disk index is really compiled
                if not outer.done and _compiles_for_real(ev):
                    outer.done = True
                    print(COMPILE_NOTICE, file=outer.stream, flush=True)

            def on_end(self, ev):
                pass

        self._listener = _Listener()
        event.register("numba:compile", self._listener)

    def cancel(self) -> None:
        try:
            self._event.unregister("numba:compile", self._listener)
        except (ValueError, KeyError):  # already gone
            pass


def announce_compilation(command: str, stream):
    """When ``command``'s kernels are not cached yet, print :data:`COMPILE_NOTICE` on
    ``stream`` as numba starts compiling (so bad input, which exits before any kernel runs,
    gets only its one error line). Returns a handle to ``cancel()``, or None when cached."""
    if not numba_cache_cold(command):
        return None
    try:
        return _CompileNotice(stream)
    except Exception:  # noqa: BLE001 - numba without the event API: no notice rather than a crash
        return None


# -- one name per concept (issue 26): deprecated spellings, the --workers default ------------------
#: the release that drops the deprecated spellings below (they warn until then)
DEPRECATED_UNTIL = "0.2"

#: every deprecated spelling: (command, old, new); docs/cli.md lists the same table
DEPRECATED_SPELLINGS = (
    ("render", "--world kinematic", "--world point"),
    ("validate", "--motor-force", "--max-effort"),
    ("train", "--robot-speed", "--speed"),
    ("train", "--robot-period", "--dt"),
)


def warn_deprecated(old: str, new: str, stream=None) -> None:
    """One line on stderr: ``pssim: warning: OLD is deprecated; use NEW (...)``."""
    import sys

    print(f"pssim: warning: {old} is deprecated; use {new} (the old spelling goes in pssim {DEPRECATED_UNTIL})",
          file=sys.stderr if stream is None else stream)


class _DeprecatedAlias(argparse.Action):
    """An old option spelling: stores into the new option's ``dest`` and warns on stderr."""

    def __init__(self, option_strings, dest, new: str = "", **kw):
        self.new = new
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        warn_deprecated(option_string, self.new)
        setattr(namespace, self.dest, values)


def add_deprecated_alias(p, old: str, new: str, dest: str, **kw) -> None:
    """Add ``old`` as a hidden, warning alias of option ``new`` (same ``dest``; ``kw``: its type,
    nargs, metavar). It sets no default of its own, so the new option's default stands."""
    p.add_argument(old, dest=dest, action=_DeprecatedAlias, new=new, default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS, **kw)


def world_choice(text: str) -> str:
    """argparse type of ``--world``: ``point`` or ``pybullet``; the old ``kinematic`` warns and means ``point``."""
    if text == "kinematic":
        warn_deprecated("--world kinematic", "--world point")
        return "point"
    return text


#: ``--workers`` on every command: 1 process unless asked (results never depend on it)
DEFAULT_WORKERS = 1
#: the most processes ``--workers auto`` starts
AUTO_WORKERS_MAX = 8


def auto_workers() -> int:
    """What ``--workers auto`` means: the CPU count, at most :data:`AUTO_WORKERS_MAX`."""
    import os

    return max(1, min(os.cpu_count() or 1, AUTO_WORKERS_MAX))


def workers_arg(name: str = "--workers"):
    """argparse type of ``--workers``: an integer >= 1, or ``auto`` (:func:`auto_workers`)."""
    whole = positive_int(name)

    def conv(text: str) -> int:
        if str(text).strip().lower() == "auto":
            return auto_workers()
        return whole(text)
    return conv


def add_workers_option(p, what: str = "parallel processes") -> None:
    """``--workers N|auto``, default :data:`DEFAULT_WORKERS`, the same on every command."""
    p.add_argument("--workers", type=workers_arg("--workers"), default=DEFAULT_WORKERS, metavar="N",
                   help=f"{what}: a number, or auto for the CPU count (at most {AUTO_WORKERS_MAX}) "
                        f"(default {DEFAULT_WORKERS}; results do not depend on it)")


#: the first evaluation seed of every command with ``--first-seed``: held-out seeds, apart from
#: training's root seed (0 by default)
DEFAULT_FIRST_SEED = 1000
