"""The shared DQN baseline against PS (paper Table 2 / Fig 14).

Trains the DQN (9-64-64-m, 5,775 parameters for m = 15) and, optionally, PS with the same
budget (episodes x steps), then evaluates both and the given (or shipped) PS policy on the
same seeds. Reports parameter counts, learning curves, wall time and the DQN's greedy action
per state (its conflict-state verdicts, beside PS's target priority).
"""

from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from pssim.config import AgentConfig, Config, ScenarioConfig
from pssim.policy import Policy, default_policy_path
from pssim.runner import run_jobs

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, policy_stats, prepare,
                     resolve_policy)
from .settings import RunSettings, TrainSettings, settings_from
from .sweep import METRICS, Case, aggregate_rows, batch_run, group_by_label, write_outputs
from .trained import train_ps, training_config


def train_dqn_job(job: dict[str, Any], report=None):
    """Train one DQN from plain data (the runner's job function); returns (controller, log)."""
    from pssim.baselines.dqn import DQNConfig, train_dqn

    dcfg = DQNConfig(**{k: tuple(v) if k == "hidden" else v for k, v in job["dqn"].items()})
    return train_dqn(ScenarioConfig.from_dict(job["scenario"]), AgentConfig.from_dict(job["agent"]), dcfg,
                     progress=report, log_path=job["log_path"])


