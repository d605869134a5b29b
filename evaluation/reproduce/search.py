"""``pssim reproduce search``: a multi-fidelity Bayesian search over the paper's lost numbers
and structural readings (issue 21, item 1).

Optuna's TPE sampler (multivariate, so interactions are modelled, not one factor at a time)
proposes a *reading*: every lost number and every reading of docs/model.md section 6.1 at
once (:data:`SPACE`). A trial trains it on the fast path and evaluates every final H frozen
on fixed seeds, rung by rung (:data:`RUNGS`: more runs, more episodes, more seeds); after
each rung it reports the objective of :mod:`.objective` and Optuna's successive-halving
pruner stops the trials that are not in the best third of their rung. A trial's training
folder grows from rung to rung (``pssim train --resume``), so no episode is trained twice.

Layout of ``out``::

    study.db          the Optuna study (SQLite, RDB storage): resumes after a kill, across days
    trials/<key>/     one pssim training folder per reading (key: a hash of its parameters,
                      so a trial interrupted by a kill and re-run resumes its own training)
    trials.csv        one row per (trial, rung): parameters, figures, group errors, objective,
                      scale, seeds and wall time (regenerated from the study)
    search.json       budget and coverage (trials per rung, episodes, CPU-hours), the Pareto
                      front over the four groups and the best readings by the fixed rule
    search.md         the same, readable

The fixed rule (set before the search ran): the best reading is the one with the lowest
objective among the trials that reached the highest rung any trial reached; ties go to the
lower trial number. Training seed 0 for every trial (common random numbers), evaluation
seeds 1000, 1001, ...
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from pssim.config import Config, load_preset
from pssim.errors import PssimError
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir, write_csv
from pssim.policy import Policy

from . import objective as obj
from .calibrate import aggregate, evaluate_rows


class SearchError(PssimError, ValueError):
    """A search option is invalid or its folder is in the way (one line)."""


@dataclass(frozen=True)
class Rung:
    runs: int
    episodes: int
    seeds: int


#: the fidelities: a trial trains ``runs`` x ``episodes`` and evaluates each final H on ``seeds``
RUNGS: tuple[Rung, ...] = (Rung(2, 100, 4), Rung(2, 400, 6), Rung(4, 1500, 10))
FIRST_EVAL_SEED = 1000
OWNED = ("study.db", "study.db-journal", "trials", "trials.csv", "search.json", "search.md", "search.toml")


def suggest(trial) -> dict[str, Any]:
    """One reading from the trial: agent fields and the scenario's arrival radius.

    The space (docs/model.md 6.1 and 12): k, theta_th, dtheta (m = 15 fixed: the paper's
    moderate setting), gamma (0 included, per step or per episode), eta, w_d : w_o,
    aggregation, the distance and cosine readings, what arrived agents do, when the episode
    ends, the reward baseline, glow per agent or shared, and the arrival radius.
    """
    p: dict[str, Any] = {}
    p["k"] = trial.suggest_int("k", 2, 12)
    p["theta_th_deg"] = trial.suggest_float("theta_th_deg", 2.0, 30.0)
    p["dtheta_deg"] = trial.suggest_float("dtheta_deg", 1.0, 10.0)
    gz = trial.suggest_categorical("gamma_zero", [False, True])
    p["gamma"] = 0.0 if gz else trial.suggest_float("gamma", 1e-7, 1e-2, log=True)
    p["gamma_per"] = trial.suggest_categorical("gamma_per", ["step", "episode"])
    p["eta"] = trial.suggest_float("eta", 0.02, 1.0, log=True)
    wd = trial.suggest_float("w_d_share", 0.0, 1.0)
    p["w_d"], p["w_o"] = wd, 1.0 - wd
    p["reward_aggregation"] = trial.suggest_categorical("reward_aggregation", ["sum", "mean"])
    p["distance_reward"] = trial.suggest_categorical("distance_reward", ["scaled", "sign"])
    p["cosine_heading"] = trial.suggest_categorical("cosine_heading", ["after", "before"])
    p["after_arrival"] = trial.suggest_categorical("after_arrival", ["learn", "stop", "remove"])
    p["episode_end"] = trial.suggest_categorical("episode_end", ["steps", "first_arrival", "last_arrival"])
    p["reward_baseline"] = trial.suggest_categorical("reward_baseline", ["none", "running_mean", "cone"])
    if p["reward_baseline"] == "running_mean":
        p["baseline_rate"] = trial.suggest_float("baseline_rate", 1e-3, 0.3, log=True)
    p["glow"] = trial.suggest_categorical("glow", ["agent", "shared"])
    p["arrival_radius"] = trial.suggest_float("arrival_radius", 5.0, 60.0)
    return p


class CandidateSpace:
    """A fixed list of readings instead of :func:`suggest` (a planted-reading check, or a
    confirmation of a few readings): the trial picks one by index (picklable, module level)."""

    def __init__(self, readings: Sequence[Mapping[str, Any]]):
        self.readings = [dict(r) for r in readings]

    def __call__(self, trial) -> dict[str, Any]:
        return dict(self.readings[trial.suggest_categorical("candidate", list(range(len(self.readings))))])


def reading_config(base: Config, reading: Mapping[str, Any], rung: Rung, *, N: int | None = None,
                   steps: int | None = None, seed: int = 0) -> Config:
    """The training config of a reading at one rung (m = 15, the paper's scenario otherwise)."""
    agent = {k: v for k, v in reading.items() if k != "arrival_radius"}
    scen: dict[str, Any] = {}
    if "arrival_radius" in reading:
        scen["arrival_radius"] = float(reading["arrival_radius"])
    if N is not None:
        scen["N"] = int(N)
    if steps is not None:
        scen["steps"] = int(steps)
    try:
        return base.replace(agent=agent, scenario=scen,
                            training={"runs": rung.runs, "episodes": rung.episodes, "seed": int(seed),
                                      "snapshots": [], "checkpoint_every": 50})
    except ValueError as exc:
        raise SearchError(f"reading {dict(reading)}: {exc}") from None


def reading_key(reading: Mapping[str, Any]) -> str:
    """A short stable name of a reading (its training folder)."""
    text = json.dumps({k: reading[k] for k in sorted(reading)}, sort_keys=True, default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def evaluate_reading(cfg: Config, tdir: Path, rung: Rung, *, eval_steps: int | None = None,
                     progress: bool = False) -> dict[str, Any]:
    """Train ``cfg`` into ``tdir`` (resuming what is there), evaluate every final H on the
    rung's seeds; returns the figures (medians as :func:`.calibrate.aggregate`), the group
    errors, the objective and the per-run policy figures."""
    from pssim.training import read_training_config, train

    t0 = time.perf_counter()
    resume = (tdir / "manifest.json").exists()
    force = False
    if resume:  # a trial killed at a later rung and run again: its folder is ahead of this rung
        have = read_training_config(tdir).training
        if have.episodes > cfg.training.episodes or have.runs > cfg.training.runs:
            resume, force = False, True  # the same seeds retrain it exactly
    summ = train(cfg, tdir, workers=1, resume=resume, force=force, progress=progress, command="reproduce search")
    t_train = time.perf_counter() - t0
    pols = [({"name": tdir.name, "run": pr["run"]}, Policy.load(tdir / pr["policy"])) for pr in summ["per_run"]]
    seeds = list(range(FIRST_EVAL_SEED, FIRST_EVAL_SEED + rung.seeds))
    steps = int(eval_steps) if eval_steps is not None else cfg.scenario.steps
    rows = evaluate_rows(pols, cfg, cfg.scenario.N, seeds, steps, 1, False, None, desc="search: evaluate")
    figs = aggregate(rows)
    errors = obj.group_errors(figs)
    return {"figures": {k: figs.get(k) for k in obj.FIGURE_KEYS + ("elongation_steady", "first_arrival",
                                                                     "certainty", "state2_turn_deg",
                                                                     "state6_turn_deg")},
            "errors": errors, "objective": sum(errors.values()) / len(errors),
            "train_seconds": t_train, "eval_seconds": time.perf_counter() - t0 - t_train,
            "episodes_trained": int(sum(pr.get("episodes", cfg.training.episodes) for pr in summ["per_run"]))
            if summ.get("per_run") else 0}


def _storage(out: Path):
    import optuna

    return optuna.storages.RDBStorage(f"sqlite:///{out / 'study.db'}",
                                      engine_kwargs={"connect_args": {"timeout": 120}})


def make_pruner():
    """Successive halving: after rung r (reported at step 3**r) a trial goes on only while it is
    in the best third of the trials that finished rung r so far (the first one always goes on)."""
    import optuna

    return optuna.pruners.SuccessiveHalvingPruner(min_resource=1, reduction_factor=3, min_early_stopping_rate=0)


def _study(out: Path, seed: int, create: bool):
    import optuna

    import warnings

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True, group=True, n_startup_trials=16,
                                         constant_liar=True)
    pruner = make_pruner()
    if create:
        return optuna.create_study(study_name="reproduce", storage=_storage(out), sampler=sampler, pruner=pruner,
                                   direction="minimize", load_if_exists=True)
    return optuna.load_study(study_name="reproduce", storage=_storage(out), sampler=sampler, pruner=pruner)


def load_study(out: str | Path):
    """The study of a search folder (read-only use: reports, the held-out claims)."""
    out = Path(out)
    if not (out / "study.db").is_file():
        raise SearchError(f"{out}: no study.db (not a reproduce search folder)")
    return _study(out, 0, create=False)


def _objective_fn(out: Path, base: Config, rungs: Sequence[Rung], settings: dict[str, Any],
                  suggest_fn: Callable = suggest, groups=None, prune: bool = True) -> Callable:
    import optuna

    def run(trial) -> float:
        reading = suggest_fn(trial)
        key = reading_key(reading)
        trial.set_user_attr("reading", reading)
        trial.set_user_attr("key", key)
        value = math.inf
        for r, rung in enumerate(rungs):
            cfg = reading_config(base, reading, rung, N=settings.get("N"), steps=settings.get("train_steps"),
                                 seed=settings.get("seed", 0))
            res = evaluate_reading(cfg, out / "trials" / key, rung, eval_steps=settings.get("eval_steps"))
            if groups is not None:  # a planted target vector (tests)
                res["errors"] = obj.group_errors(res["figures"], groups)
                res["objective"] = sum(res["errors"].values()) / len(res["errors"])
            value = float(res["objective"])
            trial.set_user_attr(f"rung_{r}", {**res, "runs": rung.runs, "episodes": rung.episodes,
                                              "seeds": rung.seeds})
            # rung r is reported at step 3**r: the successive-halving pruner (min_resource 1,
            # reduction factor 3) decides rung r's promotion at exactly that step
            trial.report(value, 3 ** r)
            if prune and r < len(rungs) - 1 and trial.should_prune():
                raise optuna.TrialPruned()
        return value
    return run


def _search_job(job: dict[str, Any], progress=None) -> dict[str, Any]:
    """One worker: run trials until ``trials`` are done in the study or ``deadline`` passes."""
    import optuna

    out = Path(job["out"])
    base = Config.from_dict(job["base"])
    rungs = [Rung(**r) for r in job["rungs"]]
    study = _study(out, int(job["seed"]) + 7919 * int(job["worker"]), create=False)
    space = job.get("space")
    # a fixed list of candidates runs every rung (a confirmation, not a race)
    fn = _objective_fn(out, base, rungs, job["settings"], space or suggest, job.get("groups"), prune=space is None)
    deadline = float(job["deadline"])
    n_done = 0
    while time.time() < deadline:
        finished = [t for t in study.get_trials(deepcopy=False)
                    if t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)]
        if len(finished) >= int(job["trials"]):
            break
        study.optimize(fn, n_trials=1, catch=(PssimError,))  # one bad trial is recorded as failed, not fatal
        n_done += 1
        if progress is not None:
            progress(1)
    return {"worker": job["worker"], "trials": n_done}


