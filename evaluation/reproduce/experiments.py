"""The paper's other experiments with the adopted reading (issue 9, item 4), and their distributions.

:data:`PLAN` (``plan.toml`` beside this file) fixes every experiment's settings and scale: the
granularity and reward-weight sweeps (trained here, ``runs`` independent runs per setting), the
frozen experiments on every policy of a protocol (noise, rotated and moving targets with the
moving target's lost speed swept, group sizes, the queue comparison with weighted Vicsek and a
target seeker and the circling figures), and DQN against PS at the same budget in agent-steps.
:func:`run_experiments` runs them through :mod:`evaluation.experiments` (the same functions as
``pssim experiment``), one folder each under ``out``; ``resume`` skips the finished ones.

:func:`setting_distributions` turns an experiment's ``per_seed.csv`` into distributions over
runs: each run contributes the median of its seeds (and its policy figures), and each setting
gets the median over runs, the 2.5-97.5% spread of the runs and a bootstrap 95% interval of the
median (:func:`.protocol.median_ci`), as the protocol does. The report's section 3
(:func:`.claims.experiment_claims`) reads them.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config, load_preset
from pssim.errors import PssimError
from pssim.fileio import atomic_write_text, json_default

PLAN_PATH = Path(__file__).with_name("plan.toml")
#: the experiments in the order they run; which need a protocol's policies
ORDER = ("granularity", "weights", "noise", "targets", "scale", "queue", "dqn")
FROZEN = ("noise", "targets", "scale", "queue")
#: rollout figures summarised per setting
ROLLOUT = ("polarization_aligned", "polarization_steady_mean", "polarization_mean", "polarization_after_arrival",
           "elongation_steady", "elongation_peak", "longitudinal_order_steady", "first_arrival", "success",
           "circling_turn_rate", "circling_turn_rate_abs", "circling_handedness", "ring_radius")
POLICY = ("entropy", "deterministic_rows")
#: the row fields that name a setting, per experiment
KEYS = {"granularity": ("m",), "weights": ("w_d", "w_o"), "noise": ("sigma_deg",), "targets": ("case",),
        "scale": ("N",), "queue": ("model", "w"), "dqn": ("model",)}


class ExperimentsError(PssimError, ValueError):
    """A plan or result is invalid (one line)."""


def load_plan(path: str | Path | None = None) -> dict[str, Any]:
    p = PLAN_PATH if path is None else Path(path)
    try:
        plan = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ExperimentsError(f"{p}: no such plan file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ExperimentsError(f"{p}: not a readable TOML plan ({exc})") from None
    unknown = set(plan) - set(ORDER) - {"evaluation"}
    if unknown:
        raise ExperimentsError(f"{p}: unknown plan sections {sorted(unknown)} (known: evaluation, {', '.join(ORDER)})")
    ev = plan.get("evaluation", {})
    for k in ("seeds", "first_seed", "steps"):
        if not isinstance(ev.get(k), int):
            raise ExperimentsError(f"{p}: [evaluation] {k} must be an integer")
    return plan


def _pairs(texts: Sequence[str]) -> list[tuple[float, float]]:
    out = []
    for t in texts:
        a, _, b = str(t).partition(":")
        try:
            out.append((float(a), float(b)))
        except ValueError:
            raise ExperimentsError(f"weights: pair {t!r} is not W_D:W_O") from None
    return out


def run_experiments(out: str | Path, *, policies: str | Path | None, plan: dict[str, Any] | None = None,
                    only: Sequence[str] | None = None, workers: int = 2, resume: bool = False,
                    progress: bool = True, cfg: Config | None = None) -> dict[str, Any]:
    """Run the plan's experiments into ``out/<name>``; returns :func:`summarize`'s result.

    ``policies``: the protocol's policy folder (every run's final H) for the frozen experiments.
    ``resume``: skip an experiment whose folder holds a ``summary.json``.
    """
    from evaluation import experiments as E

    plan = load_plan() if plan is None else plan
    names = [n for n in ORDER if n in plan and (only is None or n in only)]
    if only is not None:
        bad = sorted(set(only) - set(ORDER))
        if bad:
            raise ExperimentsError(f"unknown experiments {bad} (known: {', '.join(ORDER)})")
    out = Path(out)
    todo = [n for n in names if not (resume and (out / n / "summary.json").exists())]
    if any(n in FROZEN for n in todo):
        if policies is None or not Path(policies).is_dir():
            raise ExperimentsError(f"--policies must be a folder of policies (a protocol's policies/), got {policies!r}")
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_preset("paper") if cfg is None else cfg
    ev = plan["evaluation"]
    kw = {"cfg": cfg, "seeds": ev["seeds"], "first_seed": ev["first_seed"], "steps": ev["steps"], "workers": workers,
          "progress": progress}
    for name in todo:
        d = out / name
        force = resume and d.exists()  # an unfinished folder of this plan is redone
        p = plan[name]
        if name == "granularity":
            E.granularity_sweep(d, p["m"], p.get("theta_max_deg", 35.0), runs=p["runs"], episodes=p["episodes"],
                                train_steps=p["train_steps"], force=force, **kw)
        elif name == "weights":
            E.reward_weight_sweep(d, _pairs(p["pairs"]), runs=p["runs"], episodes=p["episodes"],
                                  train_steps=p["train_steps"], force=force, **kw)
        elif name == "noise":
            E.noise_robustness(d, p["sigmas"], policy=policies, force=force, **kw)
        elif name == "targets":
            E.target_generalization(d, policy=policies, moving_velocity=tuple(p["direction"]), distance=p["distance"],
                                    moving_speeds=p["moving_speeds"], force=force, **kw)
        elif name == "scale":
            E.group_size_scaling(d, p["sizes"], policy=policies, force=force, **kw)
        elif name == "queue":
            E.queue_comparison(d, p["w"], policy=policies, force=force, **kw)
        elif name == "dqn":
            E.dqn_comparison(d, runs=p["runs"], episodes=p["episodes"], train_steps=p["train_steps"], force=force,
                             **kw)
    return summarize(out)


# -- distributions over runs ----------------------------------------------------------------------
def _num(v: str | None) -> float | None:
    if v is None or v == "":
        return None
    if v in ("True", "False"):
        return 1.0 if v == "True" else 0.0
    try:
        x = float(v)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _key(v: str | None):
    x = _num(v)
    return v if x is None else x


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def setting_distributions(rows: list[dict[str, str]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """Per setting (``keys``, first-seen order): ``runs`` and, per figure, the median over runs of each
    run's seed median (policy figures: the run's own), its spread and the median's bootstrap CI.

    Rows without a ``run`` (one policy, or a hand-set baseline) take their seeds as the units:
    the median, spread and interval are then over seeds."""
    from .protocol import median_ci

    groups: dict[tuple, dict[Any, list[dict[str, str]]]] = {}
    for r in rows:
        k = tuple(_key(r.get(c)) for c in keys)
        unit = r.get("run") or f"seed {r.get('seed')}"
        groups.setdefault(k, {}).setdefault(unit, []).append(r)
    out = []
    for k, runs in groups.items():
        row: dict[str, Any] = dict(zip(keys, k))
        row["runs"] = len(runs)
        row["rollouts"] = sum(len(v) for v in runs.values())
        per_run: dict[str, list[float | None]] = {}
        for sel in runs.values():
            for f in ROLLOUT:
                vals = [x for x in (_num(s.get(f)) for s in sel) if x is not None]
                per_run.setdefault(f, []).append(float(np.median(vals)) if vals else None)
            for f in POLICY:
                per_run.setdefault(f, []).append(_num(sel[0].get(f)))
            both = [s.get("conflict_2") == "target" and s.get("conflict_6") == "target" for s in sel[:1]]
            if sel[0].get("conflict_2") is not None:
                per_run.setdefault("target_priority", []).append(float(both[0]))
        for f, vals in per_run.items():
            v = [x for x in vals if x is not None]
            if not v:
                row[f] = {"median": None, "lo": None, "hi": None, "ci_lo": None, "ci_hi": None, "n": 0}
                continue
            lo, hi = np.percentile(v, [2.5, 97.5])
            clo, chi = median_ci(v)
            row[f] = {"median": float(np.median(v)), "lo": float(lo), "hi": float(hi), "ci_lo": clo, "ci_hi": chi,
                      "n": len(v)}
        if "circling_turn_rate" in runs[next(iter(runs))][0]:  # handedness over every rollout with a turn
            signs = [_num(s.get("circling_turn_rate")) for sel in runs.values() for s in sel]
            signs = [x for x in signs if x is not None and x != 0]
            row["ccw_share"] = {"ccw": sum(1 for x in signs if x > 0), "n": len(signs)}
        out.append(row)
    return out


def summarize(out: str | Path) -> dict[str, Any]:
    """``experiments.json``: each finished experiment's scale and its per-setting distributions."""
    out = Path(out)
    res: dict[str, Any] = {"format": "pssim-experiments", "statistic":
                           "per run: the median of its seeds (policy figures: its final H); per setting: median "
                           "over runs, 2.5-97.5% spread of the runs (lo, hi), bootstrap 95% interval of the median "
                           "(ci_lo, ci_hi)", "experiments": {}}
    for name in ORDER:
        d = out / name
        if not (d / "summary.json").exists():
            continue
        summ = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        entry = {"scale": summ.get("scale", {}), "settings": setting_distributions(read_rows(d / "per_seed.csv"),
                                                                                   KEYS[name])}
        if name == "dqn":
            entry["dqn"] = {k: summ["dqn"].get(k) for k in ("n_params", "runs", "train_seconds")}
            entry["ps_params"] = summ["ps"]["n_params"]
            entry["learning"] = _learning(d, summ)
        res["experiments"][name] = entry
    atomic_write_text(out / "experiments.json", json.dumps(res, indent=1, default=json_default) + "\n")
    return res


