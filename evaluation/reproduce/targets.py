"""The paper's figures as one target vector, and the score of a reading against it.

Fixed before any calibration run was looked at (issue 9): the figures, the paper's values,
the scale that one unit of error means, and the cap. A reading's score is the mean over the
figures it has of ``min(CAP, distance / scale)``; 0 is a perfect match, 1 means "one scale
unit off" on average. ``distance`` is ``|ours - paper|``, or for the peak elongation (the
paper gives 7.92 in Table 3 and 8.3 beside the DQN's 8.1) the distance to the interval
[7.9, 8.3].

The policy figures come from each run's final H (median over runs); the rollout figures are
medians over every (run, evaluation seed) rollout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

#: errors above this many scale units count as this many (one wild figure cannot decide alone)
CAP = 3.0


@dataclass(frozen=True)
class Figure:
    key: str
    paper: float | tuple[float, float]
    scale: float
    what: str
    stage: int  # 1: the m = 15 balanced setting; 2: another setting (granularity, weights)

    def distance(self, value: float | None) -> float | None:
        if value is None or not math.isfinite(float(value)):
            return None
        if isinstance(self.paper, tuple):
            lo, hi = self.paper
            return max(0.0, lo - value, value - hi)
        return abs(float(value) - float(self.paper))

    def error(self, value: float | None) -> float | None:
        d = self.distance(value)
        return None if d is None else min(CAP, d / self.scale)

    @property
    def paper_text(self) -> str:
        if isinstance(self.paper, tuple):
            return f"{self.paper[0]:g}-{self.paper[1]:g}"
        return f"{self.paper:g}"


TARGETS: tuple[Figure, ...] = (
    Figure("entropy", 0.44, 0.25, "average entropy of the final H, nats (m = 15)", 1),
    Figure("deterministic_rows", 6.0, 1.5, "states with max p >= 0.95 (of 9)", 1),
    Figure("conflict_miss", 0.0, 0.5, "(1 - p(action 9 | state 2)) + (1 - p(action 5 | state 6)): "
                                      "the paper's +10 / -10 deg with p = 1", 1),
    Figure("polarization_aligned", 0.99, 0.05, "polarization at t = 100", 1),
    Figure("polarization_mean", 0.95, 0.05, "polarization averaged over the whole run (Table 3)", 1),
    Figure("elongation_peak", (7.9, 8.3), 2.0, "peak elongation before the first arrival", 1),
    Figure("polarization_after_arrival", 0.98, 0.2, "polarization after arrival (circling)", 1),
    Figure("fine_entropy", 2.22, 0.25, "average entropy at fine granularity", 2),
    Figure("coarse_polarization_mean", 0.56, 0.1, "mean polarization at coarse granularity", 2),
    Figure("coarse_elongation_peak", 3.43, 1.0, "peak elongation at coarse granularity", 2),
    Figure("distance_polarization_mean", 0.46, 0.1, "mean polarization, distance-dominated weights", 2),
)
BY_KEY = {f.key: f for f in TARGETS}


def score(figures: Mapping[str, Any], stage: int | None = None) -> dict[str, Any]:
    """The errors per figure and their mean (``score``) over the figures present (and of
    ``stage`` if given); ``n`` counts them. No figure -> score None."""
    errs = {}
    for f in TARGETS:
        if stage is not None and f.stage != stage:
            continue
        e = f.error(figures.get(f.key))
        if e is not None:
            errs[f.key] = e
    return {"errors": errs, "n": len(errs), "score": float(np.mean(list(errs.values()))) if errs else None}


def conflict_miss(P: np.ndarray) -> float:
    """(1 - p(a = (m-1)/2 + 2 | s = 2)) + (1 - p(a = (m-1)/2 - 2 | s = 6)) of a probability
    table (9, m): 0 when state 2 always takes the paper's action 9 and state 6 its action 5
    (docs/model.md section 3: +-2 dtheta)."""
    m = P.shape[1]
    mid = (m - 1) // 2
    if m < 5:
        return float("nan")
    return float((1.0 - P[2, mid + 2]) + (1.0 - P[6, mid - 2]))