def _recover(study) -> int:
    """Trials left RUNNING by a killed search: marked failed and their readings queued again
    (their training folders resume where the checkpoint left them). Returns how many."""
    import optuna

    n = 0
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study._storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)  # noqa: SLF001
        study.enqueue_trial(t.params, skip_if_exists=False)
        n += 1
    return n


def run_search(out: str | Path, *, trials: int = 200, hours: float = 2.0, workers: int = 2, seed: int = 0,
               resume: bool = False, force: bool = False, progress: bool = True, scheduler: str | None = None,
               rungs: Sequence[Rung] = RUNGS, N: int | None = None, train_steps: int | None = None,
               eval_steps: int | None = None, base: Config | None = None,
               candidates: Sequence[Mapping[str, Any]] | None = None, groups=None) -> dict[str, Any]:
    """Run (or resume) the search for at most ``trials`` finished trials or ``hours`` of wall
    time, then write trials.csv, search.json and search.md; returns the summary.

    ``candidates``: search only these readings, each queued once in the given order (else
    the whole :func:`suggest` space); ``groups``: a planted target vector
    (:func:`.objective.planted_groups`) instead of the paper's."""
    from pssim.runner import run_jobs

    for name, val, low in (("trials", trials, 1), ("workers", workers, 1)):
        if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < low:
            raise SearchError(f"{name} must be an integer >= {low}, got {val!r}")
    if not (isinstance(hours, (int, float)) and math.isfinite(hours) and hours > 0):
        raise SearchError(f"hours must be a positive number, got {hours!r}")
    out = Path(out)
    base = load_preset("paper") if base is None else base
    settings = {"N": N, "train_steps": train_steps, "eval_steps": eval_steps, "seed": 0}
    plan = {"rungs": [r.__dict__ for r in rungs], "settings": settings, "base": base.to_dict()}
    if resume:
        if not (out / "study.db").is_file():
            raise SearchError(f"{out}: nothing to resume (no study.db)")
        saved = json.loads((out / "search.toml").read_text()) if (out / "search.toml").is_file() else None
        if saved is not None and (saved["rungs"] != plan["rungs"] or saved["settings"] != plan["settings"]):
            raise SearchError(f"{out}: the search there ran with other rungs or settings ({saved['rungs']}, "
                              f"{saved['settings']}); resume it with the same options")
    else:
        prepare_output_dir(out, force, SearchError, command="reproduce search", owned=OWNED)
        atomic_write_text(out / "search.toml", json.dumps(plan, indent=1) + "\n")
    study = _study(out, seed, create=True)
    recovered = _recover(study) if resume else 0
    if candidates is not None and not resume:
        for i in range(len(candidates)):
            study.enqueue_trial({"candidate": i})
    deadline = time.time() + float(hours) * 3600.0
    jobs = [{"out": str(out), "base": base.to_dict(), "rungs": plan["rungs"], "settings": settings, "seed": seed,
             "worker": w, "trials": int(trials), "deadline": deadline,
             "space": CandidateSpace(candidates) if candidates is not None else None, "groups": groups}
            for w in range(int(workers))]
    t0 = time.perf_counter()
    run_jobs(_search_job, jobs, workers=int(workers), scheduler=scheduler, desc="search", unit="trial",
             progress=progress, total=int(trials), report=True)
    summary = write_report(out)
    summary["session"] = {"wall_seconds": time.perf_counter() - t0, "workers": int(workers),
                          "recovered_trials": recovered}
    return summary