#: a learning curve "rises" when its final reward (mean of the last 3 episodes) is at least this
#: times its first episode's; only then can its convergence speed be read from it
RISE = 1.05


def _learning(d: Path, summ: dict[str, Any]) -> dict[str, Any]:
    """Median reward per episode over runs for DQN and same-budget PS, and the agent-steps at which
    each first reaches 90% of its own final reward (mean of the last 3 episodes); whether it rises."""
    per_ep = summ["scale"]["train_steps"] * summ["scale"]["train_N"]
    curves = {}
    dqn_logs = sorted(d.glob("dqn_log_run*.csv")) or [d / "dqn_log.csv"]
    ps_logs = sorted((d / "train" / "ps_same_budget").glob("run_*/log.csv"))
    for name, logs in (("DQN", dqn_logs), ("PS", ps_logs)):
        ys = [[float(r["mean_reward"]) for r in read_rows(p)] for p in logs if p.exists()]
        if not ys:
            continue
        n = min(len(y) for y in ys)
        med = np.median(np.array([y[:n] for y in ys]), axis=0)
        final = float(np.mean(med[-3:]))
        first = float(med[0])
        reach = next((i + 1 for i, y in enumerate(med) if y >= 0.9 * final), None) if final > 0 else None
        curves[name] = {"median_reward": med.round(5).tolist(), "runs": len(ys), "first": first, "final": final,
                        "rises": bool(final >= RISE * first), "episodes_to_90pct": reach,
                        "agent_steps_to_90pct": None if reach is None else reach * per_ep}
    return curves