def _read_log(path: Path) -> tuple[list[int], list[float]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [int(r["episode"]) for r in rows], [float(r["mean_reward"]) for r in rows]


#: the dqn experiment's default training scale: one run of 20 episodes x 1000 steps
DQN_TRAIN = TrainSettings(runs=1, episodes=20, train_steps=1000)


def dqn_comparison(out: str | Path, *, policy=None, cfg: Config | None = None,
                   dqn_options: dict[str, Any] | None = None, mode: str = "greedy", train_ps: bool = True,
                   run: RunSettings | None = None, train: TrainSettings | None = None,
                   **options: Any) -> dict[str, Any]:
    """``train.runs`` independent DQNs (and, with ``train_ps``, as many PS runs with the same budget:
    ``episodes`` x ``train_steps`` x N agent-steps each; DQN run r starts its episodes where PS run
    r does); ``mode``: the DQN acts greedily or by softmax over its Q-values; ``dqn_options``:
    :class:`DQNConfig` overrides. ``train`` (:class:`.settings.TrainSettings`, default
    :data:`DQN_TRAIN`) and ``run`` (:class:`.settings.RunSettings`), or their fields as keywords.
    Every run is evaluated on the same seeds; the learning curves are drawn against agent-steps,
    median and spread over runs."""
    from pssim.baselines.dqn import DQNConfig

    run, train = settings_from("dqn_comparison", options, run, RunSettings(), train, DQN_TRAIN)
    base = base_config(cfg)
    notes: list[str] = []
    tscen = eval_scenario(base, train.train_n)
    dcfg = DQNConfig(episodes=train.episodes, steps=train.train_steps, seed=train.train_seed).replace(
        **(dqn_options or {}))
    if mode not in ("greedy", "softmax"):
        raise ExperimentError(f"mode must be 'greedy' or 'softmax', got {mode!r}")
    given = resolve_policy(policy) if (policy is not None or default_policy_path().exists()) else None
    escen = eval_scenario(base, run.N if run.N is not None else tscen.N)
    if given is not None:
        check_policy_fits(given, escen.N)
    if base.agent.k >= tscen.N:
        raise ExperimentError(f"k = {base.agent.k} neighbours needs a training group larger than {tscen.N}")
    seeds_ = run.seed_list
    tcfg = training_config(base, {}, train) if train_ps else None
    out = prepare(out, "dqn", run.force)
    one = train.runs == 1
    dqn = _train_dqns(out, tscen, base, dcfg, mode, train.runs, run)
    cases = [Case({"model": "DQN"}, c, escen, 0.0, f"DQN ({mode})", extra={} if one else {"run": r})
             for r, c in enumerate(dqn["controllers"])]
    ps = _train_same_budget(tcfg, out, escen, run, train, notes, cases) if tcfg is not None else \
        {"logs": [], "seconds": None, "stats": None}
    if given is not None:
        cases.append(Case({"model": "PS (given policy)"}, given, escen, 0.0, "PS, given policy"))
    else:
        notes.append("no PS policy given and no shipped default policy: compared with the same-budget PS only")
    rows, groups = batch_run(cases, seeds_, run.steps, **run.jobs_options(), desc="dqn: evaluate")
    table = aggregate_rows(rows, ["model"], METRICS)
    per_episode = int(dcfg.steps) * tscen.N
    summary = _summary(dqn, ps, dcfg, mode, given, base, train, notes,
                       {"runs": train.runs, "episodes": train.episodes, "train_steps": train.train_steps,
                        "train_N": tscen.N, "agent_steps_per_run": per_episode * train.episodes, "eval_N": escen.N,
                        "eval_seeds": seeds_, "eval_steps": run.steps})

    def learning_png(o: Path) -> dict[str, str]:
        return _plot_learning(dqn["logs"], ps["logs"], per_episode, o / "dqn_learning.png")

    merged, labels = group_by_label(cases, groups)
    return write_outputs(out, "dqn", summary, rows, table, groups=merged, labels=labels, x_key="model",
                         x_label="model", figures=run.figures, extra_plots=(learning_png,))


def _train_dqns(out: Path, tscen: ScenarioConfig, base: Config, dcfg, mode: str, runs: int,
                run: RunSettings) -> dict[str, Any]:
    """Train ``runs`` DQNs (the runner's jobs), save each as ``dqn.json`` (``dqn_run<r>.json``);
    their controllers (acting in ``mode``), logs and the wall time."""
    from pssim.baselines.dqn import DQNController

    t0 = time.perf_counter()
    one = runs == 1
    jobs = [{"scenario": tscen.to_dict(), "agent": base.agent.to_dict(),
             "dqn": dataclasses.asdict(dcfg.replace(run=r)),
             "log_path": str(out / ("dqn_log.csv" if one else f"dqn_log_run{r:03d}.csv"))} for r in range(runs)]
    trained = run_jobs(train_dqn_job, jobs, workers=min(run.workers, runs), scheduler=run.scheduler,
                       desc="dqn training", unit="step", progress=run.progress,
                       total=runs * dcfg.episodes * dcfg.steps, report=True)
    seconds = time.perf_counter() - t0
    ctrls, logs = [], []
    for r, (ctrl, dlog) in enumerate(trained):
        if mode != "greedy":
            ctrl = DQNController(ctrl.net, ctrl.k, ctrl.dtheta_deg, ctrl.theta_th_deg, mode=mode,
                                 provenance=ctrl.provenance)
        ctrl.save(out / ("dqn.json" if one else f"dqn_run{r:03d}.json"))
        ctrls.append(ctrl)
        logs.append(dlog)
    return {"controllers": ctrls, "logs": logs, "seconds": seconds}


def _train_same_budget(tcfg: Config, out: Path, escen: ScenarioConfig, run: RunSettings, train: TrainSettings,
                       notes: list[str], cases: list[Case]) -> dict[str, Any]:
    """Train PS with the DQN's budget under ``train/ps_same_budget``, add a case per run to
    ``cases``; the log paths, wall time and policy figures (one dict for one run)."""
    one = train.runs == 1
    t0 = time.perf_counter()
    tdir = out / "train" / "ps_same_budget"
    summ, _ = train_ps(tcfg, tdir, workers=min(run.workers, train.runs), backend=train.backend, force=run.force,
                       progress=run.progress, scheduler=run.scheduler, notes=notes)
    seconds = time.perf_counter() - t0
    stats, logs = [], []
    for pr in summ["per_run"]:
        pol_b = Policy.load(tdir / pr["policy"])
        pol_b.provenance["source"] = "PS trained with the DQN's budget"
        stats.append(policy_stats(pol_b))
        logs.append(tdir / f"run_{pr['run']:03d}" / "log.csv")
        cases.append(Case({"model": "PS (same budget)"}, pol_b, escen, 0.0, "PS, same budget",
                          extra={} if one else {"run": pr["run"]}))
    return {"logs": logs, "seconds": seconds, "stats": stats[0] if one else stats}


def _summary(dqn: dict[str, Any], ps: dict[str, Any], dcfg, mode: str, given: Policy | None, base: Config,
             train: TrainSettings, notes: list[str], scale: dict[str, Any]) -> dict[str, Any]:
    """The dqn experiment's summary head: the DQN (size, config, logs, greedy table), PS beside it."""
    one = train.runs == 1
    ctrl, dlogs = dqn["controllers"][0], dqn["logs"]
    tables = [policy_stats(c.as_policy()) for c in dqn["controllers"]]
    return {"dqn": {"n_params": ctrl.net.n_params, "sizes": list(ctrl.net.sizes), "config": dataclasses.asdict(dcfg),
                    "mode": mode, "runs": train.runs, "train_seconds": dqn["seconds"], "final_log": dlogs[0][-1],
                    "final_logs": [d[-1] for d in dlogs],
                    "greedy_table": tables[0] if one else tables,
                    "greedy_actions": np.argmax(ctrl.q_table(), axis=1).tolist(),
                    "q_table": ctrl.q_table().round(4).tolist()},
            "ps": {"n_params": 9 * base.agent.m, "train_seconds_same_budget": ps["seconds"],
                   "same_budget_table": ps["stats"], "given_policy": given.provenance.get("source") if given else None},
            "scale": scale,
            "notes": notes,
            "files": {"dqn_weights": "dqn.json" if one else "dqn_run*.json",
                      "dqn_log": "dqn_log.csv" if one else "dqn_log_run*.csv"}}


def _plot_learning(dlogs: list, ps_logs: list[Path], per_episode: int, path: Path) -> dict[str, str]:
    """The DQN's (and same-budget PS's) learning curves against agent-steps."""
    from .plots import plot_learning_curves

    curves = {"DQN": [([r["episode"] * per_episode for r in d], [r["mean_reward"] for r in d]) for d in dlogs]}
    ps_curves = []
    for lp in ps_logs:
        if lp.exists():
            ep, rw = _read_log(lp)
            ps_curves.append(([e * per_episode for e in ep], rw))
    if ps_curves:
        curves["PS (same budget)"] = ps_curves
    plot_learning_curves(curves, path, x_label="agent-steps")
    return {"learning_png": path.name}
