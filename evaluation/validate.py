"""Validation of a shared H-matrix on physics: the same policy, scenario and seeds in the
point-agent twin (:class:`pssim.kinematic.KinematicWorld`) and in PyBullet
(:class:`robots.world.PyBulletWorld`), reported side by side, with verdicts that can say
PASS, FAIL or INCONCLUSIVE.

Python use (stable API)::

    from evaluation.validate import validate
    report = validate(policy, "epuck", n=20, seeds=10, out_dir="val", workers=2)
    report["outcome"], report["verdicts"]

Files written into ``out_dir`` (which must be empty or absent unless ``force=True``):
``validation.json`` (the report dict below), ``validation.md`` (a plain-language summary,
tables and verdict lines), ``validation.png`` (both worlds' polarization, elongation and
distance to the target over time, arrivals and the steady window marked),
``timeseries.csv`` (the per-step means over seeds) and ``report.html`` (all of it in one
self-contained page, the video embedded when one is given: :mod:`evaluation.report`).

The scenario must be decidable (:func:`decidable_scenario`): the target lies beyond the start
disc plus the arrival radius, and the run is long enough for the twin to arrive. Its defaults
scale with the robot (:func:`robots.world.robot_scenario` for R0, spacing and arrival radius;
the target distance and the run length from the speed).

Verdicts (:func:`verdicts`), each on per-seed figures paired by seed:

- twin vs PyBullet: polarization, elongation, first arrival, success, path until arrival and
  the speed ratio. The statistic (a difference of means, or a ratio of means minus 1) gets a
  seeded bootstrap 95% interval (resampling seeds, pairs kept together).
- PyBullet only, each against a threshold: robot-robot contacts per robot-minute during
  navigation, the 95th percentile of the relative speed at impact, the 5th percentile of the
  per-period minimum centre distance (in body diameters), commands beyond the wheel limit,
  achieved / planned turn, the share of robot time stuck, and tipped robots (a count).

A verdict is PASS when the whole interval lies inside the tolerance, FAIL when it lies wholly
outside, INCONCLUSIVE when it straddles the boundary, or when it cannot be decided (fewer than
:data:`MIN_SEEDS` seeds, nobody arrived in either world). The run's outcome is FAIL if any
verdict fails (or the robot's calibration fails), else INCONCLUSIVE if any is, else PASS.

The twin runs the same scenario in metres: one step = the control period T, an agent moves
v * T per step, the policy's turns are applied exactly. In PyBullet the same turns are wheel
commands, saturated at the robot's wheel limit (see :mod:`robots.drive`).

Seeds and worlds are jobs of :func:`pssim.runner.run_jobs` (spawned processes, each with its
own PyBullet client); the progress bar counts control steps. The output folder follows
:func:`pssim.fileio.prepare_output_dir` (``--force`` replaces only the files listed in
:data:`FILES`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from pssim.config import ScenarioConfig
from pssim.errors import PssimError
from pssim.fileio import json_default, prepare_output_dir, write_csv
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy, atomic_write_text, utc_now
from pssim.rollout import rollout
from pssim.runner import run_jobs
from robots.monitors import DistanceMonitor, SpeedMonitor, summarize
from robots.physics import PhysicsConfig
from robots.spec import RobotSpec, load_robot, resolve_robot
from robots.world import PyBulletWorld, robot_scenario

log = logging.getLogger(__name__)

FORMAT = "pssim-validation"
VERSION = 2

#: default tolerances of the verdicts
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
    "min_distance": 0.9,    # 5th percentile of the per-period minimum centre distance, at least this x diameter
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
#: the run must be this much longer than the straight-line time of the twin's farthest agent
#: to the arrival circle (alignment and curved paths cost time)
TRAVEL_MARGIN = 1.2
#: default run length: this many times the twin's needed steps (PyBullet robots may be slower)
DEFAULT_LENGTH_FACTOR = 2.0
#: default target: (a, a) with a = max(v x this, sqrt(2) (R0 + arrival radius)); e-puck (3, 3) m
TARGET_SECONDS = 30.0
SHORT_RUN = ("refuse", "extend", "warn")

PASS, FAIL, INCONCLUSIVE = "PASS", "FAIL", "INCONCLUSIVE"
WORLDS = ("kinematic", "pybullet")
#: what validate writes into its folder (``force`` removes these and nothing else)
FILES = ("validation.json", "validation.md", "validation.png", "timeseries.csv", "report.html")
_SERIES = ("polarization", "elongation", "centroid_distance")


class ValidationError(PssimError, ValueError):
    """Bad validation arguments (one-line message)."""


# -- numbers in lines: rounded, never None ------------------------------------------------------
def _num(x, digits: int = 3) -> str:
    """A number for a verdict line: 3 significant digits, 'n/a' for a missing one."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if x == 0:
        return "0"
    s = f"{x:.{digits}g}"
    return s if "e" not in s else f"{x:.{digits}e}"


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * float(x):.0f}%"


# -- the scenario --------------------------------------------------------------------------------
def _ceil_to(x: float, step: float) -> float:
    return round(math.ceil(round(x / step, 6)) * step, 6)


