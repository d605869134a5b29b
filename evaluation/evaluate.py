"""Frozen-H evaluation over many seeds in the point-agent world (``pssim evaluate``).

Writes into the output folder:
    timeseries.csv   step, then mean/min/max over seeds of polarization, elongation,
                     centroid distance
    per_seed.csv     one summary row per seed
    summary.json     the aggregate (success rate, arrivals, steady and peak elongation...)
    polarization_elongation.png, trajectories.png   (with matplotlib installed)

``pssim rank`` (:func:`rank_training`, :func:`rank_policies`) writes ranking.csv and
ranking.json. Both prepare their folder with :func:`pssim.fileio.prepare_output_dir` and run
their rollouts with :func:`pssim.runner.run_jobs`.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.errors import PssimError
from pssim.fileio import prepare_output_dir, write_csv
from pssim.kinematic import KinematicWorld
from pssim.perception import make_perception
from pssim.fileio import atomic_write_text
from pssim.policy import Policy
from pssim.rollout import RolloutResult, rollout
from pssim.runner import run_jobs

from .experiments.common import ExperimentError
from .experiments.settings import RunSettings, settings_from

log = logging.getLogger(__name__)


class EvaluationError(PssimError, ValueError):
    """Bad evaluation or ranking input, or an output folder in the way (one-line message)."""


#: what evaluate and rank write into their folders (``--force`` removes these and nothing else)
EVALUATE_FILES = ("timeseries.csv", "per_seed.csv", "summary.json", "polarization_elongation.png", "trajectories.png")
RANK_FILES = ("ranking.csv", "ranking.json")


def _one(args) -> RolloutResult:
    """One rollout of evaluate or rank: in the fused kernel without a perception model or arena
    (:func:`pssim.rollout.fast_path_refusal`), else through the World interface; equal results."""
    policy_dict, scenario_dict, steps, seed, sigma, every, *extra = args
    policy = Policy.from_dict(policy_dict)
    sc = ScenarioConfig.from_dict(scenario_dict)
    perception, arena, actuation, faults = (extra + [None] * 4)[:4]  # docs/model.md 16, physics.md 17 (None: none)
    world = KinematicWorld(sc, perception=make_perception(perception and PerceptionConfig.from_dict(perception),
                                                          policy.k),
                           arena=arena and ArenaConfig.from_dict(arena),
                           actuation=actuation and ActuationConfig.from_dict(actuation),
                           faults=faults and FaultConfig.from_dict(faults))
    return rollout(world, policy, steps, seed, sigma_deg=sigma, record_positions_every=every)


def _nanstat(values: list, fn) -> float | None:
    vals = [v for v in values if v is not None]
    return float(fn(vals)) if vals else None


def aggregate(results: list[RolloutResult]) -> dict[str, Any]:
    """Aggregate per-seed summaries: means, spreads, success rate."""
    sums = [r.summary() for r in results]
    keys = ["polarization_aligned", "polarization_steady_mean", "polarization_final", "elongation_steady",
            "elongation_peak", "first_arrival", "last_arrival", "arrived_fraction", "mean_path_length",
            "mean_path_to_arrival"]
    agg: dict[str, Any] = {"seeds": [s["seed"] for s in sums], "n_seeds": len(sums),
                           "success_rate": float(np.mean([s["success"] for s in sums]))}
    for k in keys:
        vals = [s.get(k) for s in sums]
        agg[k] = {"mean": _nanstat(vals, np.mean), "median": _nanstat(vals, np.median),
                  "min": _nanstat(vals, np.min), "max": _nanstat(vals, np.max),
                  "n": sum(v is not None for v in vals)}
    return agg


def _check_fits(policy: Policy, scenario: ScenarioConfig) -> None:
    if policy.k >= scenario.N:
        raise EvaluationError(f"the policy uses k = {policy.k} neighbours, more than N - 1 = {scenario.N - 1}")


def evaluate_policy(policy: Policy, scenario: ScenarioConfig, seeds: int | list[int], steps: int, out: str | Path,
                    *, sigma_deg: float = 0.0, record_every: int = 10, perception: PerceptionConfig | None = None,
                    arena: ArenaConfig | None = None, actuation: ActuationConfig | None = None,
                    faults: FaultConfig | None = None, **options: Any) -> dict[str, Any]:
    """Run ``seeds`` frozen rollouts and write the time series, summaries and figures into ``out``.

    ``perception`` and ``arena`` (docs/model.md, section 16; None or the defaults: the paper's
    exact perception in an empty plane), ``actuation`` and ``faults`` (docs/physics.md, section
    17: in the point world the wheel gain and radius noise, the speed drop and the faults act;
    torque, mass and friction act in PyBullet only) are checked against the scenario first.

    ``options``, how it runs, are fields of :class:`evaluation.experiments.RunSettings`, checked
    there: ``first_seed`` (default 0: seeds ``first_seed`` .. ``first_seed + seeds - 1`` when
    ``seeds`` is a count), ``workers`` (1), ``scheduler`` (as in :func:`pssim.runner.run_jobs`),
    ``progress`` (True), ``figures`` (True) and ``force``: ``out`` must be new or empty, or a
    pssim output folder with ``force`` (:func:`pssim.fileio.prepare_output_dir`).
    """
    run = _evaluate_settings(seeds, steps, options)
    _check_fits(policy, scenario)
    perception, arena = perception or PerceptionConfig(), arena or ArenaConfig()
    actuation, faults = actuation or ActuationConfig(), faults or FaultConfig()
    for part in (perception, arena, actuation, faults):
        part.check_scenario(scenario)
    nominal = (perception == PerceptionConfig() and arena == ArenaConfig() and actuation == ActuationConfig()
               and faults == FaultConfig())
    extra = [] if nominal else [perception.to_dict(), arena.to_dict(), actuation.to_dict(), faults.to_dict()]
    out = prepare_output_dir(out, run.force, EvaluationError, command="evaluate", owned=EVALUATE_FILES)
    scen = scenario.to_dict()
    jobs = [(policy.to_dict(), scen, run.steps, s, sigma_deg, record_every, *extra) for s in run.seed_list]
    results: list[RolloutResult] = run_jobs(_one, jobs, **run.jobs_options(), desc="evaluate", unit="seed")
    write_timeseries(results, out / "timeseries.csv")
    per_seed = [r.summary() for r in results]
    write_csv(out / "per_seed.csv", per_seed)
    agg = aggregate(results)
    summary = {"policy": policy.provenance.get("source", None), "scenario": scen, "steps": run.steps,
               "sigma_deg": sigma_deg, **agg, "per_seed": per_seed, "files": {}}
    if extra:
        summary["perception"], summary["arena"], summary["actuation"], summary["faults"] = extra
    summary["files"] = {"timeseries": "timeseries.csv", "per_seed": "per_seed.csv"}
    if run.figures:
        summary["files"].update(_figures(results, scenario, out))
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary


def _evaluate_settings(seeds: int | list[int], steps: int, options: dict[str, Any]) -> RunSettings:
    """The run of :func:`evaluate_policy`: ``seeds`` and ``steps`` with ``options`` laid over them
    (first seed 0 unless given; no N, the scenario's); a bad value is one EvaluationError line."""
    if "N" in options:
        raise TypeError("evaluate_policy() got an unexpected keyword argument 'N' (the scenario sets N)")
    try:
        default = RunSettings(seeds=seeds, first_seed=0, steps=steps)
        return settings_from("evaluate_policy", options, None, default)[0]
    except ExperimentError as exc:
        raise EvaluationError(str(exc)) from None


def _figures(results: list[RolloutResult], scenario: ScenarioConfig, out: Path) -> dict[str, str]:
    """The time-series and trajectory PNGs (none without matplotlib); their names for the summary."""
    try:
        from .figures import plot_timeseries, plot_trajectories
    except ImportError:  # pragma: no cover - matplotlib missing
        log.warning("matplotlib is not installed: no figures (pip install pssim[figures])")
        return {}
    plot_timeseries(results, out / "polarization_elongation.png")
    plot_trajectories(results[0], scenario, out / "trajectories.png")
    return {"timeseries_png": "polarization_elongation.png", "trajectories_png": "trajectories.png"}


def write_timeseries(results: list[RolloutResult], path: Path) -> None:
    steps = min(len(r.t) for r in results)
    cols = {"polarization": np.array([r.polarization[:steps] for r in results]),
            "elongation": np.array([r.elongation[:steps] for r in results]),
            "centroid_distance": np.array([r.centroid_distance[:steps] for r in results])}
    header = ["step"]
    for name in cols:
        header += [f"{name}_mean", f"{name}_min", f"{name}_max"]
    # per step over seeds, one numpy call per column (a loop over steps cost about 1 s at 10,000
    # steps); each step's seeds as one contiguous row, so the mean adds them as arr[:, i].mean() does
    stats = []
    for arr in cols.values():
        by_step = np.ascontiguousarray(arr.T)
        stats += [by_step.mean(axis=1), by_step.min(axis=1), by_step.max(axis=1)]
    text = [[f"{v:.6g}" for v in col.tolist()] for col in stats]
    rows = [[i, *(col[i] for col in text)] for i in range(steps)]
    write_csv(path, rows, header)


def training_policies(train_dir: str | Path) -> list[Path]:
    """Every snapshot and final policy of a training folder, in run and episode order."""
    train_dir = Path(train_dir)
    out: list[Path] = []
    for rdir in sorted(train_dir.glob("run_*")):
        out += sorted((rdir / "snapshots").glob("policy_ep*.json"))
        if (rdir / "policy.json").exists():
            out.append(rdir / "policy.json")
    return out


ALIGNED_AT_100 = 0.95
RANK_RULE = ("success rate first, then aligned (mean polarization at t=100 >= 0.95, the paper's rapid alignment), "
             "then both conflict states following the target, then the highest steady-window median elongation "
             "(ties: higher polarization at t=100)")


def rank_key(row: dict[str, Any]) -> tuple:
    """The sort key of :data:`RANK_RULE` for one candidate's figures (larger ranks first)."""
    target_first = row["conflict_2"] == "target" and row["conflict_6"] == "target"
    aligned = (row["polarization_aligned"] or 0.0) >= ALIGNED_AT_100
    return (row["success_rate"], aligned, target_first, row["elongation_steady"] or 0.0,
            row["polarization_aligned"] or 0.0)


def order_candidates(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The candidates best first by :data:`RANK_RULE` (a new list; equal keys keep their order)."""
    return sorted(rows, key=rank_key, reverse=True)


def rank_training(train_dir: str | Path, scenario: ScenarioConfig, seeds: int, steps: int, out: str | Path, *,
                  sigma_deg: float = 0.0, workers: int = 1, progress: bool = True, scheduler: str | None = None,
                  force: bool = False) -> dict[str, Any]:
    """:func:`rank_policies` on every snapshot and final policy of a training folder (``pssim rank``)."""
    src = Path(train_dir)
    if not (src / "manifest.json").exists():
        raise EvaluationError(f"{src} is not a pssim training folder (no manifest.json)")
    paths = training_policies(src)
    if not paths:
        raise EvaluationError(f"{src} holds no snapshots or policies yet")
    return rank_policies(paths, scenario, seeds, steps, out, sigma_deg=sigma_deg, workers=workers, progress=progress,
                         base=src, scheduler=scheduler, force=force)


def rank_policies(paths: list[Path], scenario: ScenarioConfig, seeds: int, steps: int, out: str | Path, *,
                  workers: int = 1, progress: bool = True, base: Path | None = None, sigma_deg: float = 0.0,
                  scheduler: str | None = None, force: bool = False) -> dict[str, Any]:
    """Evaluate several policies on the same seeds (and sensory noise ``sigma_deg``) and rank
    them by :data:`RANK_RULE`.

    Writes ``ranking.csv`` and ``ranking.json`` into ``out``; returns the ranking dict.
    """
    from pssim.interpret import inspect_policy

    policies = [Policy.load(p) for p in paths]
    for pol in policies:
        _check_fits(pol, scenario)
    out = prepare_output_dir(out, force, EvaluationError, command="rank", owned=RANK_FILES)
    scen = scenario.to_dict()
    rows = []
    jobs = [(pol.to_dict(), scen, steps, s, sigma_deg, 0) for pol in policies for s in range(seeds)]
    results: list[RolloutResult] = run_jobs(_one, jobs, workers=workers, scheduler=scheduler, desc="rank",
                                            unit="rollout", progress=progress)
    for i, (path, pol) in enumerate(zip(paths, policies)):
        agg = aggregate(results[i * seeds:(i + 1) * seeds])
        info = inspect_policy(pol)
        rows.append({
            "policy": str(path.relative_to(base)) if base else str(path),
            "episodes": pol.provenance.get("episodes"), "run": pol.provenance.get("run"),
            "entropy": info["average_entropy"], "certainty": info["average_certainty"],
            "deterministic_states": len(info["deterministic_states"]),
            "conflict_2": info["conflicts"]["2"], "conflict_6": info["conflicts"]["6"],
            "success_rate": agg["success_rate"],
            "polarization_aligned": agg["polarization_aligned"]["mean"],
            "polarization_steady": agg["polarization_steady_mean"]["mean"],
            "elongation_steady": agg["elongation_steady"]["mean"],
            "elongation_peak": agg["elongation_peak"]["mean"],
            "first_arrival": agg["first_arrival"]["mean"], "last_arrival": agg["last_arrival"]["mean"],
        })

    rows = order_candidates(rows)
    for rank, r in enumerate(rows, 1):
        r["rank"] = rank
    write_csv(out / "ranking.csv", rows)
    ranking = {"rule": RANK_RULE, "seeds": seeds, "steps": steps, "sigma_deg": sigma_deg, "scenario": scen,
               "ranking": rows}
    atomic_write_text(out / "ranking.json", json.dumps(ranking, indent=1) + "\n")
    return ranking
