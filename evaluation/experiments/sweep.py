"""A small sweep runner in the spirit of Mesa's ``batch_run``: cases x seeds -> one row per run.

A :class:`Case` is one setting of an experiment: the row fields that name it (``{"sigma_deg":
10.0}``), a frozen controller (a PS :class:`~pssim.policy.Policy`, a
:class:`~pssim.baselines.vicsek.VicsekController` or a
:class:`~pssim.baselines.dqn.DQNController`), the scenario, the sensory noise and a label.
:func:`batch_run` rolls every case out on the same seeds through :func:`pssim.runner.run_jobs`
(local processes or a dask cluster; jobs cross processes as plain dicts: ``Policy.to_dict``,
``ScenarioConfig.to_dict``), and returns one row per (case, seed) with the rollout's
:meth:`~pssim.rollout.RolloutResult.summary` figures.

:func:`aggregate_rows` groups rows by setting and reports the distribution over seeds (and
training runs): the **median** and the **95% interval** (2.5th to 97.5th percentile, linear
interpolation) of every figure, never the best run. :func:`write_outputs` writes
``per_seed.csv``, ``table.csv``, ``summary.json``, the figures and ``report.html`` (the
table and figures in one self-contained page, :mod:`evaluation.report`).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import ScenarioConfig
from pssim.fileio import atomic_write_text, json_default, write_csv
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy
from pssim.rollout import RolloutResult, rollout
from pssim.runner import run_jobs

from .common import ExperimentError, prepare
from .settings import RunSettings, settings_from

log = logging.getLogger(__name__)

#: rollout figures kept per run (RolloutResult.summary keys)
METRICS = ["polarization_aligned", "polarization_steady_mean", "polarization_final", "polarization_mean",
           "polarization_after_arrival", "elongation_steady",
           "elongation_peak", "first_arrival", "last_arrival", "arrived_fraction", "success",
           "longitudinal_order_steady", "longitudinal_order_mean", "circling_turn_rate", "circling_turn_rate_abs",
           "circling_handedness", "ring_radius"]
#: policy figures kept per trained policy
POLICY_METRICS = ["entropy", "certainty", "deterministic_rows"]
INTERVAL = (2.5, 97.5)
STATISTIC = "median over seeds (and training runs); interval: 2.5th-97.5th percentile (_lo, _hi); " \
            "true/false figures also as a rate (_rate)"


@dataclass
class Case:
    """One setting: row fields, a frozen controller, a scenario, sensory noise (degrees), a label."""

    fields: dict[str, Any]
    controller: Any
    scenario: ScenarioConfig
    sigma_deg: float = 0.0
    label: str = ""
    extra: dict[str, Any] = field(default_factory=dict)  # per-case row figures not grouped on (run, policy stats)


# -- controllers as plain data --------------------------------------------------------------
def controller_spec(ctrl: Any) -> dict[str, Any]:
    """A frozen controller as plain picklable data (rebuilt by :func:`build_controller`)."""
    from pssim.baselines.dqn import DQNController
    from pssim.baselines.seeker import SeekerController
    from pssim.baselines.vicsek import VicsekController

    if isinstance(ctrl, Policy):
        return {"kind": "ps", "policy": ctrl.to_dict()}
    if isinstance(ctrl, VicsekController):
        return {"kind": "vicsek", "w": ctrl.w, "k": ctrl.k, "noise_width_deg": ctrl.noise_width_deg,
                "theta_max_deg": ctrl.theta_max_deg, "form": ctrl.form,
                "theta_th_deg": math.degrees(ctrl.theta_th_rad)}
    if isinstance(ctrl, SeekerController):
        return {"kind": "seeker", "theta_max_deg": ctrl.theta_max_deg, "noise_width_deg": ctrl.noise_width_deg,
                "k": ctrl.k, "theta_th_deg": ctrl.theta_th_deg}
    if isinstance(ctrl, DQNController):
        return {"kind": "dqn", "weights": ctrl.to_dict(), "mode": ctrl.mode, "temperature": ctrl.temperature}
    from .controllers import CheckedController

    if isinstance(ctrl, CheckedController):  # a user's module:Class (load_controller): rebuilt from its spec
        return dict(ctrl.spec)
    if callable(getattr(ctrl, "decide", None)) and hasattr(ctrl, "m"):  # any other protocol object, pickled
        return {"kind": "object", "object": ctrl}
    raise ExperimentError(f"no plain-data form for controller {type(ctrl).__name__} (a controller needs m and "
                          "decide(obs, act_rng, noise); evaluation/experiments/controllers.py)")


def build_controller(spec: dict[str, Any]):
    kind = spec["kind"]
    if kind == "ps":
        return Policy.from_dict(spec["policy"])
    if kind == "vicsek":
        from pssim.baselines.vicsek import VicsekController

        return VicsekController(**{k: v for k, v in spec.items() if k != "kind"})
    if kind == "seeker":
        from pssim.baselines.seeker import SeekerController

        return SeekerController(**{k: v for k, v in spec.items() if k != "kind"})
    if kind == "dqn":
        from pssim.baselines.dqn import MLP, DQNController

        w = spec["weights"]
        return DQNController(MLP.from_dict(w["network"]), w["k"], w["dtheta_deg"], w["theta_th_deg"],
                             spec["mode"], spec["temperature"], w.get("provenance"))
    if kind == "custom":
        from .controllers import load_controller

        return load_controller(spec["spec"], spec.get("kwargs"))
    if kind == "object":
        return spec["object"]
    raise ExperimentError(f"unknown controller kind {kind!r}")


class _Every:
    """Forward step reports to the runner's bar in batches (a queue message per step is too many)."""

    def __init__(self, report, every: int = 250):
        self.report, self.every, self.n = report, every, 0

    def __call__(self, n: int = 1) -> None:
        self.n += n
        if self.n >= self.every:
            self.report(self.n)
            self.n = 0

    def flush(self) -> None:
        if self.n:
            self.report(self.n)
            self.n = 0


