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
median (:func:`.protocol.median_ci`), as the protocol does. The report's section 4
(:func:`experiment_claims`) reads them.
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
TOL = {"polarization": 0.025, "polarization_coarse": 0.05, "elongation": 1.0, "entropy": 0.125, "success": 0.05}


def _setting(exp: dict[str, Any], **match) -> dict[str, Any] | None:
    for s in exp["settings"]:
        if all((s.get(k) == v) or (isinstance(v, float) and isinstance(s.get(k), float) and abs(s[k] - v) < 1e-9)
               for k, v in match.items()):
            return s
    return None


def _med(s: dict[str, Any] | None, f: str) -> float | None:
    return None if s is None or not isinstance(s.get(f), dict) else s[f]["median"]


def format_cell(s: dict[str, Any] | None, f: str, nd: int = 2) -> str:
    if s is None or not isinstance(s.get(f), dict) or s[f]["median"] is None:
        return "-"
    d = s[f]

    def fmt(x):
        return "-" if x is None else (f"{x:.0f}" if abs(x) >= 1000 else f"{x:.{nd}f}")
    text = f"{fmt(d['median'])} [{fmt(d['lo'])}, {fmt(d['hi'])}]"
    if d.get("ci_lo") is not None and d["n"] > 1:
        text += f"; CI {fmt(d['ci_lo'])}-{fmt(d['ci_hi'])}"
    return text


def near(paper: float, s: dict[str, Any] | None, f: str, tol: float) -> bool | None:
    """The paper's value inside the bootstrap CI of our median, or within ``tol`` of it
    (:func:`.report.matches`, the one rule)."""
    from .report import matches

    if s is None or not isinstance(s.get(f), dict) or s[f]["median"] is None:
        return None
    d = s[f]
    return matches(paper, d["median"], d.get("ci_lo"), d.get("ci_hi"), tol)


def _verdict(ok: bool | None, others: Sequence[bool | None] = ()) -> str:
    from .report import verdict

    return verdict(ok, list(others))


def _scale_text(exp: dict[str, Any], frozen: bool) -> str:
    sc = exp["scale"]
    seeds = len(sc.get("eval_seeds") or []) or "?"
    if frozen:
        n = exp["settings"][0]["runs"] if exp["settings"] else 0
        return f"{n} protocol policies x {seeds} seeds x {sc.get('eval_steps')} steps"
    return (f"{sc.get('runs')} runs x {sc.get('episodes')} episodes x {sc.get('train_steps')} steps, "
            f"{seeds} seeds each")