def decidable_scenario(spec: RobotSpec, n: int, *, v: float | None = None, dt: float = 0.1,
                       steps: int | None = None, target: tuple[float, float] | None = None,
                       R0: float | None = None, arrival_radius: float | None = None,
                       min_separation: float | None = None, short_run: str = "refuse"
                       ) -> tuple[ScenarioConfig, dict]:
    """A validation scenario whose verdicts can be decided, and the notes on how it was made.

    Defaults scale with the robot: v, R0, arrival radius and start spacing from
    :func:`robots.world.robot_scenario` (its footprint and top speed); the target at (a, a)
    with a = max(v x 30 s, sqrt(2) (R0 + arrival radius)) rounded up to 5 cm (e-puck: (3, 3) m);
    the run :data:`DEFAULT_LENGTH_FACTOR` times the steps the twin needs, rounded up to 100.

    The twin needs about ``TRAVEL_MARGIN x (|target| + R0 - arrival radius) / v`` seconds for
    its farthest agent to reach the arrival circle. A shorter ``steps`` is refused
    (``short_run="refuse"``), extended to that with a warning (``"extend"``), or kept with a
    warning (``"warn"``: the arrival verdicts will then likely be INCONCLUSIVE).

    Raises:
        ValidationError: a target inside the start disc plus the arrival radius, a run too
            short (with ``"refuse"``), or a bad ``short_run``.
    """
    if short_run not in SHORT_RUN:
        raise ValidationError(f"short_run must be one of {', '.join(SHORT_RUN)}, got {short_run!r}")
    base = robot_scenario(spec, n, v=v, dt=dt, steps=1, target=(0.0, 0.0), R0=R0,
                          arrival_radius=arrival_radius, min_separation=min_separation)
    v, R0, arr = base.v, base.R0, base.arrival_radius
    if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
        raise ValidationError(f"speed must be > 0 m/s, got {v!r}")
    notes: dict[str, Any] = {"target_default": target is None, "steps_default": steps is None}
    if target is None:
        a = _ceil_to(max(v * TARGET_SECONDS, math.sqrt(2) * (R0 + arr)), 0.05)
        target = (a, a)
    target = (float(target[0]), float(target[1]))
    dist = math.hypot(*target)
    if dist <= R0 + arr:
        raise ValidationError(
            f"target ({target[0]:g}, {target[1]:g}) m is {dist:.3g} m from the start centre, within the start disc "
            f"plus the arrival radius ({R0:g} + {arr:.3g} m): robots would start arrived; put it beyond "
            f"{R0 + arr:.3g} m")
    need_s = TRAVEL_MARGIN * (dist + R0 - arr) / v
    need = int(math.ceil(round(need_s / base.dt, 6)))
    notes.update({"target_distance_m": dist, "twin_needs_s": need_s, "twin_needs_steps": need})
    if steps is None:
        steps = int(_ceil_to(DEFAULT_LENGTH_FACTOR * need, 100))
    elif steps < need:
        why = (f"{steps} steps ({steps * base.dt:g} s) are too few for the twin to arrive: its farthest agent is "
               f"{dist + R0 - arr:.3g} m from the arrival circle at {v:g} m/s, which takes about {need} steps "
               f"({need_s:.3g} s, with {TRAVEL_MARGIN - 1:.0%} for turning)")
        if short_run == "refuse":
            raise ValidationError(f"{why}; give --steps >= {need}, or --short-run extend (or warn)")
        if short_run == "extend":
            log.warning("%s: extended to %d steps", why, need)
            notes["short_run"] = f"{why}: extended to {need} steps"
            steps = need
        else:
            log.warning("%s: kept as asked; the arrival figures may be undecidable", why)
            notes["short_run"] = f"{why}: kept as asked, so the arrival figures may be undecidable"
    sc = ScenarioConfig(N=n, R0=R0, target=target, v=v, dt=base.dt, steps=int(steps), arrival_radius=arr,
                        min_separation=base.min_separation)
    return sc, notes


# -- one rollout -----------------------------------------------------------------------------------
class _NavigationSnapshot:
    """Observer: the figures of ``monitors`` at the first arrival, i.e. over the navigation phase.

    After arrival robots crowd the target, so whole-run feasibility, turn, contact and stuck
    figures mostly describe the jam; this snapshot keeps the navigation phase apart.
    """

    def __init__(self, arrival_radius: float, monitors: Callable[[Any], Sequence]):
        self.r2 = arrival_radius ** 2
        self.monitors = monitors
        self.figures: dict | None = None

    def on_reset(self, world, obs) -> None:
        self.figures = None

    def on_step(self, world, obs, states, actions) -> None:
        if self.figures is None:
            d = obs.positions - obs.target[None, :]
            if np.any(d[:, 0] ** 2 + d[:, 1] ** 2 <= self.r2):
                self.figures = summarize(self.monitors(world), world.t)


def _job(job: dict, progress=None) -> dict:
    """One rollout in a worker (plain data in and out; each process has its own PyBullet client).

    ``job``: kind, seed, scenario, policy, robot ({path, overrides}), physics (dicts), steps,
    sigma_deg. ``progress(1)`` after every control step.
    """
    kind, seed, steps, sigma_deg, robot = job["kind"], job["seed"], job["steps"], job["sigma_deg"], job["robot"]
    sc = ScenarioConfig.from_dict(job["scenario"])
    pol = Policy.from_dict(job["policy"], source="policy")
    t0 = time.perf_counter()
    observers: list = []
    if kind == "kinematic":
        world = KinematicWorld(sc)
        twin_monitors = [DistanceMonitor(), SpeedMonitor()]
        observers += twin_monitors
        snap = _NavigationSnapshot(sc.arrival_radius, lambda w: twin_monitors)
    else:
        world = PyBulletWorld(sc, robot["path"], PhysicsConfig.from_dict(job["physics"]),
                              robot_overrides=robot["overrides"])
        snap = _NavigationSnapshot(sc.arrival_radius, lambda w: w.monitors)
    observers.append(snap)
    try:
        res = rollout(world, pol, steps, seed, sigma_deg=sigma_deg, progress=progress, observers=observers)
        summary = res.summary()
        if kind == "pybullet":
            summary.update(world.physics_summary())
            whole = world.physics_summary()
            summary["prepared_changes"] = list(world.prepared.changes)
        else:
            whole = summarize(twin_monitors, world.t)
            summary.update(whole)
        nav = snap.figures if snap.figures is not None else whole
        summary.update({f"nav_{k}": val for k, val in nav.items()})
    finally:
        world.close()
    summary["wall_s"] = time.perf_counter() - t0
    return {"kind": kind, "seed": seed, "summary": summary,
            "series": {k: getattr(res, k).tolist() for k in _SERIES}}


# -- statistics ------------------------------------------------------------------------------------
def _stat(values: list) -> dict:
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
_PAIRED = (
    ("polarization_aligned", "polarization at t=100", "polarization", "absolute", ""),
    ("polarization_steady_mean", "polarization, steady window", "polarization", "absolute", ""),
    ("elongation_steady", "elongation, steady window", "elongation", "relative", ""),
    ("first_arrival_s", "first arrival", "arrival", "relative", " s"),
    ("success", "success rate", "success", "absolute", ""),
    ("mean_path_to_arrival", "path until arrival", "path", "relative", " m"),
    ("nav_mean_speed_m_s", "speed ratio PyBullet/twin", "speed_ratio", "ratio", " m/s"),
)
_ARRIVAL_KEYS = ("first_arrival_s", "mean_path_to_arrival")


