"""The training sweeps' shared body: train PS at each setting, then evaluate every run's policy.

Granularity and reward weights train ``runs`` independent policies per setting with
:func:`pssim.training.train` (its folder under ``train/<setting>/``), then roll each policy
out on the same seeds; the table reports the distribution over runs x seeds.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config
from pssim.policy import Policy

from pssim.fileio import write_csv

from .common import ExperimentError, base_config, check_policy_fits, eval_scenario, policy_stats, prepare
from .settings import RunSettings, TrainSettings
from .sweep import METRICS, POLICY_METRICS, Case, aggregate_rows, batch_run, group_by_label, write_outputs

log = logging.getLogger(__name__)


def train_ps(cfg: Config, out: Path, *, workers: int, backend: str, force: bool, progress: bool,
             scheduler: str | None, notes: list[str]) -> tuple[dict[str, Any], str]:
    """:func:`pssim.training.train`, falling back to the interface backend when the kernel is missing."""
    from pssim.training import train

    try:
        return train(cfg, out, workers=workers, backend=backend, force=force, progress=progress,
                     scheduler=scheduler), backend
    except (ImportError, NotImplementedError) as exc:
        if backend != "kernel":
            raise
        msg = f"kernel backend unavailable ({exc}); trained with backend='interface'"
        log.warning(msg)
        if msg not in notes:
            notes.append(msg)
        return train(cfg, out, workers=workers, backend="interface", force=True, progress=progress,
                     scheduler=scheduler), "interface"


def training_config(base: Config, agent: dict, train: TrainSettings) -> Config:
    """The base config with the agent overrides and ``train``'s scale (no snapshots, a checkpoint
    every tenth of the episodes)."""
    scen: dict[str, Any] = {"steps": train.train_steps}
    if train.train_n is not None:
        scen["N"] = train.train_n
    try:
        return base.replace(agent=agent, scenario=scen,
                            training={"runs": train.runs, "episodes": train.episodes, "seed": train.train_seed,
                                      "snapshots": [], "checkpoint_every": max(1, train.episodes // 10)})
    except ValueError as exc:  # ConfigError: one line
        raise ExperimentError(str(exc)) from None


def train_and_evaluate(name: str, settings: Sequence[tuple[dict[str, Any], dict[str, Any], str]], out: str | Path, *,
                       cfg: Config | None, run: RunSettings, train: TrainSettings, x_key: str, x_label: str,
                       scale_extra: dict | None = None) -> dict[str, Any]:
    """settings: (row fields, agent overrides, folder name). Checks everything, prepares ``out``, trains
    (``train``), evaluates (``run``), writes and returns the summary."""
    base = base_config(cfg)
    seeds_ = run.seed_list
    tcfgs = [training_config(base, agent_over, train) for _, agent_over, _ in settings]
    escens = [eval_scenario(base, run.N if run.N is not None else t.scenario.N) for t in tcfgs]
    for t, e in zip(tcfgs, escens):
        if t.agent.k >= e.N:
            raise ExperimentError(f"the policies use k = {t.agent.k} neighbours, more than N - 1 = {e.N - 1}")
    out = prepare(out, name, run.force)
    notes: list[str] = []
    policies: list[dict] = []
    cases: list[Case] = []
    used_backend = train.backend
    for (fields_, _, folder), tcfg, escen in zip(settings, tcfgs, escens):
        tdir = out / "train" / folder
        summ, used_backend = train_ps(tcfg, tdir, workers=run.workers, backend=train.backend, force=run.force,
                                      progress=run.progress, scheduler=run.scheduler, notes=notes)
        for pr in summ["per_run"]:
            pol = Policy.load(tdir / pr["policy"])
            check_policy_fits(pol, escen.N)
            pst = policy_stats(pol)
            policies.append({**fields_, "run": pr["run"], **pst,
                             "policy": (tdir / pr["policy"]).relative_to(out).as_posix()})
            cases.append(Case(fields_, pol, escen, 0.0, folder, extra={"run": pr["run"], **pst}))
    rows, groups = batch_run(cases, seeds_, run.steps, **run.jobs_options(), desc=f"{name}: evaluate")
    keys = list(settings[0][0].keys())
    table = aggregate_rows(rows, keys, METRICS + POLICY_METRICS)
    for t in table:  # the share of conflict-state verdicts that follow the target (target priority)
        sel = [p for p in policies if all(p[k] == t[k] for k in keys)]
        t["target_priority_fraction"] = float(np.mean([(p["conflict_2"] == "target") + (p["conflict_6"] == "target")
                                                       for p in sel]) / 2) if sel else None
    train_n = train.train_n if train.train_n is not None else base.scenario.N
    summary = {"scale": {"runs": train.runs, "episodes": train.episodes, "train_steps": train.train_steps,
                         "train_N": train_n, "backend": used_backend, "eval_seeds": seeds_, "eval_steps": run.steps,
                         "eval_N": run.N if run.N is not None else train_n, **(scale_extra or {})},
               "base_config": base.to_dict(), "policies": policies, "notes": notes,
               "files": {"policies": "policies.csv"}}
    write_csv(out / "policies.csv", policies)
    merged, labels = group_by_label(cases, groups)
    return write_outputs(out, name, summary, rows, table, groups=merged, labels=labels, x_key=x_key,
                         x_label=x_label, figures=run.figures)
