"""Per-run figures, per-level statistics with bootstrap intervals, checks and pass/fail curves.

The rule (docs/stress.md):

- **A check at one level**: the figure over the seeds (a mean, or for the impact speed the 95th
  percentile of every impact of every seed pooled, or for tipped robots the total) against its
  threshold, with a 95% percentile bootstrap interval resampling seeds (the validation's
  resampling: :data:`evaluation.validate.verdicts.BOOTSTRAP_RESAMPLES` resamples, its fixed
  seed; the same resampled seeds at every level, since every level runs the same seeds).
  PASS when the interval lies wholly on the allowed side of the threshold, FAIL when wholly
  beyond it, INCONCLUSIVE when it straddles it or with fewer than ``MIN_SEEDS`` seeds (the
  tipped count, which has no interval, FAILs beyond its limit on any number of seeds and
  PASSes only on ``MIN_SEEDS`` or more).
- **Checks in force**: a perturbation's curve counts only the checks that PASS without
  perturbation. With none in force (each undecided or failing nominally, as with fewer than
  ``MIN_SEEDS`` seeds) every level is INCONCLUSIVE: no "tolerated" without a check deciding it.
  The tipped count alone cannot make a level PASS either (it says nothing about arrival).
- **A curve** (one check over a perturbation's levels, mild to severe): it *tolerates* up to
  the last level of the leading run of PASSes and *fails at* the first FAIL; a PASS after a FAIL
  makes it non-monotone and is reported ("passes again at ...").
- **The crossing level**: where the figure's point estimate first crosses the threshold,
  interpolated linearly between the two levels around the crossing, and its 95% interval from
  the same bootstrap resamples (each resample's curve crosses somewhere; ``-inf`` = already at
  the first level, ``+inf`` = not within the levels tried).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np

from evaluation.validate.common import FAIL, INCONCLUSIVE, PASS
from evaluation.validate.verdicts import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, MIN_SEEDS, decide

from .suite import CHECKS, Threshold

#: figures per run (key, label, how seeds combine: "mean", "p95" pooled, "sum")
FIGURES = (
    ("healthy_arrived_fraction", "healthy robots arrived (share)", "mean"),
    ("healthy_success", "every healthy robot arrived (share of seeds)", "mean"),
    ("success", "every robot arrived (share of seeds)", "mean"),
    ("first_arrival_time_s", "first arrival (s; run length if none)", "mean"),
    ("healthy_mean_arrival_s", "mean arrival of healthy robots (s)", "mean"),
    ("polarization_aligned", "polarization at t=100", "mean"),
    ("polarization_steady_mean", "polarization, steady window", "mean"),
    ("elongation_steady", "elongation, steady-window median", "mean"),
    ("elongation_peak", "elongation, peak before first arrival", "mean"),
    ("nav_contacts_per_robot_minute", "contacts per robot-minute, navigating", "mean"),
    ("nav_impact_speeds_m_s", "impact speed p95, navigating (m/s)", "p95"),
    ("nav_min_distance_diameters", "closest robots p5, navigating (diameters)", "mean"),
    ("nav_stuck_time_share", "robot time stuck, navigating (share)", "mean"),
    ("tipped_robots", "tipped robots (all seeds)", "sum"),
)
#: the figure each check reads
CHECK_FIGURE = {"healthy_arrived": "healthy_arrived_fraction", "healthy_success": "healthy_success",
                "arrival_time": "first_arrival_time_s", "contacts": "nav_contacts_per_robot_minute",
                "impact_speed": "nav_impact_speeds_m_s", "min_distance": "nav_min_distance_diameters",
                "stuck": "nav_stuck_time_share", "tipped": "tipped_robots"}


def run_figures(result: dict, dt: float, steps: int, diameter: float) -> dict:
    """The stress figures of one PyBullet run (a :func:`evaluation.validate.run_job` result).

    Healthy robots are those that never stop (``faults.stop_*``); one-way turners and pushed
    robots count as healthy, they can still arrive. ``first_arrival_time_s`` is the run length
    when nobody arrives (censored: the check can still fail).
    """
    s = result["summary"]
    arr = np.asarray(result["arrival_step"], dtype=np.int64)
    healthy = np.ones(arr.size, dtype=bool)
    healthy[np.asarray(result.get("stopped", []), dtype=np.int64)] = False
    h_arr = arr[healthy]
    arrived = h_arr >= 0
    p5 = s.get("nav_min_centre_distance_p5_m")
    first = s.get("first_arrival")
    return {
        "seed": result["seed"],
        "healthy_robots": int(healthy.sum()),
        "healthy_arrived_fraction": float(arrived.mean()) if h_arr.size else None,
        "healthy_success": float(bool(arrived.all())) if h_arr.size else None,
        "success": float(bool(s.get("success"))),
        "arrived_fraction": s.get("arrived_fraction"),
        "first_arrival_time_s": (steps if first is None else first) * dt,
        "first_arrival_censored": first is None,
        "healthy_mean_arrival_s": float(h_arr[arrived].mean() * dt) if arrived.any() else None,
        "polarization_aligned": s.get("polarization_aligned"),
        "polarization_steady_mean": s.get("polarization_steady_mean"),
        "elongation_steady": s.get("elongation_steady"),
        "elongation_peak": s.get("elongation_peak"),
        "nav_contacts_per_robot_minute": s.get("nav_contacts_per_robot_minute"),
        "nav_impact_speeds_m_s": list(s.get("nav_impact_speeds_m_s") or []),
        "nav_impact_speed_p95_m_s": s.get("nav_impact_speed_p95_m_s"),
        "nav_min_distance_diameters": None if p5 is None else p5 / diameter,
        "min_centre_distance_min_m": s.get("min_centre_distance_min_m"),
        "nav_stuck_time_share": s.get("nav_stuck_time_share"),
        "stuck_robots": s.get("stuck_robots"),
        "tipped_robots": s.get("tipped_robots"),
        "wall_s": s.get("wall_s"),
    }


# -- statistics over seeds ----------------------------------------------------------------------
def resample_index(n: int, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> np.ndarray:
    """(R, n) seed indices, as :func:`evaluation.validate.verdicts.bootstrap_interval` draws them."""
    return np.random.default_rng(seed).integers(0, n, size=(resamples, n))


def _p95(a: np.ndarray) -> float:
    return float(np.quantile(a, 0.95)) if a.size else 0.0


def statistic(values: Sequence, how: str, idx: np.ndarray) -> tuple[float | None, np.ndarray, int]:
    """Point estimate, (R,) resampled estimates and the number of seeds measured.

    ``values``: one per seed (None = not measured), or for ``how = "p95"`` one list per seed.
    ``mean``: the mean over seeds; ``p95``: the 95th percentile of all values pooled (0 when
    there are none: no impact); ``sum``: the total.
    """
    if how == "p95":
        lists = [np.asarray(v if v is not None else [], dtype=np.float64) for v in values]
        point = _p95(np.concatenate(lists)) if lists else None
        out = np.array([_p95(np.concatenate([lists[i] for i in row])) for row in idx[:1000]])
        return point, out, len(lists)
    a = np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)
    n = int(np.isfinite(a).sum())
    if n == 0:
        return None, np.full(idx.shape[0], np.nan), 0
    if how == "sum":
        b = np.where(np.isfinite(a), a, 0.0)
        return float(b.sum()), b[idx].sum(axis=1), n
    with warnings.catch_warnings():  # an all-missing resample is nan
        warnings.simplefilter("ignore", RuntimeWarning)
        res = np.nanmean(a[idx], axis=1)
    return float(np.nanmean(a)), res, n


def interval(res: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    v = res[np.isfinite(res)]
    if not v.size:
        return (math.nan, math.nan)
    lo, hi = np.quantile(v, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def summarize_level(runs: list[dict], idx: np.ndarray) -> dict:
    """{figure: {mean, lo, hi, n}} of one configuration's runs (seeds in the order of ``idx``)."""
    out = {}
    for key, _, how in FIGURES:
        point, res, n = statistic([r.get(key) for r in runs], how, idx)
        lo, hi = interval(res) if how != "sum" else ((point, point) if point is not None else (math.nan, math.nan))
        out[key] = {"mean": point, "lo": lo, "hi": hi, "n": n}
    return out