def rollout_job(job: dict[str, Any], report=None) -> RolloutResult:
    """One frozen rollout from plain data (the runner's job function).

    :func:`pssim.rollout.rollout` runs a PS policy in this plain point-agent world in the fused
    kernel (:func:`pssim.rollout.fast_path_refusal`; the same result as the World interface),
    the baselines through the World interface; ``RolloutResult.path`` says which.
    """
    ctrl = build_controller(job["controller"])
    world = KinematicWorld(ScenarioConfig.from_dict(job["scenario"]))
    bar = _Every(report) if report is not None else None
    try:
        return rollout(world, ctrl, job["steps"], job["seed"], sigma_deg=job["sigma_deg"], progress=bar)
    finally:
        if bar is not None:
            bar.flush()


# -- the runner -------------------------------------------------------------------------------
def batch_run(cases: Sequence[Case], seeds: Sequence[int], steps: int, *, workers: int = 1,
              scheduler: str | None = None, progress: bool = True, desc: str = "rollouts"
              ) -> tuple[list[dict[str, Any]], list[list[RolloutResult]]]:
    """Roll out every case on every seed; returns (rows, results per case), both in case order.

    Each row is the case's fields and extra figures, ``seed``, and :data:`METRICS`.
    """
    specs = [(controller_spec(c.controller), c.scenario.to_dict()) for c in cases]
    jobs = [{"controller": spec, "scenario": scen, "steps": int(steps), "seed": int(s), "sigma_deg": float(c.sigma_deg)}
            for c, (spec, scen) in zip(cases, specs) for s in seeds]
    results = run_jobs(rollout_job, jobs, workers=workers, scheduler=scheduler, desc=desc, unit="step",
                       progress=progress, total=len(jobs) * int(steps), report=True)
    rows, groups = [], []
    for i, c in enumerate(cases):
        res = results[i * len(seeds):(i + 1) * len(seeds)]
        groups.append(res)
        for r in res:
            s = r.summary()
            rows.append({**c.fields, **c.extra, "seed": s["seed"], **{k: s.get(k) for k in METRICS}})
    return rows, groups


def _interval(vals: list[float]) -> tuple[float, float]:
    lo, hi = np.percentile(vals, INTERVAL)
    return float(lo), float(hi)