def _values(runs: list[dict], key: str) -> list:
    out = []
    for s in runs:
        v = s.get(key)
        out.append(None if v is None else float(v))
    return out


def _verdict(check, label, outcome, line_tail, *, tolerance, kind, twin=None, pybullet=None, statistic=None,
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
    tol_text = f"1 ± {_num(t)}" if kind == "ratio" else f"±{_num(t)}"
    common = dict(tolerance=t, kind=kind, twin=k_mean, pybullet=p_mean)
    head = f"twin {_num(k_mean)}{unit if k_mean is not None else ''}, PyBullet {_num(p_mean)}{unit if p_mean is not None else ''}"
    if nk == 0 and npb == 0:
        why = "nobody arrived in either world" if check in _ARRIVAL_KEYS else "not measured in either world"
        return _verdict(check, label, INCONCLUSIVE, f"{why} ({n_seeds} seeds)", reason=why, n=0, **common)
    if (nk >= MIN_SEEDS and npb == 0) or (npb >= MIN_SEEDS and nk == 0):
        missing = "PyBullet" if npb == 0 else "the twin"
        why = (f"{'nobody arrived' if check in _ARRIVAL_KEYS else 'not measured'} in {missing} in any seed, "
               f"the other world in {max(nk, npb)} of {n_seeds}")
        return _verdict(check, label, FAIL, f"{head}; {why}", reason=why, n=0, **common)
    if len(pairs) < MIN_SEEDS:
        why = f"too few seeds with both figures ({len(pairs)} < {MIN_SEEDS}) for a 95% interval"
        return _verdict(check, label, INCONCLUSIVE, f"{head}; {why}", reason=why, n=len(pairs), **common)
    k = np.array([a for a, _ in pairs])
    p = np.array([b for _, b in pairs])
    if kind == "absolute":
        point = float(p.mean() - k.mean())
        fn = lambda idx: p[idx].mean(axis=1) - k[idx].mean(axis=1)  # noqa: E731
    else:
        if not k.mean() > 0:
            why = f"the twin's mean is {_num(float(k.mean()))}: no relative difference"
            return _verdict(check, label, INCONCLUSIVE, f"{head}; {why}", reason=why, n=len(pairs), **common)
        off = 0.0 if kind == "ratio" else 1.0
        point = float(p.mean() / k.mean() - off)

        def fn(idx, off=off):
            km = k[idx].mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(km > 0, p[idx].mean(axis=1) / np.where(km > 0, km, 1.0) - off, np.nan)
    lo, hi = bootstrap_interval(fn, len(pairs))
    outcome = decide(lo, hi, low, high)
    rel = {PASS: "within", FAIL: "outside", INCONCLUSIVE: "straddles"}[outcome]
    tail = (f"{head}; {what} {_num(point)} (95% CI {_num(lo)} to {_num(hi)}, {len(pairs)} seeds) "
            f"{rel} {tol_text}")
    return _verdict(check, label, outcome, tail, statistic=point, interval=(lo, hi), n=len(pairs),
                    reason=None if outcome == PASS else f"{what} {_num(point)} against {tol_text}", **common)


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
    limit = f"{side} {_num(bound)}{unit}"
    if len(seeds) < MIN_SEEDS:
        why = f"too few seeds ({len(seeds)} < {MIN_SEEDS}) for a 95% interval"
        if pooled is not None:
            cat = np.concatenate([np.asarray(v, dtype=np.float64) for v in seeds]) if seeds else np.zeros(0)
            got = _num(pooled(cat)) + unit if cat.size else "no contact"
        else:
            got = _num(float(np.mean(seeds))) + unit if seeds else "n/a"
        return _verdict(check, label, INCONCLUSIVE, f"{shown} {got}; {why} (limit {limit})", reason=why,
                        n=len(seeds), **common)
    if pooled is not None:
        lists = [np.asarray(v, dtype=np.float64) for v in seeds]
        if not sum(a.size for a in lists):
            return _verdict(check, label, PASS, f"{empty_passes or 'nothing measured'} ({len(seeds)} seeds, limit {limit})",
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
    tail = (f"{shown} {_num(point)}{unit} (95% CI {_num(lo)} to {_num(hi)}, {len(seeds)} seeds), limit {limit}")
    return _verdict(check, label, outcome, tail, pybullet=point, statistic=point, interval=(lo, hi), n=len(seeds),
                    reason=None if outcome == PASS else f"{shown} {_num(point)}{unit} against {limit}", **common)


def verdicts(runs: dict[str, list[dict]], tol: dict, *, v: float, diameter: float) -> list[dict]:
    """Every verdict of a validation from its per-seed summaries (``runs[world]``, in seed order).

    Args:
        runs: {"kinematic": [...], "pybullet": [...]}, one summary per seed, same seeds in order.
        tol: the tolerances (:data:`DEFAULT_TOLERANCES`' keys).
        v: the scenario speed, m/s (the impact-speed limit is ``tol["impact_speed"] x v``).
        diameter: the robot's body diameter, m (the minimum-distance limit is in diameters).
    """
    k, p = runs["kinematic"], runs["pybullet"]
    out = [_paired_verdict(check, label, tk, kind, unit, k, p, tol) for check, label, tk, kind, unit in _PAIRED]
    out.append(_threshold_verdict("contacts_per_robot_minute", "robot-robot contacts per robot-minute, navigating",
                                  _values(p, "nav_contacts_per_robot_minute"), tol["contacts"], at_most=True))
    out.append(_threshold_verdict(
        "impact_speed_p95", "impact speed, 95th percentile", [s.get("nav_impact_speeds_m_s") for s in p],
        tol["impact_speed"], at_most=True, scale=v, unit=" m/s", pooled=lambda a: float(np.quantile(a, 0.95)),
        shown="p95", empty_passes="no robot-robot contact while navigating"))
    out.append(_threshold_verdict(
        "min_centre_distance", "closest robots (5th percentile of the per-period minimum centre distance)",
        [None if s.get("nav_min_centre_distance_p5_m") is None else s["nav_min_centre_distance_p5_m"] / diameter
         for s in p], tol["min_distance"], at_most=False, unit=" diameters"))
    out.append(_threshold_verdict("saturated_fraction", "commands beyond the wheel limit (share)",
                                  _values(p, "nav_saturated_fraction"), tol["saturation"], at_most=True))
    # two-sided: |achieved / planned - 1| <= tol, decided on the interval of the ratio itself
    ratios = _values(p, "nav_turn_achieved_over_planned")
    vals = [r for r in ratios if r is not None]
    if len(vals) < MIN_SEEDS:
        why = f"too few seeds ({len(vals)} < {MIN_SEEDS}) for a 95% interval"
        got = _num(float(np.mean(vals))) if vals else "n/a"
        vt = _verdict("turn_achieved_over_planned", "achieved / planned turn", INCONCLUSIVE,
                      f"mean {got}; {why} (tolerance 1 ± {_num(tol['turn'])})", tolerance=tol["turn"], kind="ratio",
                      pybullet=float(np.mean(vals)) if vals else None, reason=why, n=len(vals))
    else:
        a = np.array(vals)
        lo, hi = bootstrap_interval(lambda idx: a[idx].mean(axis=1), len(vals))
        outcome = decide(lo, hi, 1 - tol["turn"], 1 + tol["turn"])
        rel = {PASS: "within", FAIL: "outside", INCONCLUSIVE: "straddles"}[outcome]
        vt = _verdict("turn_achieved_over_planned", "achieved / planned turn", outcome,
                      f"mean {_num(float(a.mean()))} (95% CI {_num(lo)} to {_num(hi)}, {len(vals)} seeds) {rel} "
                      f"1 ± {_num(tol['turn'])}", tolerance=tol["turn"], kind="ratio", pybullet=float(a.mean()),
                      statistic=float(a.mean()), interval=(lo, hi), n=len(vals),
                      reason=None if outcome == PASS else f"ratio {_num(float(a.mean()))} against 1 ± {_num(tol['turn'])}")
    out.append(vt)
    out.append(_threshold_verdict("stuck_time_share", "robot time stuck (share)", _values(p, "nav_stuck_time_share"),
                                  tol["stuck"], at_most=True))
    tipped_vals = [s.get("tipped_robots") for s in p]
    tipped = int(sum(x for x in tipped_vals if x is not None))
    measured = sum(x is not None for x in tipped_vals)
    if measured == 0:
        out.append(_verdict("tipped_robots", "tipped robots", INCONCLUSIVE, "not measured", tolerance=tol["tipped"],
                            kind="count", reason="not measured"))
    else:
        outcome = PASS if tipped <= tol["tipped"] else FAIL
        out.append(_verdict("tipped_robots", "tipped robots", outcome,
                            f"{tipped} in {measured} seeds (allowed {_num(tol['tipped'])})", tolerance=tol["tipped"],
                            kind="count", pybullet=tipped, statistic=tipped, n=measured,
                            reason=None if outcome == PASS else f"{tipped} tipped"))
    return out


def overall(verdict_list: list[dict]) -> str:
    """FAIL if any verdict fails, else INCONCLUSIVE if any is, else PASS."""
    outcomes = {v["outcome"] for v in verdict_list}
    return FAIL if FAIL in outcomes else (INCONCLUSIVE if INCONCLUSIVE in outcomes else PASS)


# -- calibration (robots.calibrate, when present) ----------------------------------------------------
def _calibration(robot_path, overrides: dict, physics: PhysicsConfig, v: float, dt: float) -> dict | None:
    """The robot's calibration (cached by robots.calibrate), as {verdict, lines, result}; None when
    this tree has no robots.calibrate."""
    try:
        from robots.calibrate import calibrate  # noqa: PLC0415
    except ImportError:
        return None
    robot = load_robot(robot_path, **overrides) if overrides else robot_path
    res = calibrate(robot, physics=physics, v=v, dt=dt, cache=True)
    d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
    verdict = str(d.get("verdict", getattr(res, "verdict", "")) or "").upper()
    lines = getattr(res, "lines", None)
    lines = lines() if callable(lines) else lines
    if not lines:
        lines = [x.get("line") if isinstance(x, dict) else str(x) for x in d.get("verdicts", d.get("lines", []))]
    return {"verdict": verdict, "lines": [str(x) for x in lines if x], "result": d}


# -- validate --------------------------------------------------------------------------------------
def validate(policy: Policy, robot: str | Path | RobotSpec = "epuck", n: int = 20, seeds: int | Sequence[int] = 10,
             steps: int | None = None, out_dir: str | Path | None = None, *, v: float | None = None,
             dt: float = 0.1, R0: float | None = None, target: tuple[float, float] | None = None,
             arrival_radius: float | None = None, min_separation: float | None = None,
             physics: PhysicsConfig | None = None, robot_overrides: dict[str, Any] | None = None,
             sigma_deg: float = 0.0, tolerances: dict[str, float] | None = None, progress: bool = True,
             workers: int = 1, force: bool = False, short_run: str = "refuse", calibrate: bool = True,
             video: str | Path | None = None) -> dict:
    """Run one policy in both worlds on the same scenario and seeds; write and return the report.

    Args:
        policy: the frozen policy (:func:`pssim.policy.load_policy`).
        robot: a shipped robot's name, a path to any differential-drive URDF, or a RobotSpec.
        n: robots (agents).
        seeds: a count S (seeds 0..S-1) or an explicit list of seeds (at least :data:`MIN_SEEDS`
            for a decided verdict).
        steps: control steps per run (None: long enough, see :func:`decidable_scenario`).
        out_dir: folder for validation.json/.md/.png and timeseries.csv; None = write nothing.
        v, dt, R0, target, arrival_radius, min_separation: scenario overrides in metres and
            seconds (defaults: :func:`decidable_scenario`).
        physics: :class:`PhysicsConfig` (default: 240 Hz, physics.md's settings).
        robot_overrides: ``inspect_urdf`` overrides (wheel_radius, track, max_wheel_speed, ...).
        sigma_deg: sensory noise on the perceived angles, degrees (both worlds).
        tolerances: overrides of :data:`DEFAULT_TOLERANCES` (unknown keys are errors).
        progress: show a progress bar on stderr.
        workers: processes (each with its own PyBullet client); seeds and worlds run in parallel.
        force: allow a non-empty out_dir: a pssim folder's validation files are replaced; in a
            folder of yours pssim writes beside your files and refuses if one has a name it writes.
        short_run: what to do with ``steps`` too few for the twin to arrive: "refuse", "extend", "warn".
        calibrate: run :func:`robots.calibrate.calibrate` first (cached) when this tree has it;
            a calibration FAIL makes the validation FAIL.
        video: a video of the run (the demo's side-by-side) for report.html: embedded when small
            enough, else linked (:mod:`evaluation.report`).

    Returns:
        The report: ``format``, ``version``, ``created``, ``robot`` (RobotSpec dict, ``urdf`` =
        the user's file), ``scenario``, ``scenario_notes``, ``physics``, ``policy``, ``seeds``,
        ``steps``, ``runs`` ({world: [per-seed summary]}), ``aggregate`` ({world: {metric:
        {mean, std (ddof=1), median, min, max, n, values}}}), ``verdicts`` (list of {check,
        label, outcome, passed, twin, pybullet, statistic, interval, tolerance, kind, reason,
        line}), ``outcome`` (PASS/FAIL/INCONCLUSIVE), ``passed`` (outcome == PASS),
        ``summary`` (the plain-language paragraph), ``calibration``, ``prepared_changes``,
        ``files`` and ``wall_s``. Times are in seconds, lengths in metres.

    Raises:
        RobotError, ValidationError: bad robot, scenario or arguments (one-line messages).
    """
    t_start = time.perf_counter()
    tol = dict(DEFAULT_TOLERANCES)
    for key, val in (tolerances or {}).items():
        if key not in tol:
            raise ValidationError(f"unknown tolerance {key!r}; known: {', '.join(tol)}")
        if val is None:
            continue
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val >= 0 and math.isfinite(val)):
            raise ValidationError(f"tolerance {key} must be a number >= 0, got {val!r}")
        tol[key] = val
    seed_list = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 for s in seed_list) or len(set(seed_list)) != len(seed_list):
        raise ValidationError("seeds must be a positive count or a list of distinct non-negative seeds")
    if steps is not None and not (isinstance(steps, int) and steps >= 1):
        raise ValidationError(f"steps must be a positive integer, got {steps!r}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValidationError(f"workers must be a positive integer, got {workers!r}")
    overrides = dict(robot_overrides or {})
    if isinstance(robot, RobotSpec):
        spec, robot_path, user_file = robot, robot.urdf, robot.urdf
    else:
        spec = load_robot(robot, **overrides)
        robot_path = str(robot)
        user_file = str(resolve_robot(robot))
    if not isinstance(n, int) or n < 2:
        raise ValidationError(f"n must be an integer >= 2, got {n!r}")
    if policy.k >= n:
        raise ValidationError(f"the policy looks at k = {policy.k} neighbours: n must be larger than {policy.k}")
    scenario, notes = decidable_scenario(spec, n, v=v, dt=dt, steps=steps, target=target, R0=R0,
                                         arrival_radius=arrival_radius, min_separation=min_separation,
                                         short_run=short_run)
    steps = scenario.steps
    physics = physics or PhysicsConfig()
    # fail fast, in this process, on a scenario the robot cannot drive
    probe = PyBulletWorld(scenario, robot_path, physics, robot_overrides=overrides)
    prepared_changes = list(probe.prepared.changes)
    world_spec = probe.spec
    probe.close()
    out = None
    if out_dir is not None:
        out = prepare_output_dir(out_dir, force, ValidationError, command="validate", owned=FILES)
    calib = _calibration(robot_path if not isinstance(robot, RobotSpec) else robot, overrides, physics,
                         scenario.v, scenario.dt) if calibrate else None

    sc_dict = scenario.to_dict()
    ph_dict = physics.to_dict()
    pol_dict = policy.to_dict()
    rob = {"path": robot_path, "overrides": overrides}
    jobs = [{"kind": kind, "seed": s, "scenario": sc_dict, "policy": pol_dict, "robot": rob, "physics": ph_dict,
             "steps": steps, "sigma_deg": sigma_deg} for s in seed_list for kind in ("pybullet", "kinematic")]
    results: list[dict] = run_jobs(_job, jobs, workers=workers, desc=f"validate {world_spec.name}", unit="step",
                                   progress=progress, total=len(jobs) * steps, report=True)

    runs: dict[str, list] = {w: [] for w in WORLDS}
    series = {w: {k: [] for k in _SERIES} for w in WORLDS}
    for r in sorted(results, key=lambda r: (r["kind"], r["seed"])):
        s = r["summary"]
        for key in ("first_arrival", "last_arrival"):
            s[f"{key}_s"] = None if s.get(key) is None else s[key] * scenario.dt
        s["success"] = float(bool(s.get("success")))
        s["mean_path_length_m"] = s.get("mean_path_length")
        runs[r["kind"]].append(s)
        for k in _SERIES:
            series[r["kind"]][k].append(r["series"][k])
    agg: dict[str, dict] = {w: {} for w in WORLDS}
    for w in WORLDS:
        for key, _, _ in _COMPARED:
            agg[w][key] = _stat([s.get(key) for s in runs[w]])
        for key in ("wall_s", "nav_mean_speed_m_s", "nav_min_centre_distance_p5_m", "min_centre_distance_min_m"):
            agg[w][key] = _stat([s.get(key) for s in runs[w]])
    for key, _ in _PHYSICS:
        agg["pybullet"][key] = _stat([s.get(key) for s in runs["pybullet"]])
        agg["pybullet"][f"nav_{key}"] = _stat([s.get(f"nav_{key}") for s in runs["pybullet"]])
    diameter = 2 * world_spec.footprint_radius
    vlist = verdicts(runs, tol, v=scenario.v, diameter=diameter)
    if calib is not None:
        cv = calib["verdict"]
        outcome = FAIL if cv == FAIL else PASS
        bad = [ln for ln in calib["lines"] if ln.split(" ", 1)[0] in (FAIL, "WARN")]
        tail = f"{cv or 'n/a'}" + (f"; {'; '.join(bad)}" if bad else f" ({len(calib['lines'])} checks, see the report)")
        vlist.insert(0, _verdict("calibration", "robot calibration", outcome, tail, tolerance=None, kind="calibration",
                                 reason=None if outcome == PASS else "; ".join(
                                     ln for ln in calib["lines"] if ln.startswith(FAIL))))
    user_robot = dict(world_spec.to_dict())
    user_robot["urdf"] = user_file
    report = {
        "format": FORMAT, "version": VERSION, "created": utc_now(),
        "robot": user_robot, "robot_argument": robot_path if not isinstance(robot, RobotSpec) else user_file,
        "scenario": sc_dict, "scenario_notes": notes, "physics": ph_dict,
        "policy": {"k": policy.k, "m": policy.m, "dtheta_deg": policy.dtheta_deg, "theta_th_deg": policy.theta_th_deg,
                   "provenance": policy.provenance},
        "sigma_deg": sigma_deg, "seeds": seed_list, "steps": steps, "workers": workers,
        "max_turn_per_period_deg": math.degrees(world_spec.max_turn_per_period(scenario.v, scenario.dt)),
        "largest_commanded_turn_deg": (policy.m - 1) / 2 * policy.dtheta_deg,
        "diameter_m": diameter,
        "tolerances": tol, "min_seeds": MIN_SEEDS,
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "level": 0.95},
        "runs": runs, "aggregate": agg, "verdicts": vlist, "calibration": calib,
        "outcome": overall(vlist), "prepared_changes": prepared_changes,
        "files": {}, "wall_s": None,
    }
    report["passed"] = report["outcome"] == PASS
    report["summary"] = explain(report)
    report["wall_s"] = time.perf_counter() - t_start
    if out is not None:
        files = {"json": out / "validation.json", "markdown": out / "validation.md",
                 "png": out / "validation.png", "csv": out / "timeseries.csv"}
        report["files"] = {k: str(v) for k, v in files.items()}
        means = {w: {k: np.mean(np.array(series[w][k]), axis=0) for k in _SERIES} for w in WORLDS}
        _write_csv(files["csv"], means, scenario.dt)
        try:
            _write_png(files["png"], series, runs, scenario.dt, world_spec.name)
        except ImportError:  # matplotlib is optional
            log.warning("matplotlib is not installed: no validation.png")
            report["files"].pop("png")
        atomic_write_text(files["markdown"], markdown_report(report))
        from .report import write_validation_report  # noqa: PLC0415

        report["files"]["html"] = str(write_validation_report(report, out, png=report["files"].get("png"),
                                                              video=video))
        atomic_write_text(files["json"], json.dumps(report, indent=1, default=json_default) + "\n")
    return report