# -- checks -------------------------------------------------------------------------------------
def bound_of(check: str, thr: Threshold, nominal_point: float | None, *, v: float) -> float | None:
    """The check's limit: the threshold value (x v for the impact speed), or x the nominal figure."""
    if thr.times_nominal:
        return None if nominal_point is None else thr.value * nominal_point
    return thr.value * v if check == "impact_speed" else thr.value


def check_level(check: str, point: float | None, lo: float, hi: float, n: int, bound: float | None) -> dict:
    """One check at one level: PASS / FAIL / INCONCLUSIVE from the interval and the limit."""
    label, at_most = CHECKS[check]
    base = {"check": check, "point": point, "interval": [lo, hi], "n": n, "bound": bound,
            "side": "at most" if at_most else "at least"}
    if bound is None or point is None:
        return {**base, "outcome": INCONCLUSIVE, "reason": "not measured" if point is None else "no nominal figure"}
    if check == "tipped":  # a count, no interval: one tip too many fails on any number of seeds,
        if point > bound:  # but none tipped on fewer than MIN_SEEDS seeds decides nothing
            return {**base, "outcome": FAIL, "reason": "more tipped robots than allowed"}
        if n < MIN_SEEDS:
            return {**base, "outcome": INCONCLUSIVE, "reason": f"too few seeds ({n} < {MIN_SEEDS}) to pass"}
        return {**base, "outcome": PASS, "reason": None}
    if n < MIN_SEEDS:
        return {**base, "outcome": INCONCLUSIVE, "reason": f"too few seeds ({n} < {MIN_SEEDS}) for a 95% interval"}
    low, high = (-math.inf, bound) if at_most else (bound, math.inf)
    outcome = decide(lo, hi, low, high)
    return {**base, "outcome": outcome, "reason": None if outcome == PASS else
            {FAIL: "interval beyond the limit", INCONCLUSIVE: "interval straddles the limit"}[outcome]}


