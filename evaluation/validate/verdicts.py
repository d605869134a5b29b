"""Verdicts on per-seed figures: paired bootstrap intervals, thresholds, PASS / FAIL / INCONCLUSIVE."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .common import FAIL, INCONCLUSIVE, PASS, fmt_num

DEFAULT_TOLERANCES = {
    # twin vs PyBullet, paired by seed (absolute for polarization and success, relative otherwise)
    "polarization": 0.05,   # |PyBullet - twin| of polarization at t=100 and of the steady-window mean
    "elongation": 0.25,     # PyBullet / twin - 1 of the steady-window median elongation
    "arrival": 0.20,        # PyBullet / twin - 1 of the mean first-arrival time
    "success": 0.20,        # PyBullet - twin of the success rate (share of seeds where all arrived)
    "path": 0.15,           # PyBullet / twin - 1 of the mean path until arrival
    "speed_ratio": 0.20,    # PyBullet / twin mean forward speed during navigation, within 1 +/- this
    # PyBullet only, during navigation (until the first arrival)
    "contacts": 1.0,        # robot-robot contacts per robot-minute, at most
    "impact_speed": 1.0,    # 95th percentile of the relative speed at impact, at most this x v
    "min_distance": 0.9,    # 1 + (5th percentile of the per-period smallest footprint gap) / diameter, at least this
    "saturation": 0.10,     # share of commands beyond the wheel limit, at most
    "turn": 0.10,           # achieved / planned turn within 1 +/- this
    "stuck": 0.05,          # share of robot time stuck, at most
    "tipped": 0,            # tipped robots allowed, all seeds together (a count)
}
#: fewer seeds than this give no interval: INCONCLUSIVE
MIN_SEEDS = 3
#: bootstrap resamples and the fixed seed of the resampling (reports reproduce)
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20240

# -- statistics ------------------------------------------------------------------------------------
def seed_stat(values: list) -> dict:
    """Mean, sample standard deviation (ddof=1; None below 2 values), median and range over seeds."""
    vals = [float(v) for v in values if v is not None and not isinstance(v, (list, dict))]
    if not vals:
        return {"mean": None, "std": None, "median": None, "min": None, "max": None, "n": 0, "values": values}
    a = np.array(vals)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size >= 2 else None,
            "median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()), "n": int(a.size),
            "values": values}


def bootstrap_interval(stat: Callable[[np.ndarray], np.ndarray], n: int, *, resamples: int = BOOTSTRAP_RESAMPLES,
                       seed: int = BOOTSTRAP_SEED, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of a statistic of n seeds.

    ``stat(idx)`` takes an (R, n) array of seed indices (each row one resample, drawn with
    replacement; the paired figures of a seed stay together) and returns R values.
    """
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(resamples, n))
    vals = np.asarray(stat(idx), dtype=np.float64)
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return (math.nan, math.nan)
    lo, hi = np.quantile(vals, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def decide(lo: float, hi: float, low: float, high: float) -> str:
    """PASS when [lo, hi] lies within [low, high], FAIL when wholly outside, else INCONCLUSIVE."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return INCONCLUSIVE
    if low <= lo and hi <= high:
        return PASS
    if hi < low or lo > high:
        return FAIL
    return INCONCLUSIVE


# -- the verdicts ----------------------------------------------------------------------------------
#: (check, label, tolerance, kind, unit): twin vs PyBullet on a per-seed figure
PAIRED = (
    ("polarization_aligned", "polarization at t=100", "polarization", "absolute", ""),
    ("polarization_steady_mean", "polarization, steady window", "polarization", "absolute", ""),
    ("elongation_steady", "elongation, steady window", "elongation", "relative", ""),
    ("first_arrival_s", "first arrival", "arrival", "relative", " s"),
    ("success", "success rate", "success", "absolute", ""),
    ("mean_path_to_arrival", "path until arrival", "path", "relative", " m"),
    ("nav_mean_speed_m_s", "speed ratio PyBullet/twin", "speed_ratio", "ratio", " m/s"),
)
ARRIVAL_KEYS = ("first_arrival_s", "mean_path_to_arrival")


def _values(runs: list[dict], key: str) -> list:
    out = []
    for s in runs:
        v = s.get(key)
        out.append(None if v is None else float(v))
    return out


def make_verdict(check, label, outcome, line_tail, *, tolerance, kind, twin=None, pybullet=None, statistic=None,
             interval=None, reason=None, n=0) -> dict:
    line = f"{outcome} {label}: {line_tail}"
    return {"check": check, "label": label, "outcome": outcome, "passed": outcome == PASS, "twin": twin,
            "pybullet": pybullet, "difference": statistic, "statistic": statistic,
            "interval": None if interval is None else [float(interval[0]), float(interval[1])],
            "tolerance": tolerance, "kind": kind, "n": n, "reason": reason, "line": line}


def _paired_verdict(check, label, tol_key, kind, unit, twin_runs, pyb_runs, tol) -> dict:
    t = tol[tol_key]
    k_all, p_all = _values(twin_runs, check), _values(pyb_runs, check)
    pairs = [(a, b) for a, b in zip(k_all, p_all) if a is not None and b is not None]
    nk = sum(a is not None for a in k_all)
    npb = sum(b is not None for b in p_all)
    n_seeds = min(len(k_all), len(p_all))
    k_mean = float(np.mean([a for a in k_all if a is not None])) if nk else None
    p_mean = float(np.mean([b for b in p_all if b is not None])) if npb else None
    what = {"absolute": "difference", "relative": "relative difference", "ratio": "ratio"}[kind]
    low, high = (1 - t, 1 + t) if kind == "ratio" else (-t, t)
    tol_text = f"1 ± {fmt_num(t)}" if kind == "ratio" else f"±{fmt_num(t)}"
    common = dict(tolerance=t, kind=kind, twin=k_mean, pybullet=p_mean)
    head = f"twin {fmt_num(k_mean)}{unit if k_mean is not None else ''}, PyBullet {fmt_num(p_mean)}{unit if p_mean is not None else ''}"
    if nk == 0 and npb == 0:
        why = "nobody arrived in either world" if check in ARRIVAL_KEYS else "not measured in either world"
        return make_verdict(check, label, INCONCLUSIVE, f"{why} ({n_seeds} seeds)", reason=why, n=0, **common)
    if (nk >= MIN_SEEDS and npb == 0) or (npb >= MIN_SEEDS and nk == 0):
        missing = "PyBullet" if npb == 0 else "the twin"
        why = (f"{'nobody arrived' if check in ARRIVAL_KEYS else 'not measured'} in {missing} in any seed, "
               f"the other world in {max(nk, npb)} of {n_seeds}")
        return make_verdict(check, label, FAIL, f"{head}; {why}", reason=why, n=0, **common)
    if len(pairs) < MIN_SEEDS:
        why = f"too few seeds with both figures ({len(pairs)} < {MIN_SEEDS}) for a 95% interval"
        return make_verdict(check, label, INCONCLUSIVE, f"{head}; {why}", reason=why, n=len(pairs), **common)
    k = np.array([a for a, _ in pairs])
    p = np.array([b for _, b in pairs])
    if kind == "absolute":
        point = float(p.mean() - k.mean())
        fn = lambda idx: p[idx].mean(axis=1) - k[idx].mean(axis=1)  # noqa: E731
    else:
        if not k.mean() > 0:
            why = f"the twin's mean is {fmt_num(float(k.mean()))}: no relative difference"
            return make_verdict(check, label, INCONCLUSIVE, f"{head}; {why}", reason=why, n=len(pairs), **common)
        off = 0.0 if kind == "ratio" else 1.0
        point = float(p.mean() / k.mean() - off)

        def fn(idx, off=off):
            km = k[idx].mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(km > 0, p[idx].mean(axis=1) / np.where(km > 0, km, 1.0) - off, np.nan)
    lo, hi = bootstrap_interval(fn, len(pairs))
    outcome = decide(lo, hi, low, high)
    rel = {PASS: "within", FAIL: "outside", INCONCLUSIVE: "straddles"}[outcome]
    tail = (f"{head}; {what} {fmt_num(point)} (95% CI {fmt_num(lo)} to {fmt_num(hi)}, {len(pairs)} seeds) "
            f"{rel} {tol_text}")
    return make_verdict(check, label, outcome, tail, statistic=point, interval=(lo, hi), n=len(pairs),
                    reason=None if outcome == PASS else f"{what} {fmt_num(point)} against {tol_text}", **common)


def _threshold_verdict(check, label, values, tol_value, *, at_most: bool, scale: float = 1.0, unit: str = "",
                       pooled: Callable[[np.ndarray], float] | None = None, shown: str = "mean",
                       empty_passes: str | None = None) -> dict:
    """One PyBullet figure against a threshold (``at_most`` or at least ``tol_value x scale``).

    ``values``: one figure per seed (None = not measured), or with ``pooled``, one list per seed
    whose pooled statistic is taken (e.g. a percentile of every impact of every seed).
    """
    bound = float(tol_value) * scale
    side = "<=" if at_most else ">="
    low, high = (-math.inf, bound) if at_most else (bound, math.inf)
    common = dict(tolerance=tol_value, kind="at most" if at_most else "at least")
    seeds = [v for v in values if v is not None]
    limit = f"{side} {fmt_num(bound)}{unit}"
    if len(seeds) < MIN_SEEDS:
        why = f"too few seeds ({len(seeds)} < {MIN_SEEDS}) for a 95% interval"
        if pooled is not None:
            cat = np.concatenate([np.asarray(v, dtype=np.float64) for v in seeds]) if seeds else np.zeros(0)
            got = fmt_num(pooled(cat)) + unit if cat.size else "no contact"
        else:
            got = fmt_num(float(np.mean(seeds))) + unit if seeds else "n/a"
        return make_verdict(check, label, INCONCLUSIVE, f"{shown} {got}; {why} (limit {limit})", reason=why,
                        n=len(seeds), **common)
    if pooled is not None:
        lists = [np.asarray(v, dtype=np.float64) for v in seeds]
        if not sum(a.size for a in lists):
            return make_verdict(check, label, PASS, f"{empty_passes or 'nothing measured'} ({len(seeds)} seeds, limit {limit})",
                            statistic=None, n=len(seeds), **common)
        point = pooled(np.concatenate(lists))

        def fn(idx):
            out = np.empty(idx.shape[0])
            for r in range(idx.shape[0]):
                cat = np.concatenate([lists[i] for i in idx[r]])
                out[r] = pooled(cat) if cat.size else 0.0
            return out
        resamples = min(BOOTSTRAP_RESAMPLES, 1000)
    else:
        a = np.array(seeds, dtype=np.float64)
        point = float(a.mean())
        fn = lambda idx: a[idx].mean(axis=1)  # noqa: E731
        resamples = BOOTSTRAP_RESAMPLES
    lo, hi = bootstrap_interval(fn, len(seeds), resamples=resamples)
    outcome = decide(lo, hi, low, high)
    tail = (f"{shown} {fmt_num(point)}{unit} (95% CI {fmt_num(lo)} to {fmt_num(hi)}, {len(seeds)} seeds), limit {limit}")
    return make_verdict(check, label, outcome, tail, pybullet=point, statistic=point, interval=(lo, hi), n=len(seeds),
                    reason=None if outcome == PASS else f"{shown} {fmt_num(point)}{unit} against {limit}", **common)


def closeness(summary: dict, diameter: float) -> float | None:
    """How close the robots came, in diameters, as the ``min_distance`` verdict judges it: 1 +
    the 5th percentile of the per-period smallest gap between two robots' collision footprints
    over the diameter (``nav_min_gap_p5_m``, :class:`robots.monitors.DistanceMonitor`; for two
    discs exactly their centre distance over the diameter, and right for robots that are not
    round or not centred on their reference point); a summary without gaps (the twin's, or an
    older one) gives the centre distance over the diameter."""
    gap = summary.get("nav_min_gap_p5_m")
    if gap is not None:
        return 1.0 + gap / diameter
    d = summary.get("nav_min_centre_distance_p5_m")
    return None if d is None else d / diameter


def verdicts(runs: dict[str, list[dict]], tol: dict, *, v: float, diameter: float) -> list[dict]:
    """Every verdict of a validation from its per-seed summaries (``runs[world]``, in seed order).

    Args:
        runs: {"kinematic": [...], "pybullet": [...]}, one summary per seed, same seeds in order.
        tol: the tolerances (:data:`DEFAULT_TOLERANCES`' keys).
        v: the scenario speed, m/s (the impact-speed limit is ``tol["impact_speed"] x v``).
        diameter: the robot's body diameter, m (the minimum-distance limit is in diameters).
    """
    k, p = runs["kinematic"], runs["pybullet"]
    out = [_paired_verdict(check, label, tk, kind, unit, k, p, tol) for check, label, tk, kind, unit in PAIRED]
    out.append(_threshold_verdict("contacts_per_robot_minute", "robot-robot contacts per robot-minute, navigating",
                                  _values(p, "nav_contacts_per_robot_minute"), tol["contacts"], at_most=True))
    out.append(_threshold_verdict(
        "impact_speed_p95", "impact speed, 95th percentile", [s.get("nav_impact_speeds_m_s") for s in p],
        tol["impact_speed"], at_most=True, scale=v, unit=" m/s", pooled=lambda a: float(np.quantile(a, 0.95)),
        shown="p95", empty_passes="no robot-robot contact while navigating"))
    out.append(_threshold_verdict(
        "min_centre_distance", "closest robots (5th percentile of the per-period smallest gap between collision "
        "footprints, as 1 + gap / diameter: 1 = touching)", [closeness(s, diameter) for s in p],
        tol["min_distance"], at_most=False, unit=" diameters"))
    out.append(_threshold_verdict("saturated_fraction", "commands beyond the wheel limit (share)",
                                  _values(p, "nav_saturated_fraction"), tol["saturation"], at_most=True))
    # two-sided: |achieved / planned - 1| <= tol, decided on the interval of the ratio itself
    ratios = _values(p, "nav_turn_achieved_over_planned")
    vals = [r for r in ratios if r is not None]
    if len(vals) < MIN_SEEDS:
        why = f"too few seeds ({len(vals)} < {MIN_SEEDS}) for a 95% interval"
        got = fmt_num(float(np.mean(vals))) if vals else "n/a"
        vt = make_verdict("turn_achieved_over_planned", "achieved / planned turn", INCONCLUSIVE,
                      f"mean {got}; {why} (tolerance 1 ± {fmt_num(tol['turn'])})", tolerance=tol["turn"], kind="ratio",
                      pybullet=float(np.mean(vals)) if vals else None, reason=why, n=len(vals))
    else:
        a = np.array(vals)
        lo, hi = bootstrap_interval(lambda idx: a[idx].mean(axis=1), len(vals))
        outcome = decide(lo, hi, 1 - tol["turn"], 1 + tol["turn"])
        rel = {PASS: "within", FAIL: "outside", INCONCLUSIVE: "straddles"}[outcome]
        vt = make_verdict("turn_achieved_over_planned", "achieved / planned turn", outcome,
                      f"mean {fmt_num(float(a.mean()))} (95% CI {fmt_num(lo)} to {fmt_num(hi)}, {len(vals)} seeds) {rel} "
                      f"1 ± {fmt_num(tol['turn'])}", tolerance=tol["turn"], kind="ratio", pybullet=float(a.mean()),
                      statistic=float(a.mean()), interval=(lo, hi), n=len(vals),
                      reason=None if outcome == PASS else f"ratio {fmt_num(float(a.mean()))} against 1 ± {fmt_num(tol['turn'])}")
    out.append(vt)
    out.append(_threshold_verdict("stuck_time_share", "robot time stuck (share)", _values(p, "nav_stuck_time_share"),
                                  tol["stuck"], at_most=True))
    tipped_vals = [s.get("tipped_robots") for s in p]
    tipped = int(sum(x for x in tipped_vals if x is not None))
    measured = sum(x is not None for x in tipped_vals)
    if measured == 0:
        out.append(make_verdict("tipped_robots", "tipped robots", INCONCLUSIVE, "not measured", tolerance=tol["tipped"],
                            kind="count", reason="not measured"))
    else:
        outcome = PASS if tipped <= tol["tipped"] else FAIL
        out.append(make_verdict("tipped_robots", "tipped robots", outcome,
                            f"{tipped} in {measured} seeds (allowed {fmt_num(tol['tipped'])})", tolerance=tol["tipped"],
                            kind="count", pybullet=tipped, statistic=tipped, n=measured,
                            reason=None if outcome == PASS else f"{tipped} tipped"))
    return out


def overall(verdict_list: list[dict]) -> str:
    """FAIL if any verdict fails, else INCONCLUSIVE if any is, else PASS."""
    outcomes = {v["outcome"] for v in verdict_list}
    return FAIL if FAIL in outcomes else (INCONCLUSIVE if INCONCLUSIVE in outcomes else PASS)


# -- calibration (robots.calibrate, when present) ----------------------------------------------------