_COMPARED = (  # (key in summaries, label, unit)
    ("polarization_aligned", "polarization at t=100", ""),
    ("polarization_steady_mean", "polarization, steady window mean", ""),
    ("elongation_steady", "elongation, steady-window median", ""),
    ("elongation_peak", "elongation, peak before first arrival", ""),
    ("first_arrival_s", "first arrival", "s"),
    ("last_arrival_s", "last arrival (all arrived)", "s"),
    ("arrived_fraction", "arrived fraction", ""),
    ("success", "success rate", ""),
    ("mean_path_to_arrival", "mean path until arrival", "m"),
    ("mean_path_length", "mean path length, whole run", "m"),
    ("final_centroid_distance", "final centroid distance to target", "m"),
)
_PHYSICS = (
    ("contacts_per_robot_minute", "robot-robot contacts per robot-minute"),
    ("impact_speed_median_m_s", "impact speed, median (m/s)"),
    ("impact_speed_p95_m_s", "impact speed, 95th percentile (m/s)"),
    ("min_centre_distance_min_m", "minimum centre distance, smallest (m)"),
    ("min_centre_distance_p5_m", "minimum centre distance, 5th percentile (m)"),
    ("min_centre_distance_median_m", "minimum centre distance, median (m)"),
    ("mean_speed_m_s", "mean forward speed (m/s)"),
    ("saturated_fraction", "commands at the wheel limit (share)"),
    ("turn_achieved_over_commanded", "achieved / commanded turn"),
    ("turn_planned_over_commanded", "saturated (planned) / commanded turn"),
    ("turn_achieved_over_planned", "achieved / planned turn"),
    ("feasible_turn_achieved_over_commanded", "achieved / commanded turn, feasible commands"),
    ("stuck_time_share", "robot time stuck (share)"),
    ("tipped_robots", "tipped robots"),
    ("stuck_robots", "robots stuck at least once"),
)


