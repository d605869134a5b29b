"""The shared H-matrix policy and its human-readable file format.

A policy file is JSON (``format: "pssim-policy"``, ``version: 1``)::

    {
      "format": "pssim-policy", "version": 1,
      "k": 7, "m": 15, "dtheta_deg": 5.0, "theta_th_deg": 10.0,
      "states":  [{"index": 0, "neighbours": "right", "target": "right",
                   "name": "neighbours right / target right"}, ...9 rows],
      "actions": [{"index": 0, "turn_deg": -35.0}, ...m rows],
      "H": [[h(0,0), ..., h(0,m-1)], ... 9 rows],
      "provenance": {"command": ..., "config": {...}, "seed": ..., "run": ...,
                     "episodes": ..., "pssim_version": ..., "created": ...}
    }

State s = 3 * s_n + s_t with s_n, s_t in {0: right, 1: aligned, 2: left} for the neighbours'
mean direction and the target direction relative to the agent's heading. Action a turns the
heading by (a - (m-1)/2) * dtheta (positive = left, counter-clockwise). p(a|s) is
h[s, a] / sum_b h[s, b]. Files are parsed with ``json`` only; nothing is ever unpickled.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PssimError
from .fileio import atomic_write_text  # noqa: F401  (re-exported)
from .model.motion import action_turns_deg, action_turns_rad

FORMAT = "pssim-policy"
VERSION = 1
SIDES = ("right", "aligned", "left")


class PolicyFileError(PssimError, ValueError):
    """A policy file is missing, malformed or inconsistent (one-line message)."""


def state_name(s: int) -> str:
    """Readable name of percept state s, e.g. state 2 -> 'neighbours right / target left'."""
    sn, st = divmod(int(s), 3)
    return f"neighbours {SIDES[sn]} / target {SIDES[st]}"


@dataclass
class Policy:
    """One H-matrix shared by all agents, with the percept and action semantics it was learned for.

    Attributes:
        H: (9, m) positive float64 edge weights; mutable while learning.
        k: neighbours in the percept.
        dtheta_deg: basic steering unit, degrees.
        theta_th_deg: percept threshold, degrees.
        provenance: where the H came from (free-form, JSON-serialisable).
    """

    H: np.ndarray
    k: int = 7
    dtheta_deg: float = 5.0
    theta_th_deg: float = 10.0
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.H = np.ascontiguousarray(self.H, dtype=np.float64)
        _validate_h(self.H, "policy")

    @classmethod
    def uniform(cls, m: int = 15, k: int = 7, dtheta_deg: float = 5.0, theta_th_deg: float = 10.0) -> "Policy":
        """The untrained policy: H all ones."""
        return cls(np.ones((9, m)), k=k, dtheta_deg=dtheta_deg, theta_th_deg=theta_th_deg)

    @classmethod
    def from_agent_config(cls, agent, H: np.ndarray | None = None, provenance=None) -> "Policy":
        H = np.ones((9, agent.m)) if H is None else H
        return cls(H, k=agent.k, dtheta_deg=agent.dtheta_deg, theta_th_deg=agent.theta_th_deg, provenance=provenance or {})

    @property
    def m(self) -> int:
        return self.H.shape[1]

    @property
    def turns_rad(self) -> np.ndarray:
        """(m,) turn of each action in radians."""
        return action_turns_rad(self.m, self.dtheta_deg)

    def probabilities(self) -> np.ndarray:
        """The ECM probability table, (9, m): p(a|s) = h[s,a] / sum_b h[s,b]."""
        return self.H / self.H.sum(axis=1, keepdims=True)

    # -- file format -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        turns = action_turns_deg(self.m, self.dtheta_deg)
        return {
            "format": FORMAT,
            "version": VERSION,
            "k": int(self.k),
            "m": int(self.m),
            "dtheta_deg": float(self.dtheta_deg),
            "theta_th_deg": float(self.theta_th_deg),
            "states": [
                {"index": s, "neighbours": SIDES[s // 3], "target": SIDES[s % 3], "name": state_name(s)}
                for s in range(9)
            ],
            "actions": [{"index": a, "turn_deg": float(turns[a])} for a in range(self.m)],
            "H": [[float(x) for x in row] for row in self.H],
            "provenance": self.provenance,
        }

    def save(self, path: str | Path, *, overwrite: bool = True) -> Path:
        """Write the policy as JSON atomically (a temporary file, then a rename)."""
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; not overwriting")
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")
        return path

    @classmethod
    def from_dict(cls, data: Any, source: str = "policy") -> "Policy":
        if not isinstance(data, dict):
            raise PolicyFileError(f"{source}: expected a JSON object")
        if data.get("format") != FORMAT:
            raise PolicyFileError(f"{source}: not a pssim policy file (format is {data.get('format')!r}, "
                                  f"expected {FORMAT!r})")
        if data.get("version") != VERSION:
            raise PolicyFileError(f"{source}: unsupported policy file version {data.get('version')!r} "
                                  f"(this pssim reads version {VERSION})")
        for key in ("m", "k", "dtheta_deg", "theta_th_deg", "H"):
            if key not in data:
                raise PolicyFileError(f"{source}: missing field {key!r}")
        m, k = data["m"], data["k"]
        if not isinstance(m, int) or m < 1 or m % 2 == 0:
            raise PolicyFileError(f"{source}: m must be a positive odd integer, got {m!r}")
        if not isinstance(k, int) or k < 1:
            raise PolicyFileError(f"{source}: k must be a positive integer, got {k!r}")
        dtheta, theta_th = data["dtheta_deg"], data["theta_th_deg"]
        for name, val in (("dtheta_deg", dtheta), ("theta_th_deg", theta_th)):
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val) or val < 0:
                raise PolicyFileError(f"{source}: {name} must be a non-negative number, got {val!r}")
        H = data["H"]
        if (not isinstance(H, list) or len(H) != 9
                or not all(isinstance(r, list) for r in H)):
            raise PolicyFileError(f"{source}: H must be a list of 9 rows (one per percept state)")
        bad_rows = [i for i, r in enumerate(H) if len(r) != m]
        if bad_rows:
            raise PolicyFileError(f"{source}: H row {bad_rows[0]} has {len(H[bad_rows[0]])} entries, expected m = {m}")
        try:
            arr = np.array(H, dtype=np.float64)
        except (TypeError, ValueError):
            raise PolicyFileError(f"{source}: H holds a value that is not a number") from None
        if any(isinstance(x, bool) for r in H for x in r):
            raise PolicyFileError(f"{source}: H holds a value that is not a number")
        _validate_h(arr, source, exc=PolicyFileError)
        prov = data.get("provenance", {})
        if not isinstance(prov, dict):
            raise PolicyFileError(f"{source}: provenance must be an object")
        return cls(arr, k=k, dtheta_deg=float(dtheta), theta_th_deg=float(theta_th), provenance=prov)

    @classmethod
    def load(cls, path: str | Path) -> "Policy":
        """Read and validate a policy file; raises :class:`PolicyFileError` with one line."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise PolicyFileError(f"policy file {path} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise PolicyFileError(f"cannot read policy file {path}: {exc}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise PolicyFileError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
        return cls.from_dict(data, source=str(path))


def _validate_h(H: np.ndarray, source: str, exc: type[Exception] = ValueError) -> None:
    if H.ndim != 2 or H.shape[0] != 9 or H.shape[1] < 1:
        raise exc(f"{source}: H must have shape (9, m), got {H.shape}")
    if not np.all(np.isfinite(H)):
        r, c = np.argwhere(~np.isfinite(H))[0]
        raise exc(f"{source}: H[{r}][{c}] is not finite")
    if not np.all(H > 0):
        r, c = np.argwhere(~(H > 0))[0]
        raise exc(f"{source}: H[{r}][{c}] = {float(H[r, c]):g} is not positive (edge weights must be > 0)")


def target_seeking_H(m: int = 15, turn: int | None = None, follow_neighbours_when_ahead: bool = False,
                     eps: float = 1e-3) -> np.ndarray:
    """A hand-set H (9, m): turn ``turn`` action steps towards the target (default: the largest turn).

    When the target is ahead the agent goes straight, or, with ``follow_neighbours_when_ahead``,
    turns the same amount towards the neighbours. Every other action keeps weight ``eps``.
    A reference controller for tests, benchmarks and sanity checks, not a learned policy.
    """
    c = (m - 1) // 2
    turn = c if turn is None else int(turn)
    H = np.full((9, m), eps)
    for s in range(9):
        sn, st = divmod(s, 3)
        side = sn if (st == 1 and follow_neighbours_when_ahead) else st
        H[s, c + (side - 1) * turn] = 1.0
    return H


def default_policy_path() -> Path:
    """Path of the shipped default policy (trained by ``pssim train``; see its provenance)."""
    return Path(str(resources.files("pssim.data") / "default_policy.json"))


def load_policy(path: str | Path | None = None) -> Policy:
    """Load a policy file, or the shipped default policy when ``path`` is None."""
    return Policy.load(default_policy_path() if path is None else path)


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
