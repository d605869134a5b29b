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

Reading a file (:meth:`Policy.load`) is bounded and validated before anything is used:

- a regular file only (a folder, a FIFO, a device such as ``/dev/zero``: one line), of at most
  :data:`MAX_POLICY_BYTES` (16 MiB; the environment variable ``PSSIM_MAX_POLICY_BYTES`` sets
  another cap, in bytes), UTF-8, JSON nested at most :data:`pssim.fileio.MAX_JSON_DEPTH` deep,
  without ``NaN`` / ``Infinity`` or numbers beyond the float range;
- ``version`` 1, ``k`` an integer in [1, :data:`MAX_K`], ``m`` an odd integer in
  [1, :data:`MAX_M`] (booleans are not numbers), ``dtheta_deg`` in (0, 180] degrees with the
  largest turn (m - 1) / 2 * dtheta at most 180 degrees, ``theta_th_deg`` in [0, 180) degrees
  (the ranges of :class:`pssim.config.AgentConfig`);
- ``H``: 9 rows of m numbers, each finite and > 0, each row's sum finite (so every p(a|s) is a
  probability); ``provenance`` an object.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import numbers
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PssimError
from .fileio import atomic_write_text, byte_limit, load_json_file
from .model.motion import action_turns_deg, action_turns_rad

FORMAT = "pssim-policy"
VERSION = 1
SIDES = ("right", "aligned", "left")
#: the largest policy file read, bytes (16 MiB; ``PSSIM_MAX_POLICY_BYTES`` sets another)
MAX_POLICY_BYTES = 16 * 1024 * 1024
MAX_POLICY_BYTES_ENV = "PSSIM_MAX_POLICY_BYTES"
#: the most neighbours (k) and actions (m) a policy file may declare
MAX_K = 10_000
MAX_M = 1001


class PolicyError(PssimError, ValueError):
    """A call on a policy with arrays it cannot use (one-line message)."""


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

    def actions(self, states, u) -> np.ndarray:
        """One action per agent, (N,) int64: agent i's drawn from p(a | states[i]) with its uniform
        u[i] in [0, 1), the smallest a whose running row sum h[s,0] + ... + h[s,a] exceeds u[i] times
        the row's total (:func:`pssim.model.sample_actions`, the reference; here the compiled draw of
        the fast path, :func:`pssim.fast.step.pick_all`: the same actions, tests/test_policy.py).
        For an agent loop, e.g. the PettingZoo env: ``policy.actions(states, rng.random(N))``."""
        from .fast.decide import draw_actions

        st = np.asarray(states)
        if st.ndim != 1 or not (np.issubdtype(st.dtype, np.integer) or st.size == 0):
            raise PolicyError(f"states must be a 1-d array of integer percept states, got shape {st.shape} "
                              f"and dtype {st.dtype}")
        uu = np.ascontiguousarray(u, dtype=np.float64)
        if uu.shape != st.shape:
            raise PolicyError(f"u must hold one uniform per state ({st.shape[0]}), got shape {uu.shape}")
        if st.size and (st.min() < 0 or st.max() > 8):
            raise PolicyError(f"states must lie in 0..8, got {int(st.min() if st.min() < 0 else st.max())}")
        st = np.ascontiguousarray(st, dtype=np.int64)
        out, turns = np.empty(st.shape[0], dtype=np.int64), np.empty(st.shape[0])
        draw_actions(self.H, st, uu, np.zeros(self.m), out, turns)
        return out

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
        if not _is_int(data.get("version")) or data.get("version") != VERSION:
            raise PolicyFileError(f"{source}: unsupported policy file version {data.get('version')!r} "
                                  f"(this pssim reads version {VERSION})")
        for key in ("m", "k", "dtheta_deg", "theta_th_deg", "H"):
            if key not in data:
                raise PolicyFileError(f"{source}: missing field {key!r}")
        m, k = data["m"], data["k"]
        if not _is_int(m) or not 1 <= m <= MAX_M or m % 2 == 0:
            raise PolicyFileError(f"{source}: m must be a positive odd integer (at most {MAX_M}), got {m!r}")
        if not _is_int(k) or not 1 <= k <= MAX_K:
            raise PolicyFileError(f"{source}: k must be a positive integer (at most {MAX_K}), got {k!r}")
        dtheta, theta_th = data["dtheta_deg"], data["theta_th_deg"]
        if not _is_number(dtheta) or not 0 < dtheta <= 180:
            raise PolicyFileError(f"{source}: dtheta_deg must be a number in (0, 180] degrees, got {dtheta!r}")
        if (m - 1) / 2 * dtheta > 180:
            raise PolicyFileError(f"{source}: the largest turn (m-1)/2*dtheta_deg = {(m - 1) / 2 * dtheta:g} deg "
                                  "exceeds 180 deg")
        if not _is_number(theta_th) or not 0 <= theta_th < 180:
            raise PolicyFileError(f"{source}: theta_th_deg must be a number in [0, 180) degrees, got {theta_th!r}")
        H = data["H"]
        if (not isinstance(H, list) or len(H) != 9
                or not all(isinstance(r, list) for r in H)):
            raise PolicyFileError(f"{source}: H must be a list of 9 rows (one per percept state)")
        bad_rows = [i for i, r in enumerate(H) if len(r) != m]
        if bad_rows:
            raise PolicyFileError(f"{source}: H row {bad_rows[0]} has {len(H[bad_rows[0]])} entries, expected m = {m}")
        for r, row in enumerate(H):
            for c, x in enumerate(row):
                if not _is_number(x):
                    what = "not finite" if isinstance(x, numbers.Real) and not isinstance(x, bool) else "not a number"
                    raise PolicyFileError(f"{source}: H[{r}][{c}] = {_short(x)} is {what}")
        arr = np.array(H, dtype=np.float64)
        _validate_h(arr, source, exc=PolicyFileError)
        prov = data.get("provenance", {})
        if not isinstance(prov, dict):
            raise PolicyFileError(f"{source}: provenance must be an object")
        return cls(arr, k=k, dtheta_deg=float(dtheta), theta_th_deg=float(theta_th), provenance=prov)

    @classmethod
    def load(cls, path: str | Path) -> "Policy":
        """Read and validate a policy file; raises :class:`PolicyFileError` with one line."""
        path = Path(path)
        data = load_json_file(path, limit=byte_limit(MAX_POLICY_BYTES_ENV, MAX_POLICY_BYTES, PolicyFileError),
                              what="policy file", error=PolicyFileError, limit_env=MAX_POLICY_BYTES_ENV)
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
    with np.errstate(over="ignore"):
        sums = H.sum(axis=1)
    if not np.all(np.isfinite(sums)):
        r = int(np.argwhere(~np.isfinite(sums))[0][0])
        raise exc(f"{source}: H row {r} sums beyond the float range (entries up to {float(H[r].max()):g}); "
                  "scale the row down (p(a|s) only depends on ratios)")


def _is_int(x: Any) -> bool:
    """An integer (numpy's too) and not a boolean (JSON ``true`` is not 1)."""
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def _is_number(x: Any) -> bool:
    """A finite real number (numpy's too) and not a boolean."""
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) and math.isfinite(x)


def _short(x: Any) -> str:
    if isinstance(x, numbers.Real) and not isinstance(x, bool):
        return repr(float(x))
    text = json.dumps(x) if isinstance(x, (bool, type(None), str)) else f"a {type(x).__name__}"
    return text if len(text) <= 40 else text[:37] + "..."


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