# -- the plain-language paragraph --------------------------------------------------------------------
def explain(report: dict) -> str:
    """The opening paragraph of validation.md: what held, what did not, and the likely cause.

    Causes are named in the order in which one leads to the next: a robot model that does not
    turn as planned (track, wheel radius), commands beyond the wheel limit, the speed lost to
    them, contacts and stuck robots, and only then the swarm figures they move.
    """
    by = {v["check"]: v for v in report["verdicts"]}
    agg = report["aggregate"]
    name = report["robot"]["name"]
    outcome = report["outcome"]
    counts = {o: sum(v["outcome"] == o for v in report["verdicts"]) for o in (PASS, FAIL, INCONCLUSIVE)}
    n_seeds = len(report["seeds"])
    parts = [f"Verdict: {outcome} ({counts[PASS]} checks passed, {counts[FAIL]} failed, "
             f"{counts[INCONCLUSIVE]} inconclusive, {n_seeds} seeds)."]

    def pmean(key):
        st = agg["pybullet"].get(key) or {}
        return st.get("mean")

    def out(check):
        return by.get(check, {}).get("outcome")

    causes: list[str] = []
    cal = report.get("calibration")
    if cal and cal.get("verdict") == FAIL:
        failing = [ln.split(" ", 1)[1] for ln in cal.get("lines", []) if ln.startswith(FAIL)]
        causes.append(f"the {name} alone failed its calibration ({'; '.join(failing) or 'see below'}): it does not "
                      "drive as its file says, so the swarm figures below rest on a robot model that is off")
    turn = pmean("nav_turn_achieved_over_planned")
    contacts_fail = out("contacts_per_robot_minute") == FAIL or out("impact_speed_p95") == FAIL
    turn_fail = out("turn_achieved_over_planned") == FAIL and turn is not None
    contact_text = None
    if contacts_fail:
        c = pmean("nav_contacts_per_robot_minute")
        imp = by.get("impact_speed_p95", {}).get("statistic")
        contact_text = (f"robots touched each other {_num(c)} times per robot-minute while navigating"
                        + (f", at up to {_num(imp)} m/s (95th percentile)" if imp is not None else "")
                        + ": the twin's point agents pass through one another, robots cannot")
    # a turn larger than planned cannot come from pushing: the robot model is off; a smaller one
    # with failing contacts is most likely the pushing
    if turn_fail and turn < 1 and contact_text:
        causes.append(contact_text + f", and pushing bent their turns to {turn:.2f}x the planned turn")
        contact_text = None
    elif turn_fail:
        causes.append(f"the robots turned {turn:.2f}x the turn their wheel commands planned: the drive's robot "
                      f"model (track {report['robot']['track'] * 1000:.1f} mm, wheel radius "
                      f"{report['robot']['wheel_radius'] * 1000:.1f} mm) does not match how the body moves; check the "
                      "track and wheel radius (pssim robots calibrate)")
    sat = pmean("nav_saturated_fraction")
    ratio_v = by.get("nav_mean_speed_m_s", {}).get("statistic")
    arr_v = by.get("first_arrival_s", {})
    slow = out("nav_mean_speed_m_s") in (FAIL, INCONCLUSIVE) and ratio_v is not None and ratio_v < 1
    if sat is not None and out("saturated_fraction") == FAIL:
        s = (f"{sat:.0%} of commands exceeded the {name}'s wheel limit (it turns at most "
             f"{report['max_turn_per_period_deg']:.3g} deg per period at {report['scenario']['v']:g} m/s; the policy "
             f"asks up to {report['largest_commanded_turn_deg']:g} deg)")
        if slow:
            how = ("keeping the curvature" if report["physics"].get("saturation") == "curvature" else "clipping the wheels")
            s += f"; {how} slowed the robots to {ratio_v:.0%} of the twin's speed"
        if arr_v.get("twin") and arr_v.get("pybullet") and arr_v["pybullet"] > arr_v["twin"] * (1 + 0.05):
            s += f", so the first arrival came {arr_v['pybullet'] / arr_v['twin']:.2g}x later"
        causes.append(s)
        slow = False
    if contact_text:
        causes.append(contact_text)
    if slow:
        causes.append(f"the robots drove at {ratio_v:.0%} of the twin's speed"
                      + (" (pushing in contacts)" if contacts_fail else " (motor effort, slip or crowding)"))
    if out("stuck_time_share") == FAIL:
        causes.append(f"robots spent {_pct(pmean('nav_stuck_time_share'))} of the navigation stuck")
    if out("tipped_robots") == FAIL:
        causes.append(f"{by['tipped_robots'].get('pybullet')} robots tipped over")
    if causes:
        parts.append("Dominant cause: " + causes[0] + ".")
        if len(causes) > 1:
            parts.append("Also: " + "; ".join(causes[1:]) + ".")
    nobody = all(by.get(c, {}).get("reason") == "nobody arrived in either world" for c in _ARRIVAL_KEYS)
    if nobody:
        sc = report["scenario"]
        need = report.get("scenario_notes", {}).get("twin_needs_steps")
        parts.append(f"Nobody arrived in either world within {report['steps']} steps ({report['steps'] * sc['dt']:g} s), "
                     "so the arrival figures cannot be decided" + (f"; the twin needs about {need} steps" if need else "")
                     + ".")
    if n_seeds < MIN_SEEDS:
        parts.append(f"With {n_seeds} seed{'s' if n_seeds != 1 else ''} there is no 95% interval (at least "
                     f"{MIN_SEEDS} are needed), so most checks are INCONCLUSIVE; run more seeds.")
    swarm = [c for c, *_ in _PAIRED if c != "nav_mean_speed_m_s"]
    held = [by[c]["label"] for c in swarm if out(c) == PASS]
    failed = [by[c]["label"] for c in swarm if out(c) == FAIL]
    open_ = [by[c]["label"] for c in swarm if out(c) == INCONCLUSIVE]
    if held:
        parts.append("The swarm figures that held (the interval inside the tolerance): " + ", ".join(held) + ".")
    if failed:
        parts.append("Differing beyond the tolerance: " + ", ".join(failed) + ".")
    if open_ and n_seeds >= MIN_SEEDS:
        parts.append("Undecided (the interval straddles the tolerance, or not measurable): " + ", ".join(open_) + ".")
    if not causes and outcome == PASS:
        parts.append(f"The {name} executes the policy as the twin does: commands beyond the wheel limit "
                     f"{_pct(sat)}, speed {_pct(ratio_v)} of the twin's, contacts "
                     f"{_num(pmean('nav_contacts_per_robot_minute'))} per robot-minute while navigating.")
    if report.get("scenario_notes", {}).get("short_run"):
        parts.append("Run length: " + report["scenario_notes"]["short_run"] + ".")
    return " ".join(parts)


