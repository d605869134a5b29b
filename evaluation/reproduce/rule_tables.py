"""Mirror-symmetric rule tables (issue 21, item 2): hand-set 9 x m probability tables, and
the distance between a learned policy and them.

A *rule table* is a frozen policy whose 9 x m probability table is fixed by hand, not
learned. It is **mirror-symmetric** (docs/model.md section 3: mirroring the plane maps state
``s`` to ``8 - s`` and action ``a`` to ``m - 1 - a``):

- a *deterministic* table is fixed by the actions of states 0, 1, 2, 3 (``actions4``);
  states 5..8 are their mirrors (``a(8 - s) = m - 1 - a(s)``) and the self-mirror state 4
  (neighbours and target both aligned) goes straight, ``a = (m - 1) / 2``;
- a *near-deterministic* table mixes each deterministic row with noise:
  ``p(.|s) = (1 - eps) * onehot(a(s)) + eps * uniform(m)`` (``spread="uniform"``: the
  table's own action keeps ``1 - eps + eps / m``, every other action ``eps / m``), or
  ``(1 - eps) * onehot(a(s)) + eps / 2 * (onehot(a - 1) + onehot(a + 1))``
  (``spread="neighbours"``; at an edge action the one neighbour takes all of ``eps``). Both
  keep the mirror symmetry. Entries that are 0 get the floor ``1e-9`` (H must be positive),
  then each row is normalised again.

:func:`table_distance` and :func:`nearest_table` compare a learned policy with these tables
(mean total variation distance over the 9 rows). The search over them is :mod:`.tables`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pssim.config import Config
from pssim.errors import PssimError
from pssim.policy import Policy

FLOOR = 1e-9
SPREADS = ("uniform", "neighbours")


class TableSearchError(PssimError, ValueError):
    """A table-search option is invalid or its folder is in the way (one line)."""


def full_actions(actions4: Sequence[int], m: int) -> list[int]:
    """The 9 states' actions of the mirror-symmetric table fixed by states 0..3's actions."""
    a4 = [int(a) for a in actions4]
    mid = (m - 1) // 2
    return a4 + [mid] + [m - 1 - a for a in reversed(a4)]


def symmetric_table(actions4: Sequence[int], m: int = 15, eps: float = 0.0, spread: str = "uniform",
                    floor: float = FLOOR) -> np.ndarray:
    """The (9, m) probability table (rows sum to 1, every entry > 0: a valid H) of the
    mirror-symmetric table whose states 0, 1, 2, 3 take ``actions4`` (module docstring)."""
    if not isinstance(m, (int, np.integer)) or m < 3 or m % 2 == 0:
        raise TableSearchError(f"m must be an odd integer >= 3, got {m!r}")
    if len(actions4) != 4 or any(not isinstance(a, (int, np.integer)) or not 0 <= a < m for a in actions4):
        raise TableSearchError(f"actions4 must be 4 actions in 0..{m - 1}, got {list(actions4)!r}")
    if not (isinstance(eps, (int, float, np.floating)) and 0.0 <= float(eps) < 1.0):
        raise TableSearchError(f"eps must be a number in [0, 1), got {eps!r}")
    if spread not in SPREADS:
        raise TableSearchError(f"spread must be one of {', '.join(SPREADS)}, got {spread!r}")
    eps = float(eps)
    P = np.zeros((9, m))
    for s, a in enumerate(full_actions(actions4, m)[:5]):
        row = np.zeros(m)
        row[a] = 1.0 - eps
        if spread == "uniform":
            row += eps / m
        else:
            nb = [b for b in (a - 1, a + 1) if 0 <= b < m]
            for b in nb:
                row[b] += eps / len(nb)
        P[s] = row
    P = np.maximum(P, floor)
    P[:5] /= P[:5].sum(axis=1, keepdims=True)
    P[5:] = P[3::-1, ::-1]  # exact mirror: row 8 - s is row s reversed
    return P


def _probabilities(x: Any) -> np.ndarray:
    if isinstance(x, Policy):
        return x.probabilities()
    if isinstance(x, Mapping):  # a policy file's dict or a summary's table entry
        if "H" in x:
            return _probabilities(np.asarray(x["H"], dtype=float))
        raise TableSearchError("a table given as a dict needs its 'H'")
    A = np.asarray(x, dtype=float)
    if A.ndim != 2 or A.shape[0] != 9 or not np.all(np.isfinite(A)) or np.any(A < 0) or np.any(A.sum(1) <= 0):
        raise TableSearchError(f"a table must be a (9, m) array of non-negative weights, got shape {A.shape}")
    return A / A.sum(axis=1, keepdims=True)


def table_distance(H_or_P: Any, table: Any) -> float:
    """Mean total variation distance over the 9 states between two tables:
    ``mean_s 0.5 * sum_a |p(a|s) - q(a|s)|``, in [0, 1]; 0 only for the same probabilities.

    Either argument is an H or probability table (9, m) (rows are normalised), a Policy, or a
    policy dict (its ``H``); ``table`` may also be the 4 actions of a deterministic
    mirror-symmetric table (then with the m of the first argument). One state whose rule
    differs completely adds 1/9.
    """
    P = _probabilities(H_or_P)
    if not isinstance(table, (Policy, Mapping, np.ndarray)) and np.ndim(table) == 1 and len(table) == 4:
        table = symmetric_table([int(a) for a in table], P.shape[1])
    Q = _probabilities(table)
    if P.shape != Q.shape:
        raise TableSearchError(f"tables of different shapes: {P.shape} and {Q.shape}")
    return float(np.mean(0.5 * np.abs(P - Q).sum(axis=1)))


def nearest_table(policy: Any, tables: Sequence[Any] | Mapping[str, Any]) -> dict[str, Any]:
    """The table nearest to ``policy`` by :func:`table_distance`: ``{"index", "name",
    "distance", "distances"}``. ``tables`` is a list (of anything table_distance reads, or of
    ``(name, table)`` pairs) or a dict name -> table; ties go to the first."""
    if isinstance(tables, Mapping):
        items = list(tables.items())
    else:
        items = [(t[0], t[1]) if isinstance(t, tuple) and len(t) == 2 and isinstance(t[0], str) else (None, t)
                 for t in tables]
    if not items:
        raise TableSearchError("nearest_table: no tables given")
    d = [table_distance(policy, t) for _, t in items]
    i = int(np.argmin(d))
    name = items[i][0]
    if name is None and isinstance(items[i][1], Policy):
        name = items[i][1].provenance.get("table")
    return {"index": i, "name": name, "distance": d[i], "distances": d}


def load_tables(folder: str | Path) -> list[tuple[str, Policy]]:
    """The best tables of a search (``out`` or its ``best/`` folder), as (name, Policy), best first."""
    folder = Path(folder)
    best = folder / "best" if (folder / "best").is_dir() else folder
    files = sorted(best.glob("table_*.json"))
    if not files:
        raise TableSearchError(f"{folder}: no best/table_*.json files")
    return [(p.stem, Policy.load(p)) for p in files]


def table_policy(actions4: Sequence[int], m: int, eps: float, base: Config, spread: str = "uniform",
                 provenance: dict | None = None) -> Policy:
    a = base.agent
    return Policy(symmetric_table(actions4, m, eps, spread), k=a.k, dtheta_deg=a.dtheta_deg,
                  theta_th_deg=a.theta_th_deg, provenance=provenance or {})


def table_label(actions4: Sequence[int], eps: float) -> str:
    return "t" + "-".join(f"{int(a):02d}" for a in actions4) + (f"_e{eps:g}" if eps else "")


__all__ = ["FLOOR", "SPREADS", "TableSearchError", "full_actions", "symmetric_table", "table_distance",
           "nearest_table", "load_tables", "table_policy", "table_label"]