def curve(outcomes: Sequence[str]) -> dict:
    """Where a sequence of level outcomes (mild to severe) stops passing.

    Returns ``tolerated`` (index of the last level of the leading run of PASSes, None when the
    first level does not pass), ``fails_at`` (index of the first FAIL, None if none),
    ``passes_again`` (indices of PASSes after the first FAIL) and ``monotone`` (no such PASS).
    """
    tolerated = None
    for i, o in enumerate(outcomes):
        if o != PASS:
            break
        tolerated = i
    fails_at = next((i for i, o in enumerate(outcomes) if o == FAIL), None)
    again = [i for i, o in enumerate(outcomes) if fails_at is not None and i > fails_at and o == PASS]
    return {"tolerated": tolerated, "fails_at": fails_at, "passes_again": again, "monotone": not again}


def crossing(levels: Sequence[float], values: np.ndarray, bound: float, at_most: bool) -> np.ndarray:
    """The level at which a curve first crosses ``bound``, linearly interpolated between the
    two levels around it; ``values`` (L,) or (R, L); -inf: beyond already at the first level,
    +inf: never within the levels, nan where a value is missing before the crossing."""
    x = np.asarray(levels, dtype=np.float64)
    y = np.atleast_2d(np.asarray(values, dtype=np.float64))
    bad = (y > bound) if at_most else (y < bound)
    out = np.full(y.shape[0], math.inf)
    for r in range(y.shape[0]):
        j = int(np.argmax(bad[r])) if bad[r].any() else -1
        miss = np.where(~np.isfinite(y[r]))[0]
        if miss.size and (j < 0 or miss[0] < j):
            out[r] = math.nan
        elif j < 0:
            out[r] = math.inf
        elif j == 0:
            out[r] = -math.inf
        else:
            y0, y1 = y[r, j - 1], y[r, j]
            f = 1.0 if y1 == y0 else (bound - y0) / (y1 - y0)
            out[r] = x[j - 1] + min(max(f, 0.0), 1.0) * (x[j] - x[j - 1])
    return out if np.ndim(values) > 1 else out[:1]


def crossing_interval(levels, resampled: np.ndarray, bound: float, at_most: bool) -> tuple[float, float]:
    """95% interval of the crossing level over the resampled curves (R, L); infinities kept
    (each end is an actual resample's crossing: no arithmetic on infinities)."""
    c = crossing(levels, resampled, bound, at_most)
    c = c[~np.isnan(c)]
    if not c.size:
        return (math.nan, math.nan)
    lo, hi = np.quantile(c, [0.025, 0.975], method="inverted_cdf")
    return float(lo), float(hi)


def numeric_levels(levels: Sequence[Any]) -> list[float]:
    return [float(lv) for lv in levels]  # booleans: 0 / 1


def worst(outcomes: Sequence[str]) -> str:
    s = set(outcomes)
    return FAIL if FAIL in s else (INCONCLUSIVE if INCONCLUSIVE in s or not s else PASS)


__all__ = ["FIGURES", "CHECK_FIGURE", "run_figures", "statistic", "summarize_level", "check_level", "curve",
           "crossing", "crossing_interval", "bound_of", "worst", "resample_index", "interval"]