def experiment_claims(res: dict[str, Any], moderate: dict[str, Any] | None) -> list[tuple[str, ...]]:
    """(section, claim, paper, ours, scale, verdict) rows for every item-4 claim with a result.

    ``moderate``: a protocol's distributions at the training experiments' scale (m = 15,
    balanced weights), the reference of the contrast claims."""
    ex = res.get("experiments", {})
    rows: list[tuple[str, ...]] = []

    def mod(f: str) -> float | None:
        return None if moderate is None else (moderate.get(f) or {}).get("median")

    def mod_cell(f: str) -> str:
        v = mod(f)
        return "-" if v is None else f"{v:.2f}"

    if "granularity" in ex:
        g = ex["granularity"]
        sc = _scale_text(g, False) + "; moderate: the protocol at the same episodes"
        coarse, fine = _setting(g, m=5.0), _setting(g, m=35.0)
        pm = _med(coarse, "polarization_mean")
        drop = None if pm is None or mod("polarization_mean") is None else mod("polarization_mean") - pm > TOL["polarization_coarse"]
        ok = near(0.56, coarse, "polarization_mean", TOL["polarization_coarse"])
        rows.append(("granularity", "coarse m: average alignment drops to 0.56", "0.56",
                     f"m = 5: {format_cell(coarse, 'polarization_mean')}; moderate {mod_cell('polarization_mean')}", sc,
                     _verdict(None if ok is None else bool(ok and drop))))
        rows.append(("granularity", "coarse m: peak elongation only 3.43", "3.43",
                     f"m = 5: {format_cell(coarse, 'elongation_peak')}", sc,
                     _verdict(near(3.43, coarse, "elongation_peak", TOL["elongation"]))))
        rows.append(("granularity", "fine m: strategy entropy 2.22", "2.22", f"m = 35: {format_cell(fine, 'entropy')}", sc,
                     _verdict(near(2.22, fine, "entropy", TOL["entropy"]))))
        vals = [(_med(coarse, "polarization_mean"), _med(fine, "polarization_mean"), mod("polarization_mean")),
                (_med(coarse, "elongation_peak"), _med(fine, "elongation_peak"), mod("elongation_peak"))]
        ok = None if any(v is None for t in vals for v in t) else all(t[2] > max(t[0], t[1]) for t in vals)
        rows.append(("granularity", "moderate m has the highest alignment (0.95) and the largest elongation (7.92)",
                     "non-monotone: moderate highest",
                     f"alignment coarse / moderate / fine {vals[0][0] or 0:.2f} / {vals[0][2] or 0:.2f} / "
                     f"{vals[0][1] or 0:.2f}; peak elongation {vals[1][0] or 0:.2f} / {vals[1][2] or 0:.2f} / "
                     f"{vals[1][1] or 0:.2f}", sc, _verdict(ok)))
    if "weights" in ex:
        w = ex["weights"]
        sc = _scale_text(w, False) + "; balanced: the protocol at the same episodes"
        cands = {name: _setting(w, w_d=a, w_o=b) for name, (a, b) in (("0.9:0.1", (0.9, 0.1)), ("1:0", (1.0, 0.0)))}

        def dd(s):
            ok = near(0.46, s, "polarization_mean", TOL["polarization_coarse"])
            pm = _med(s, "polarization_mean")
            drop = None if pm is None or mod("polarization_mean") is None else mod("polarization_mean") - pm > TOL["polarization_coarse"]
            return None if ok is None else bool(ok and drop)
        rows.append(("weights", "distance-dominated weights: polarization drops to 0.46", "0.46",
                     "; ".join(f"{n}: {format_cell(s, 'polarization_mean')}" for n, s in cands.items())
                     + f"; balanced {mod_cell('polarization_mean')}", sc + " (the paper's w_d was lost)",
                     _verdict(dd(cands["0.9:0.1"]), [dd(cands["1:0"])])))
        others = [s for s in w["settings"]]
        ok = None
        if mod("polarization_mean") is not None and others:
            ok = all(mod("polarization_mean") >= (_med(s, "polarization_mean") or 0) - TOL["polarization"]
                     and mod("elongation_peak") >= (_med(s, "elongation_peak") or 0) - TOL["elongation"] for s in others)
        best = max(others, key=lambda s: _med(s, "polarization_mean") or 0) if others else None
        rows.append(("weights", "balanced weights maximise polarization and elongation together (Pareto-optimal)",
                     "balanced best in both",
                     f"balanced {mod_cell('polarization_mean')} / {mod_cell('elongation_peak')}; best other "
                     f"{best['w_d'] if best else '-'}:{best['w_o'] if best else '-'} "
                     f"{_med(best, 'polarization_mean') or 0:.2f} / {_med(best, 'elongation_peak') or 0:.2f}"
                     " (alignment / peak elongation)", sc, _verdict(ok)))
        succ = [s for s in others if (_med(s, "success") or 0) >= 0.5]
        tp = [(_med(s, "target_priority") or 0) for s in succ]
        rows.append(("weights", "target priority in the conflict states at every weight pair that navigates",
                     "yes", "; ".join(f"{s['w_d']}:{s['w_o']} {_med(s, 'target_priority') or 0:.2f} of runs"
                                      for s in succ) or "no pair navigates", sc,
                     _verdict(None if not succ else all(t >= 0.5 for t in tp))))
    if "noise" in ex:
        n = ex["noise"]
        sc = _scale_text(n, True)
        sig = [s for s in n["settings"]]
        hi = max(sig, key=lambda s: s["sigma_deg"])
        lo = min(sig, key=lambda s: s["sigma_deg"])
        ok = all((_med(s, "polarization_steady_mean") or 0) >= 0.9 for s in sig)
        rows.append(("noise", f"polarization stays high up to the largest noise (our threshold 0.9; the paper's "
                              f"numbers were lost)", "high",
                     "; ".join(f"{s['sigma_deg']:g} deg {_med(s, 'polarization_steady_mean') or 0:.2f}" for s in sig),
                     sc, _verdict(ok)))
        x = [s["sigma_deg"] for s in sig]
        y = [_med(s, "elongation_peak") for s in sig]
        rho = _spearman(x, y)
        ok = None if rho is None else bool(rho < 0 and (_med(lo, "elongation_peak") or 0) - (_med(hi, "elongation_peak") or 0) > TOL["elongation"])
        rows.append(("noise", "peak elongation decreases as noise grows", "decreasing",
                     "; ".join(f"{a:g} deg {b or 0:.2f}" for a, b in zip(x, y)) + f" (Spearman {rho if rho is not None else float('nan'):.2f})",
                     sc, _verdict(ok)))
        ok = (_med(hi, "polarization_aligned") or 0) < (_med(lo, "polarization_aligned") or 0) - TOL["polarization"]
        rows.append(("noise", "initial alignment takes longer with more noise (lower polarization at t = 100)",
                     "slower", f"{lo['sigma_deg']:g} deg {format_cell(lo, 'polarization_aligned')}; {hi['sigma_deg']:g} deg "
                                f"{format_cell(hi, 'polarization_aligned')}", sc, _verdict(ok)))
    if "targets" in ex:
        t = ex["targets"]
        sc = _scale_text(t, True)
        moving = [s for s in t["settings"] if str(s["case"]).startswith("moving")]
        default = min(moving, key=lambda s: abs(_speed(s["case"]) - 0.2828)) if moving else None
        rows.append(("targets", "moving target: peak elongation about 9.45", "9.45",
                     "; ".join(f"speed {_speed(s['case']):.2f}: {_med(s, 'elongation_peak') or 0:.2f}" for s in moving),
                     sc + " (the speed was lost: swept)",
                     _verdict(near(9.45, default, "elongation_peak", TOL["elongation"]),
                              [near(9.45, s, "elongation_peak", TOL["elongation"]) for s in moving])))
        rows.append(("targets", "moving target: polarization stays high while tracking (steady window)", "high",
                     "; ".join(f"speed {_speed(s['case']):.2f}: {_med(s, 'polarization_steady_mean') or 0:.2f}"
                               for s in moving), sc,
                     _verdict(None if default is None else (_med(default, "polarization_steady_mean") or 0) >= 0.9,
                              [(_med(s, "polarization_steady_mean") or 0) >= 0.9 for s in moving])))
        rot = [s for s in t["settings"] if s["case"] in ("x_axis", "y_axis")]
        rows.append(("targets", "rotated targets: 100% success", "100%",
                     "; ".join(f"{s['case']} {format_cell(s, 'success')}" for s in rot), sc,
                     _verdict(None if not rot else all((_med(s, "success") or 0) >= 1 - TOL["success"] for s in rot))))
        rows.append(("targets", "rotated targets: polarization converges to 1", "1",
                     "; ".join(f"{s['case']} {format_cell(s, 'polarization_steady_mean')}" for s in rot), sc,
                     _verdict(None if not rot else all(near(1.0, s, "polarization_steady_mean", 0.05) for s in rot))))
        rows.append(("targets", "rotated targets: steady elongation about 6.5", "6.5",
                     "; ".join(f"{s['case']} steady {format_cell(s, 'elongation_steady')}, peak {_med(s, 'elongation_peak') or 0:.2f}"
                               for s in rot), sc,
                     _verdict(None if not rot else all(near(6.5, s, "elongation_steady", TOL["elongation"]) for s in rot),
                              [all(near(6.5, s, "elongation_peak", TOL["elongation"]) for s in rot)] if rot else [])))
    if "scale" in ex:
        s_ = ex["scale"]
        sc = _scale_text(s_, True) + " (start radius as at N = 50)"
        sizes = sorted(s_["settings"], key=lambda s: s["N"])
        rows.append(("scale", "polarization converges to 1 at every group size", "1",
                     "; ".join(f"N = {s['N']:g}: {_med(s, 'polarization_steady_mean') or 0:.3f}" for s in sizes), sc,
                     _verdict(all(near(1.0, s, "polarization_steady_mean", 0.05) for s in sizes))))
        ref = _setting(s_, N=50.0)
        big = sizes[-1]
        ok = None
        if ref is not None and isinstance(big.get("elongation_steady"), dict) and big["elongation_steady"]["ci_hi"] is not None:
            # degraded = significantly lower: the largest N's median CI wholly below N = 50's
            ok = not big["elongation_steady"]["ci_hi"] < ref["elongation_steady"]["ci_lo"]
        rows.append(("scale", "steady elongation does not degrade as N grows (largest N's median CI not wholly below "
                              "N = 50's)", "no degradation",
                     "; ".join(f"N = {s['N']:g}: {format_cell(s, 'elongation_steady')}" for s in sizes), sc,
                     _verdict(ok)))
    if "queue" in ex:
        q = ex["queue"]
        sc = _scale_text(q, True).replace("protocol policies", "protocol policies (PS)") + "; baselines on the same seeds"
        ps = _setting(q, model="PS")
        vic = [s for s in q["settings"] if s["model"] == "vicsek"]
        vmax = max((_med(s, "elongation_peak") or 0) for s in vic) if vic else None
        ok = None if ps is None or vmax is None else (_med(ps, "elongation_peak") or 0) - vmax > TOL["elongation"]
        rows.append(("vicsek", "weighted Vicsek stays at a low elongation, well below PS's peak", "Vicsek << PS",
                     f"PS {format_cell(ps, 'elongation_peak')}; Vicsek w = " + ", ".join(
                         f"{s['w']:g}: {_med(s, 'elongation_peak') or 0:.2f}" for s in vic), sc, _verdict(ok)))
        if ps is not None:
            cc = ps.get("ccw_share", {"ccw": 0, "n": 0})
            p = _binom_two_sided(cc["ccw"], cc["n"])
            rows.append(("circling", "left- and right-handed turning equally likely (symmetry breaking)", "50 / 50",
                         f"{cc['ccw']} of {cc['n']} PS rollouts turn counter-clockwise after arrival"
                         + (f" (binomial p = {p:.2f})" if p is not None else ""), sc,
                         _verdict(None if p is None else p > 0.05)))
            rows.append(("circling", "the group rotates around the target as one body (polarization 0.98)", "0.98",
                         f"polarization after arrival {format_cell(ps, 'polarization_after_arrival')}; centroid turn "
                         f"{format_cell(ps, 'circling_turn_rate_abs', 4)} rad/step; ring radius {format_cell(ps, 'ring_radius', 0)}",
                         sc, _verdict(near(0.98, ps, "polarization_after_arrival", 0.1))))
    if "dqn" in ex:
        d = ex["dqn"]
        sc = _scale_text(d, False) + f" (= {d['scale'].get('agent_steps_per_run', 0):.3g} agent-steps per run, both)"
        dq, ps = _setting(d, model="DQN"), _setting(d, model="PS (same budget)")
        rows.append(("dqn", "DQN and PS both reach 100% navigation success", "100% / 100%",
                     f"DQN {format_cell(dq, 'success')}; PS {format_cell(ps, 'success')}", sc,
                     _verdict(None if dq is None or ps is None else
                              (_med(dq, "success") or 0) >= 0.95 and (_med(ps, "success") or 0) >= 0.95)))
        ok = None if dq is None or ps is None else bool(near(8.1, dq, "elongation_peak", TOL["elongation"])
                                                        and near(8.3, ps, "elongation_peak", TOL["elongation"]))
        rows.append(("dqn", "similar final elongation: DQN 8.1, PS 8.3", "8.1 / 8.3",
                     f"DQN {format_cell(dq, 'elongation_peak')}; PS {format_cell(ps, 'elongation_peak')}", sc, _verdict(ok)))
        lc = d.get("learning", {})
        lp, ld = lc.get("PS") or {}, lc.get("DQN") or {}
        a, b = lp.get("agent_steps_to_90pct"), ld.get("agent_steps_to_90pct")
        flat = [n for n, c in (("PS", lp), ("DQN", ld)) if c and not c.get("rises")]
        text = (f"PS {a if a is not None else '-'}; DQN {b if b is not None else '-'} agent-steps; mean reward "
                f"first -> final: PS {lp.get('first', float('nan')):.3f} -> {lp.get('final', float('nan')):.3f}, "
                f"DQN {ld.get('first', float('nan')):.3f} -> {ld.get('final', float('nan')):.3f}")
        if flat:
            text += f" ({' and '.join(flat)} does not rise by {100 * (RISE - 1):.0f}%: no convergence to time)"
        rows.append(("dqn", "PS converges slightly faster than DQN (agent-steps to 90% of the final reward)",
                     "PS faster", text, sc, _verdict(None if a is None or b is None or flat else a < b)))
        rows.append(("dqn", "parameters: DQN over 5000, PS 9 x m", "> 5000 / 135",
                     f"{d['dqn']['n_params']} / {d['ps_params']}", "architecture",
                     _verdict(d["dqn"]["n_params"] > 5000 and d["ps_params"] == 135)))
    return rows


def _speed(case: str) -> float:
    parts = str(case).split()
    try:
        return float(parts[1]) if len(parts) > 1 else float("nan")
    except ValueError:
        return float("nan")


def _spearman(x: Sequence[float], y: Sequence[float | None]) -> float | None:
    pts = [(a, b) for a, b in zip(x, y) if b is not None]
    if len(pts) < 3:
        return None
    rx = np.argsort(np.argsort([p[0] for p in pts])).astype(float)
    ry = np.argsort(np.argsort([p[1] for p in pts])).astype(float)
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def _binom_two_sided(k: int, n: int) -> float | None:
    """Exact two-sided binomial test of p = 1/2 (the sum of outcomes as unlikely as k)."""
    if n == 0:
        return None
    pmf = [math.comb(n, i) / 2 ** n for i in range(n + 1)]
    return float(min(1.0, sum(p for p in pmf if p <= pmf[k] * (1 + 1e-9))))


__all__ = ["PLAN_PATH", "ORDER", "load_plan", "run_experiments", "setting_distributions", "summarize",
           "experiment_claims", "ExperimentsError"]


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