# -- files -------------------------------------------------------------------------------------------
def _fmt(st: dict, unit: str = "") -> str:
    if st is None or st.get("mean") is None:
        return "n/a"
    u = f" {unit}" if unit else ""
    if st.get("std") is None:
        return f"{_num(st['mean'], 4)}{u} (1 seed)"
    return f"{_num(st['mean'], 4)} ± {_num(st['std'], 2)}{u} (median {_num(st['median'])}, {_num(st['min'])}-{_num(st['max'])})"


def markdown_report(report: dict) -> str:
    """The Markdown text of a validation report."""
    r, sc, agg = report["robot"], report["scenario"], report["aggregate"]
    lines = [f"# Validation of a shared H-matrix on `{r['name']}`: point agents vs PyBullet", "",
             f"**{report['outcome']}.** {report.get('summary', '')}", ""]
    lines += [
        f"- Robot: `{report['robot_argument']}` ({r['urdf']}): wheel radius {r['wheel_radius'] * 1000:.1f} mm, track "
        f"{r['track'] * 1000:.1f} mm, top speed {r['max_speed']:.4g} m/s, motor effort {r['max_effort']:g} N m, "
        f"footprint radius {r['footprint_radius'] * 1000:.1f} mm.",
        f"- Scenario: N = {sc['N']}, start disc R0 = {sc['R0']:g} m (min separation {sc['min_separation']:.3g} m), "
        f"target ({sc['target'][0]:g}, {sc['target'][1]:g}) m, v = {sc['v']:g} m/s, T = {sc['dt']:g} s, "
        f"{report['steps']} steps ({report['steps'] * sc['dt']:g} s; the twin needs about "
        f"{report['scenario_notes'].get('twin_needs_steps', 'n/a')}), arrival radius {sc['arrival_radius']:.3g} m.",
        f"- Policy: m = {report['policy']['m']}, dtheta = {report['policy']['dtheta_deg']:g} deg, k = "
        f"{report['policy']['k']}; largest commanded turn {report['largest_commanded_turn_deg']:g} deg per period, "
        f"the robot's largest at v: {report['max_turn_per_period_deg']:.3g} deg.",
        f"- Physics: {1 / report['physics']['timestep']:g} Hz, {report['physics']['solver_iterations']} solver "
        f"iterations, saturation `{report['physics']['saturation']}`.",
        f"- Seeds: {report['seeds']}; sensory noise {report['sigma_deg']:g} deg. Intervals: percentile bootstrap, "
        f"{report['bootstrap']['resamples']} resamples of the seeds (paired), seed {report['bootstrap']['seed']}; "
        f"fewer than {report['min_seeds']} seeds give INCONCLUSIVE.", "",
        "## Verdicts", "",
        "PASS: the 95% interval lies inside the tolerance; FAIL: wholly outside; INCONCLUSIVE: it straddles "
        "the tolerance, or the figure cannot be decided.", "",
    ]
    lines += [f"- {v['line']}" for v in report["verdicts"]]
    cal = report.get("calibration")
    if cal:
        lines += ["", f"## Calibration of the robot ({cal.get('verdict') or 'n/a'})", ""]
        lines += [f"- {ln}" for ln in cal.get("lines", [])]
    lines += ["", "## Side by side (mean ± sample sd over seeds, median and range)", "",
              "| metric | point agents | PyBullet |", "|---|---|---|"]
    for key, label, unit in _COMPARED:
        lines.append(f"| {label} | {_fmt(agg['kinematic'].get(key), unit)} | {_fmt(agg['pybullet'].get(key), unit)} |")
    lines.append(f"| mean forward speed, navigating | {_fmt(agg['kinematic'].get('nav_mean_speed_m_s'), 'm/s')} | "
                 f"{_fmt(agg['pybullet'].get('nav_mean_speed_m_s'), 'm/s')} |")
    lines.append(f"| closest pair, 5th percentile, navigating | "
                 f"{_fmt(agg['kinematic'].get('nav_min_centre_distance_p5_m'), 'm')} | "
                 f"{_fmt(agg['pybullet'].get('nav_min_centre_distance_p5_m'), 'm')} |")
    lines += ["", "## Physics only", "",
              "| metric | PyBullet, navigation (until the first arrival) | PyBullet, whole run |", "|---|---|---|"]
    for key, label in _PHYSICS:
        lines.append(f"| {label} | {_fmt(agg['pybullet'].get('nav_' + key))} | {_fmt(agg['pybullet'].get(key))} |")
    lines.append(f"| wall time per seed, s | | {_fmt(agg['pybullet'].get('wall_s'))} |")
    lines += ["", "Tolerances: " + ", ".join(f"{k} {_num(v)}" for k, v in report["tolerances"].items()) + "."]
    if report["prepared_changes"]:
        lines += ["", "## Changes made to load the URDF (a prepared copy; the file itself is untouched)", ""]
        lines += [f"- {c}" for c in report["prepared_changes"]]
    lines += ["", "Contacts: a robot pair touching at the end of a period but not at the end of the previous "
              "one is one contact; per robot-minute counts both robots; impact speed is the two bodies' relative "
              "base velocity at the end of the period before. Closest robots: the smallest centre distance of any "
              "pair, every period, in body diameters. Feasibility: the share of commands whose outer wheel exceeded "
              "the wheel limit, and the simulated heading change summed along each command over the planned "
              "(saturated) one. Stuck: robot-periods in which a robot covered less than a tenth of the commanded "
              "distance over the stuck window, over all robot-periods.", ""]
    return "\n".join(lines)