# -- the report ---------------------------------------------------------------------------
def trial_rows(study) -> list[dict[str, Any]]:
    """One row per (trial, rung reached), from the study's user attributes."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        reading = t.user_attrs.get("reading")
        if reading is None:
            continue
        for r in range(16):
            res = t.user_attrs.get(f"rung_{r}")
            if res is None:
                break
            row = {"trial": t.number, "state": t.state.name, "rung": r, "key": t.user_attrs.get("key"),
                   "runs": res["runs"], "episodes": res["episodes"], "seeds": res["seeds"],
                   "objective": res["objective"], **{f"error_{g}": res["errors"][g] for g in obj.GROUP_NAMES},
                   **{k: res["figures"].get(k) for k in res["figures"]},
                   "train_seconds": res["train_seconds"], "eval_seconds": res["eval_seconds"],
                   "reading": json.dumps(reading, default=float)}
            rows.append(row)
    return rows


def _last_rungs(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each trial's highest rung row (its training folder holds that many episodes per run)."""
    top: dict[int, dict[str, Any]] = {}
    for r in rows:
        if r["trial"] not in top or r["rung"] > top[r["trial"]]["rung"]:
            top[r["trial"]] = r
    return list(top.values())


def best_rows(rows: list[dict[str, Any]]) -> tuple[int | None, list[dict[str, Any]]]:
    """The fixed rule: among each trial's highest rung, the rows at the highest rung reached;
    sorted by objective (ties: lower trial). Returns (that rung, rows)."""
    top = _last_rungs(rows)
    if not top:
        return None, []
    hi = max(r["rung"] for r in top)
    sel = sorted((r for r in top if r["rung"] == hi), key=lambda r: (r["objective"], r["trial"]))
    return hi, sel