# -- the report's claims ----------------------------------------------------------------------------
#: tolerances of the item-4 claims (fixed with the plan, before the results): half a scale unit
#: (the report's verdicts, :mod:`.claims`)
TOL = {"polarization": 0.025, "polarization_coarse": 0.05, "elongation": 1.0, "entropy": 0.125, "success": 0.05}


__all__ = ["PLAN_PATH", "ORDER", "TOL", "load_plan", "run_experiments", "setting_distributions", "summarize",
           "publish", "ExperimentsError"]


#: what :func:`publish` copies from each experiment folder (patterns), beside its final policies
PUBLISHED = ("table.csv", "per_seed.csv", "summary.json", "policies.csv", "*.png", "dqn_log*.csv", "dqn_run*.json",
             "dqn.json")


def publish(out: str | Path, dest: str | Path) -> list[str]:
    """The committable form of a ``reproduce experiments`` folder in ``dest``: experiments.json,
    each experiment's tables, summary and figures, and every trained run's final policy
    (``<experiment>/policies/<setting>/run_XXX.json``); not the training logs, checkpoints or
    the self-contained HTML pages. Returns the files written."""
    import shutil

    out, dest = Path(out), Path(dest)
    if not (out / "experiments.json").exists():
        raise ExperimentsError(f"{out}: no experiments.json (run pssim reproduce experiments first)")
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "experiments.json", dest / "experiments.json")
    written = ["experiments.json"]
    res = json.loads((out / "experiments.json").read_text(encoding="utf-8"))
    for name in res["experiments"]:
        src, dst = out / name, dest / name
        dst.mkdir(parents=True, exist_ok=True)
        for pattern in PUBLISHED:
            for f in sorted(src.glob(pattern)):
                shutil.copyfile(f, dst / f.name)
                written.append(f"{name}/{f.name}")
        for pol in sorted(src.glob("train/*/run_*/policy.json")):
            setting, run = pol.parent.parent.name, pol.parent.name
            (dst / "policies" / setting).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(pol, dst / "policies" / setting / f"{run}.json")
            written.append(f"{name}/policies/{setting}/{run}.json")
    return written
