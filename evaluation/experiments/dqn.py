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
from typing import Any, Sequence

import numpy as np

from pssim.config import AgentConfig, Config, ScenarioConfig
from pssim.policy import Policy, default_policy_path
from pssim.runner import run_jobs

from .common import (ExperimentError, base_config, check_policy_fits, check_steps, eval_scenario, policy_stats,
                     prepare, resolve_policy, seed_list)
from .sweep import METRICS, Case, aggregate_rows, batch_run, group_by_label, write_outputs
from .trained import train_ps as _train_ps, training_config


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


def dqn_comparison(out: str | Path, *, policy=None, cfg: Config | None = None, episodes: int = 20,
                   train_steps: int = 1000, train_n: int | None = None, train_seed: int = 0, runs: int = 1,
                   dqn_options: dict[str, Any] | None = None, mode: str = "greedy", train_ps: bool = True,
                   backend: str = "kernel", seeds: int | Sequence[int] = 3, first_seed: int = 1000,
                   steps: int = 6000, N: int | None = None, workers: int = 1, scheduler: str | None = None,
                   progress: bool = True, force: bool = False, figures: bool = True) -> dict[str, Any]:
    """``runs`` independent DQNs (and, with ``train_ps``, as many PS runs with the same budget:
    ``episodes`` x ``train_steps`` x N agent-steps each; DQN run r starts its episodes where PS run
    r does); ``mode``: the DQN acts greedily or by softmax over its Q-values; ``dqn_options``:
    :class:`DQNConfig` overrides. Every run is evaluated on the same seeds; the learning curves
    are drawn against agent-steps, median and spread over runs."""
    from pssim.baselines.dqn import DQNConfig, DQNController

    base = base_config(cfg)
    notes: list[str] = []
    tscen = eval_scenario(base, train_n)
    if not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ExperimentError(f"runs must be an integer >= 1, got {runs!r}")
    runs = int(runs)
    dcfg = DQNConfig(episodes=int(episodes), steps=int(train_steps), seed=int(train_seed)).replace(**(dqn_options or {}))
    if mode not in ("greedy", "softmax"):
        raise ExperimentError(f"mode must be 'greedy' or 'softmax', got {mode!r}")
    given = resolve_policy(policy) if (policy is not None or default_policy_path().exists()) else None
    escen = eval_scenario(base, N if N is not None else tscen.N)
    if given is not None:
        check_policy_fits(given, escen.N)
    if base.agent.k >= tscen.N:
        raise ExperimentError(f"k = {base.agent.k} neighbours needs a training group larger than {tscen.N}")
    seeds_ = seed_list(seeds, first_seed)
    steps = check_steps(steps)
    tcfg = training_config(base, {}, runs, episodes, train_steps, train_n, train_seed) if train_ps else None
    out = prepare(out, "dqn", force)
    agent_steps_per_episode = int(dcfg.steps) * tscen.N

    t0 = time.perf_counter()
    one = runs == 1
    jobs = [{"scenario": tscen.to_dict(), "agent": base.agent.to_dict(),
             "dqn": dataclasses.asdict(dcfg.replace(run=r)),
             "log_path": str(out / ("dqn_log.csv" if one else f"dqn_log_run{r:03d}.csv"))} for r in range(runs)]
    trained = run_jobs(train_dqn_job, jobs, workers=min(workers, runs), scheduler=scheduler, desc="dqn training",
                       unit="step", progress=progress, total=runs * dcfg.episodes * dcfg.steps, report=True)
    dqn_secs = time.perf_counter() - t0
    ctrls, dlogs = [], []
    for r, (ctrl, dlog) in enumerate(trained):
        if mode != "greedy":
            ctrl = DQNController(ctrl.net, ctrl.k, ctrl.dtheta_deg, ctrl.theta_th_deg, mode=mode,
                                 provenance=ctrl.provenance)
        ctrl.save(out / ("dqn.json" if one else f"dqn_run{r:03d}.json"))
        ctrls.append(ctrl)
        dlogs.append(dlog)
    ctrl, dlog = ctrls[0], dlogs[0]
    dqn_tables = [policy_stats(c.as_policy()) for c in ctrls]
    cases = [Case({"model": "DQN"}, c, escen, 0.0, f"DQN ({mode})", extra={} if one else {"run": r})
             for r, c in enumerate(ctrls)]
    ps_logs, ps_secs, ps_stats = [], None, None
    if tcfg is not None:
        t0 = time.perf_counter()
        tdir = out / "train" / "ps_same_budget"
        summ, _ = _train_ps(tcfg, tdir, workers=min(workers, runs), backend=backend, force=force, progress=progress,
                            scheduler=scheduler, notes=notes)
        ps_secs = time.perf_counter() - t0
        ps_stats = []
        for pr in summ["per_run"]:
            pol_b = Policy.load(tdir / pr["policy"])
            pol_b.provenance["source"] = "PS trained with the DQN's budget"
            ps_stats.append(policy_stats(pol_b))
            ps_logs.append(tdir / f"run_{pr['run']:03d}" / "log.csv")
            cases.append(Case({"model": "PS (same budget)"}, pol_b, escen, 0.0, "PS, same budget",
                              extra={} if one else {"run": pr["run"]}))
        if one:
            ps_stats = ps_stats[0]
    if given is not None:
        cases.append(Case({"model": "PS (given policy)"}, given, escen, 0.0, "PS, given policy"))
    else:
        notes.append("no PS policy given and no shipped default policy: compared with the same-budget PS only")
    rows, groups = batch_run(cases, seeds_, steps, workers=workers, scheduler=scheduler, progress=progress,
                             desc="dqn: evaluate")
    table = aggregate_rows(rows, ["model"], METRICS)
    summary = {"dqn": {"n_params": ctrl.net.n_params, "sizes": list(ctrl.net.sizes), "config": dataclasses.asdict(dcfg),
                       "mode": mode, "runs": runs, "train_seconds": dqn_secs, "final_log": dlog[-1],
                       "final_logs": [d[-1] for d in dlogs],
                       "greedy_table": dqn_tables[0] if one else dqn_tables,
                       "greedy_actions": np.argmax(ctrl.q_table(), axis=1).tolist(),
                       "q_table": ctrl.q_table().round(4).tolist()},
               "ps": {"n_params": 9 * base.agent.m, "train_seconds_same_budget": ps_secs,
                      "same_budget_table": ps_stats, "given_policy": given.provenance.get("source") if given else None},
               "scale": {"runs": runs, "episodes": episodes, "train_steps": train_steps, "train_N": tscen.N,
                         "agent_steps_per_run": agent_steps_per_episode * int(episodes), "eval_N": escen.N,
                         "eval_seeds": seeds_, "eval_steps": steps},
               "notes": notes,
               "files": {"dqn_weights": "dqn.json" if one else "dqn_run*.json",
                         "dqn_log": "dqn_log.csv" if one else "dqn_log_run*.csv"}}

    def learning_png(o: Path) -> dict[str, str]:
        from .plots import plot_learning_curves

        curves = {"DQN": [([r["episode"] * agent_steps_per_episode for r in d], [r["mean_reward"] for r in d])
                          for d in dlogs]}
        ps_curves = []
        for lp in ps_logs:
            if lp.exists():
                ep, rw = _read_log(lp)
                ps_curves.append(([e * agent_steps_per_episode for e in ep], rw))
        if ps_curves:
            curves["PS (same budget)"] = ps_curves
        plot_learning_curves(curves, o / "dqn_learning.png", x_label="agent-steps")
        return {"learning_png": "dqn_learning.png"}

    merged, labels = group_by_label(cases, groups)
    return write_outputs(out, "dqn", summary, rows, table, groups=merged, labels=labels, x_key="model",
                         x_label="model", figures=figures, extra_plots=(learning_png,))