def table_distances(out: Path, rows: Sequence[dict[str, Any]], tables: str | Path) -> None:
    """Each row's learned H against the rule tables of ``pssim reproduce tables`` (``tables``:
    its folder): the median over the row's final policies of the distance to the nearest table
    (mean total variation per state, :func:`.tables.table_distance`) and that table's name, so a
    reader sees whether learning approaches a table that gives the paper's figures."""
    from .tables import load_tables, nearest_table

    tabs = load_tables(tables)
    for r in rows:
        pols = [Policy.load(f) for f in sorted((out / "trials" / str(r["key"])).glob("run_*/policy.json"))]
        near = [nearest_table(p, tabs) for p in pols if p.m == tabs[0][1].m]
        if near:
            r["table_distance"] = float(np.median([n["distance"] for n in near]))
            names = [n["name"] for n in near]
            r["nearest_table"] = max(set(names), key=names.count)


def write_report(out: str | Path, tables: str | Path | None = None) -> dict[str, Any]:
    """trials.csv, search.json and search.md from the study in ``out`` (with ``tables``, a
    ``reproduce tables`` folder: each best reading's distance to the nearest rule table)."""
    out = Path(out)
    study = load_study(out)
    rows = trial_rows(study)
    write_csv(out / "trials.csv", rows)
    per_rung: dict[int, dict[str, Any]] = {}
    cpu = 0.0
    for r in rows:
        d = per_rung.setdefault(r["rung"], {"trials": 0, "runs": r["runs"], "episodes": r["episodes"],
                                            "seeds": r["seeds"], "cpu_seconds": 0.0})
        d["trials"] += 1
        d["cpu_seconds"] += r["train_seconds"] + r["eval_seconds"]
        cpu += r["train_seconds"] + r["eval_seconds"]
    states: dict[str, int] = {}
    for t in study.get_trials(deepcopy=False):
        states[t.state.name] = states.get(t.state.name, 0) + 1
    hi, ranked = best_rows(rows)
    if tables is not None:
        table_distances(out, ranked[:5], tables)
    front_rows = []
    if ranked:
        pts = [[r[f"error_{g}"] for g in obj.GROUP_NAMES] for r in ranked]
        front_rows = [ranked[i] for i in obj.pareto_front(pts)]
    plan = json.loads((out / "search.toml").read_text()) if (out / "search.toml").is_file() else {}
    summary = {
        "format": "pssim-reproduce-search", "rule": "lowest objective among the trials that reached the highest "
        "rung reached; ties to the lower trial", "rungs": plan.get("rungs"), "settings": plan.get("settings"),
        "coverage": {"trials": states, "per_rung": {str(k): v for k, v in sorted(per_rung.items())},
                     "cpu_hours": cpu / 3600.0,
                     "episodes": int(sum(r["runs"] * r["episodes"] for r in _last_rungs(rows)))},
        "objective": {g: [{"key": t.key, "paper": t.paper, "scale": t.scale} for t in terms]
                      for g, terms in obj.GROUPS.items()},
        "highest_rung": hi, "best": ranked[:5], "pareto_front": front_rows,
        "top_rung": [{k: r.get(k) for k in ("trial", "objective") + obj.FIGURE_KEYS} for r in ranked],
    }
    atomic_write_text(out / "search.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    atomic_write_text(out / "search.md", format_markdown(summary))
    return summary


def publish(out: str | Path, dest: str | Path, top: int = 5, tables: str | Path | None = None) -> list[str]:
    """The small, committable form of a search: its study (``study.db``: a later session resumes
    the study from it; trials whose training folders are gone train again), ``search.toml``,
    ``trials.csv``, ``search.json``, ``search.md``, and the final policies of the ``top`` best
    readings (``policies/trial_NNNN_run_RRR.json``). Never the training folders."""
    import shutil

    out, dest = Path(out), Path(dest)
    summary = write_report(out, tables=tables)
    dest.mkdir(parents=True, exist_ok=True)
    files = []
    for name in ("study.db", "search.toml", "trials.csv", "search.json", "search.md"):
        if (out / name).is_file():
            shutil.copyfile(out / name, dest / name)
            files.append(name)
    (dest / "policies").mkdir(exist_ok=True)
    for r in summary["best"][:top]:
        for f in sorted((out / "trials" / str(r["key"])).glob("run_*/policy.json")):
            name = f"policies/trial_{r['trial']:04d}_{f.parent.name}.json"
            shutil.copyfile(f, dest / name)
            files.append(name)
    return files


def _f(v: Any, nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


PAPER_ROW = {"polarization_aligned": 0.99, "success_rate": 1.0, "polarization_mean": 0.95,
             "polarization_after_arrival": 0.98, "conflict_miss": 0.0, "entropy": 0.44, "deterministic_rows": 6,
             "elongation_peak": "7.9-8.3"}


def format_markdown(summary: dict[str, Any]) -> str:
    cov = summary["coverage"]
    lines = ["# Reproduction search (issue 21)", "",
             f"Trials: {cov['trials']}; worker-hours {cov['cpu_hours']:.2f} (the trials' wall time, one core each; "
             f"on a shared machine the CPU time is less); episodes trained {cov['episodes']}.", "",
             "| rung | runs x episodes | eval seeds | trials | worker-hours |", "|---|---|---|---|---|"]
    for k, v in cov["per_rung"].items():
        lines.append(f"| {k} | {v['runs']} x {v['episodes']} | {v['seeds']} | {v['trials']} | "
                     f"{v['cpu_seconds'] / 3600:.2f} |")
    keys = list(PAPER_ROW)
    head = ["trial", "objective"] + [f"err {g}" for g in obj.GROUP_NAMES] + keys
    lines += ["", f"Rule: {summary['rule']}. Highest rung reached: {summary['highest_rung']}.", "",
              "## Best readings", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
              "| paper | 0 | " + " | ".join("0" for _ in obj.GROUP_NAMES) + " | "
              + " | ".join(str(PAPER_ROW[k]) for k in keys) + " |"]
    for r in summary["best"]:
        lines.append("| " + " | ".join([str(r["trial"]), _f(r["objective"])] +
                                       [_f(r[f"error_{g}"]) for g in obj.GROUP_NAMES] +
                                       [_f(r.get(k)) for k in keys]) + " |")
    near = [r for r in summary["best"] if "table_distance" in r]
    if near:
        lines += ["", "Distance of each best reading's learned H to the nearest rule table of `reproduce tables` "
                      "(median over its runs; mean total variation per state, 0 = the table, 1 = no state alike):", ""]
        lines += [f"- trial {r['trial']}: {r['table_distance']:.2f} to {r['nearest_table']}" for r in near]
    lines += ["", "## Pareto front over the four groups (at the highest rung)", ""]
    for r in summary["pareto_front"]:
        errs = ", ".join(f"{g} {r[f'error_{g}']:.2f}" for g in obj.GROUP_NAMES)
        lines.append(f"- trial {r['trial']} ({errs}): `{r['reading']}`")
    lines += ["", "Readings of the best:", ""]
    lines += [f"- trial {r['trial']}: `{r['reading']}`" for r in summary["best"]]
    return "\n".join(lines) + "\n"


__all__ = ["RUNGS", "Rung", "SearchError", "CandidateSpace", "suggest", "reading_config", "reading_key", "evaluate_reading",
           "run_search", "write_report", "load_study", "publish", "trial_rows", "best_rows"]