def aggregate_rows(rows: list[dict[str, Any]], keys: Sequence[str], metrics: Sequence[str]) -> list[dict[str, Any]]:
    """One row per setting (``keys``, first-seen order): ``n`` rows, and for each metric its median
    (``metric``) and 95% interval (``metric_lo``, ``metric_hi``) over the rows with a value (None
    and NaN are skipped); true/false metrics also as ``metric_rate`` (the share that is true)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    table = []
    for key, grp in groups.items():
        t = dict(zip(keys, key))
        t["n"] = len(grp)
        for m in metrics:
            raw = [r.get(m) for r in grp]
            vals = [float(v) for v in raw if v is not None and not (isinstance(v, float) and math.isnan(v))]
            t[m] = float(np.median(vals)) if vals else None
            t[m + "_lo"], t[m + "_hi"] = _interval(vals) if vals else (None, None)
            if raw and all(isinstance(v, (bool, np.bool_)) for v in raw):
                t[m + "_rate"] = float(np.mean(raw))
        table.append(t)
    return table


def group_by_label(cases: Sequence[Case], groups: list[list[RolloutResult]]) -> tuple[list[list], list[str]]:
    """Results merged per case label (a setting's training runs share one label), in first-seen order."""
    merged: dict[str, list] = {}
    for c, g in zip(cases, groups):
        merged.setdefault(c.label, []).extend(g)
    return list(merged.values()), list(merged)


# -- outputs ----------------------------------------------------------------------------------
def write_outputs(out: Path, name: str, summary: dict[str, Any], rows: list[dict], table: list[dict], *,
                  groups: list[list[RolloutResult]] | None = None, labels: list[str] | None = None,
                  x_key: str | None = None, x_label: str = "", figures: bool = True, log_x: bool = False,
                  extra_plots=()) -> dict[str, Any]:
    """per_seed.csv, table.csv, the sweep and time-series figures, report.html, then summary.json;
    returns the summary."""
    write_csv(out / "per_seed.csv", rows)
    write_csv(out / "table.csv", table)
    files = {"per_seed": "per_seed.csv", "table": "table.csv", "summary": "summary.json",
             **summary.get("files", {})}
    if figures:
        try:
            from ..figures import plot_timeseries
            from .plots import plot_sweep
        except ImportError:  # pragma: no cover - matplotlib is a declared extra
            log.warning("matplotlib is not installed: no figures (pip install 'pssim[figures]')")
        else:
            if groups:
                plot_timeseries(groups, out / f"{name}_timeseries.png", labels=labels,
                                title=f"{name}: median and min-max over runs and seeds")
                files["timeseries_png"] = f"{name}_timeseries.png"
            if x_key is not None and table:
                plot_sweep(table, x_key, out / f"{name}_sweep.png", x_label or x_key, title=name, log_x=log_x)
                files["sweep_png"] = f"{name}_sweep.png"
            for plot in extra_plots:
                files.update(plot(out))
    files["report"] = "report.html"
    summary.update({"experiment": name, "statistic": STATISTIC, "table": table, "files": files})
    from ..report import write_experiment_report  # noqa: PLC0415

    write_experiment_report(out, name, summary, table, files)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    return summary


def frozen_sweep(name: str, out: str | Path, cases: Sequence[Case], *, run: RunSettings | None = None,
                 x_key: str | None, x_label: str, summary: dict[str, Any], log_x: bool = False,
                 extra_plots=(), **options: Any) -> dict[str, Any]:
    """A sweep of frozen controllers on ``run`` (:class:`.settings.RunSettings`; its fields may also
    come as keywords, ``seeds=2, steps=400``): prepare ``out``, run, aggregate, write.

    Call it after every other argument is checked: the folder is created here.
    """
    run, _ = settings_from("frozen_sweep", options, run, RunSettings())
    seeds_ = run.seed_list
    out = prepare(out, name, run.force)
    rows, groups = batch_run(cases, seeds_, run.steps, **run.jobs_options(), desc=name)
    table = aggregate_rows(rows, list(cases[0].fields), METRICS)
    summary.setdefault("scale", {}).update({"eval_seeds": seeds_, "eval_steps": run.steps})
    merged, labels = group_by_label(cases, groups)
    return write_outputs(out, name, summary, rows, table, groups=merged, labels=labels, x_key=x_key,
                         x_label=x_label, figures=run.figures, log_x=log_x, extra_plots=extra_plots)


__all__ = ["frozen_sweep", "Case", "METRICS", "POLICY_METRICS", "INTERVAL", "batch_run", "aggregate_rows", "group_by_label",
           "write_outputs", "controller_spec", "build_controller", "rollout_job"]
