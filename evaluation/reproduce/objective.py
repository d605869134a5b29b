"""The reproduction search's objective: the paper's central figures in four groups (issue 21).

Fixed before the search ran. Unlike the calibration's score (:mod:`.targets`), no error is
capped (a large miss stays large), and figures that measure the same thing are merged into
one group so that it counts once:

- ``navigation``: polarization at t = 100 (paper 0.99) and the success rate (paper 1.0);
- ``coherence``: whole-run mean polarization (0.95) and polarization after arrival (0.98).
  Both are mostly post-arrival behaviour (58% of a run's agent-steps come after arrival),
  so they are one group;
- ``rules``: the conflict states' actions 9 / 5 at p = 1 (``conflict_miss``, 0), the average
  entropy (0.44 nats) and the number of deterministic states (6 of 9);
- ``queue``: the peak elongation before the first arrival (7.9-8.3).

A group's error is the mean of its figures' ``|ours - paper| / scale``; a figure that cannot
be measured (nobody arrived: no post-arrival polarization) counts as the value 0, never as
missing. The scalar the sampler minimises is the mean of the four group errors; the Pareto
front over the four groups is what the search reports, since one number cannot rank honestly
a reading that queues but does not circle against one that circles but does not queue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence


@dataclass(frozen=True)
class Term:
    key: str
    paper: float | tuple[float, float]
    scale: float

    def error(self, value: Any) -> float:
        v = 0.0 if value is None or not math.isfinite(float(value)) else float(value)
        if isinstance(self.paper, tuple):
            lo, hi = self.paper
            d = max(0.0, lo - v, v - hi)
        else:
            d = abs(v - float(self.paper))
        return d / self.scale


#: the groups, in report order
GROUPS: dict[str, tuple[Term, ...]] = {
    "navigation": (Term("polarization_aligned", 0.99, 0.05), Term("success_rate", 1.0, 0.1)),
    "coherence": (Term("polarization_mean", 0.95, 0.05), Term("polarization_after_arrival", 0.98, 0.1)),
    "rules": (Term("conflict_miss", 0.0, 0.5), Term("entropy", 0.44, 0.25), Term("deterministic_rows", 6.0, 1.5)),
    "queue": (Term("elongation_peak", (7.9, 8.3), 2.0),),
}
GROUP_NAMES = tuple(GROUPS)
FIGURE_KEYS = tuple(t.key for terms in GROUPS.values() for t in terms)


def group_errors(figures: Mapping[str, Any], groups: Mapping[str, Sequence[Term]] | None = None) -> dict[str, float]:
    """Each group's error (mean of its terms' scaled distances to the paper, or to the values of
    ``groups``: a planted target vector with the same keys)."""
    groups = GROUPS if groups is None else groups
    return {g: sum(t.error(figures.get(t.key)) for t in terms) / len(terms) for g, terms in groups.items()}


def planted_groups(figures: Mapping[str, Any]) -> dict[str, tuple[Term, ...]]:
    """The groups with ``figures`` in place of the paper's values (same keys and scales)."""
    return {g: tuple(Term(t.key, float(figures.get(t.key) or 0.0), t.scale) for t in terms)
            for g, terms in GROUPS.items()}


def objective(figures: Mapping[str, Any], groups: Mapping[str, Sequence[Term]] | None = None) -> float:
    """The scalar the search minimises: the mean of the group errors (0 = the paper)."""
    e = group_errors(figures, groups)
    return sum(e.values()) / len(e)


def pareto_front(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the non-dominated points (every coordinate minimised), in input order."""
    front = []
    for i, p in enumerate(points):
        dominated = False
        for j, q in enumerate(points):
            if j != i and all(b <= a for a, b in zip(p, q)) and any(b < a for a, b in zip(p, q)):
                dominated = True
                break
        if not dominated:
            front.append(i)
    return front


__all__ = ["Term", "GROUPS", "planted_groups", "GROUP_NAMES", "FIGURE_KEYS", "group_errors", "objective", "pareto_front"]