def _write_csv(path: Path, means: dict, dt: float) -> None:
    n = len(means["kinematic"]["polarization"])
    write_csv(path, ([i, f"{i * dt:.6g}"] + [f"{means[wld][k][i]:.6g}" for wld in WORLDS for k in _SERIES]
                     for i in range(n)),
              ["step", "time_s"] + [f"{wld}_{k}" for wld in WORLDS for k in _SERIES])


def _median_or_none(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def _write_png(path: Path, series: dict, runs: dict, dt: float, name: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8.6), sharex=True)
    colours = {"kinematic": "tab:blue", "pybullet": "tab:red"}
    labels = {"kinematic": "point agents (twin)", "pybullet": f"PyBullet ({name})"}
    first = {w: _median_or_none([s.get("first_arrival_s") for s in runs[w]]) for w in WORLDS}
    windows = [s.get("steady_window") for s in runs["kinematic"] if s.get("steady_window")]
    steady = (float(np.median([w[0] for w in windows])) * dt, float(np.median([w[1] for w in windows])) * dt) \
        if windows else None
    for ax, key, ylabel in zip(axes, _SERIES, ("polarization", "elongation ratio", "centroid distance to target (m)")):
        if steady is not None:
            ax.axvspan(*steady, color="0.85", alpha=0.6, lw=0, label="steady window (twin, median)")
        for w in WORLDS:
            arr = np.array(series[w][key])
            t = np.arange(arr.shape[1]) * dt
            for row in arr:
                ax.plot(t, row, color=colours[w], alpha=0.15, lw=0.6)
            ax.plot(t, arr.mean(axis=0), color=colours[w], lw=1.6, label=f"{labels[w]}, mean over seeds")
            if first[w] is not None:
                ax.axvline(first[w], color=colours[w], ls="--", lw=1.0,
                           label=f"first arrival, {labels[w]} (median {first[w]:.0f} s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[-1].set_xlabel("time (s)")
    handles, labs = axes[0].get_legend_handles_labels()
    fig.suptitle(f"Same policy, scenario and seeds: point agents vs PyBullet {name}")
    # the legend sits below the axes, off the data
    fig.legend(handles, labs, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


__all__ = ["validate", "verdicts", "decidable_scenario", "bootstrap_interval", "decide", "overall", "explain",
           "markdown_report", "DEFAULT_TOLERANCES", "MIN_SEEDS", "ValidationError", "PASS", "FAIL", "INCONCLUSIVE"]
