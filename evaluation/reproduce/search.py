"""``pssim reproduce search``: a multi-fidelity Bayesian search over the paper's lost numbers
and structural readings (issue 21, item 1).

Optuna's TPE sampler (multivariate, so interactions are modelled, not one factor at a time)
proposes a *reading*: every lost number and every reading of docs/model.md section 6.1 at
once (:data:`SPACE`). A trial trains it on the fast path and evaluates every final H frozen
on fixed seeds, rung by rung (:data:`RUNGS`: more runs, more episodes, more seeds); after
each rung it reports the objective of :mod:`.objective` and Optuna's successive-halving
pruner stops the trials that are not in the best third of their rung. A trial's training
folder grows from rung to rung (``pssim train --resume``), so no episode is trained twice.

The report (``trials.csv``, ``search.json``, ``search.md``, the fixed rule) is
:mod:`.search_report`'s. Layout of ``out``::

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
from pssim.fileio import atomic_write_text, prepare_output_dir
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


@dataclass(frozen=True)
class TrialScale:
    """How every trial of a search trains and is evaluated: its ``rungs`` (:data:`RUNGS`), the
    agents ``N``, the steps per training episode ``train_steps`` and the evaluation steps
    ``eval_steps`` (None: the paper scenario's). A resumed search must have the same. Checked
    when made: one :class:`SearchError` line."""

    rungs: Sequence[Rung] = RUNGS
    N: int | None = None
    train_steps: int | None = None
    eval_steps: int | None = None
    #: the trials' training arithmetic ("float64" or "float32"; None: float64). float32 trains
    #: x1.2-1.3 faster and gave the float64 protocol's figures (docs/results/protocol_float32_h64);
    #: evaluation is float64 either way
    precision: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rungs", tuple(self.rungs))
        if not self.rungs or not all(isinstance(r, Rung) for r in self.rungs):
            raise SearchError(f"rungs must be one or more Rung(runs, episodes, seeds), got {self.rungs!r}")
        for name in ("N", "train_steps", "eval_steps"):
            val = getattr(self, name)
            if val is not None and (isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1):
                raise SearchError(f"{name} must be an integer >= 1 (or None: the paper's), got {val!r}")
        if self.precision not in (None, "float64", "float32"):
            raise SearchError(f"precision must be 'float64' or 'float32', got {self.precision!r}")

    def settings(self) -> dict[str, Any]:
        """The trials' settings as the search's plan (``search.toml``) records them (``precision``
        only when float32: a float64 search's plan is what it was before the option existed, so
        such searches resume)."""
        out = {"N": self.N, "train_steps": self.train_steps, "eval_steps": self.eval_steps, "seed": 0}
        if self.precision == "float32":
            out["precision"] = "float32"
        return out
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
                   steps: int | None = None, seed: int = 0, precision: str | None = None) -> Config:
    """The training config of a reading at one rung (m = 15, the paper's scenario otherwise;
    ``precision`` the training's arithmetic, None: the base's)."""
    agent = {k: v for k, v in reading.items() if k != "arrival_radius"}
    if precision is not None:
        agent["precision"] = precision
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
                                 seed=settings.get("seed", 0), precision=settings.get("precision"))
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


def _prepare(out: Path, plan: dict[str, Any], resume: bool, force: bool) -> None:
    """A new search's folder and plan, or a check that the search to resume ran with this plan."""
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


def run_search(out: str | Path, scale: TrialScale = TrialScale(), *, trials: int = 200, hours: float = 2.0,
               workers: int = 2, seed: int = 0, resume: bool = False, force: bool = False, progress: bool = True,
               scheduler: str | None = None, base: Config | None = None,
               candidates: Sequence[Mapping[str, Any]] | None = None, groups=None) -> dict[str, Any]:
    """Run (or resume) the search for at most ``trials`` finished trials or ``hours`` of wall
    time, every trial at ``scale``, then write trials.csv, search.json and search.md; returns
    the summary.

    ``candidates``: search only these readings, each queued once in the given order (else
    the whole :func:`suggest` space); ``groups``: a planted target vector
    (:func:`.objective.planted_groups`) instead of the paper's."""
    from pssim.runner import run_jobs

    from .search_report import write_report

    for name, val, low in (("trials", trials, 1), ("workers", workers, 1)):
        if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < low:
            raise SearchError(f"{name} must be an integer >= {low}, got {val!r}")
    if not (isinstance(hours, (int, float)) and math.isfinite(hours) and hours > 0):
        raise SearchError(f"hours must be a positive number, got {hours!r}")
    out = Path(out)
    base = load_preset("paper") if base is None else base
    settings = scale.settings()
    plan = {"rungs": [r.__dict__ for r in scale.rungs], "settings": settings, "base": base.to_dict()}
    _prepare(out, plan, resume, force)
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


__all__ = ["RUNGS", "Rung", "SearchError", "CandidateSpace", "suggest", "reading_config", "reading_key", "evaluate_reading",
           "run_search", "load_study", "make_pruner", "TrialScale"]
