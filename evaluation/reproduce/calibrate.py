"""The calibration study of the numbers the paper's text lost (issue 9, item 1).

Each *reading* is a set of overrides of the ``paper`` preset's agent (docs/model.md
section 12 lists what is lost). For each reading, ``runs`` independent runs train for
``episodes`` full episodes at N = 50, every run's final H is evaluated on the same
``seeds`` rollouts, and the figures are scored against the paper's target vector
(:mod:`.targets`):

- stage 1, every reading, the paper's moderate setting (m = 15, w_d = w_o = 0.5);
- stage 2, the ``top`` readings by their stage-1 score: coarse granularity (m = 5), fine
  granularity (m = 35), both at theta_max = 35 deg, and distance-dominated weights
  (w_d, w_o) = (0.9, 0.1). The paper's values of these three settings are lost too, so
  they are this study's choice, fixed before it ran.

Layout of ``out``::

    train/<reading>[__<setting>]/   pssim training folders (resumable: --resume)
    runs.csv                        one row per (reading, setting, run): policy and rollout figures
    calibration.csv                 one row per reading: medians, errors, the scores
    calibration.json                the same, with the scale, the readings and the targets
    calibration.md                  the readings x figures table
    calibration.png                 the same as a heatmap of the errors
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config, load_preset
from pssim.errors import PssimError
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir, write_csv
from pssim.interpret import inspect_policy
from pssim.policy import Policy

from .targets import BY_KEY, TARGETS, conflict_miss, score


class CalibrationError(PssimError, ValueError):
    """A calibration option is invalid or its folder is in the way (one line)."""


@dataclass(frozen=True)
class Reading:
    name: str
    agent: dict[str, Any]
    why: str


@dataclass(frozen=True)
class StudyScale:
    """The scale of a calibration or protocol study: ``runs`` independent runs of ``episodes``
    episodes of ``train_steps`` steps at ``N`` agents (training seed ``seed``), every final H
    evaluated on ``seeds`` rollouts of ``steps`` steps (seeds ``first_seed``, ``first_seed + 1``,
    ...), with ``workers`` processes. Checked when made: one :class:`CalibrationError` line."""

    runs: int = 4
    episodes: int = 1000
    train_steps: int = 10000
    N: int = 50
    seeds: int = 10
    first_seed: int = 1000
    steps: int = 10000
    workers: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low in (("runs", 1), ("episodes", 1), ("train_steps", 1), ("N", 2), ("seeds", 1), ("steps", 101),
                          ("workers", 1)):
            val = getattr(self, name)
            if not isinstance(val, (int, np.integer)) or val < low:
                raise CalibrationError(f"{name} must be an integer >= {low}, got {val!r}")

    @property
    def eval_seeds(self) -> list[int]:
        """The evaluation seeds, the same for every run."""
        return list(range(int(self.first_seed), int(self.first_seed) + int(self.seeds)))


#: the agent every reading starts from: docs/model.md's first reading (the ``paper`` preset
#: before the calibration), spelled out so that a reading means the same after the preset moves
FIRST_READING: dict[str, Any] = {
    "k": 7, "m": 15, "dtheta_deg": 5.0, "theta_th_deg": 10.0, "eta": 0.5, "gamma": 1e-4, "gamma_per": "step",
    "h_min": 1e-3, "w_d": 0.5, "w_o": 0.5, "reward_aggregation": "sum", "sigma_deg": 0.0,
    "distance_reward": "scaled", "cosine_heading": "after"}

#: the readings compared, fixed before the study ran. gamma per episode at 1e-6 and 1e-5 are
#: not trained: over 1000 episodes they shrink H - 1 by at most 0.1% and 1%, the same policy
#: as gamma = 0 (row "gamma_0") to within that.
READINGS: tuple[Reading, ...] = (
    Reading("base", {}, "model.md's first reading: gamma 1e-4 per step, sum, eta 0.5, theta_th 10 deg, "
                        "distance scaled by v dt, cosine after the move"),
    Reading("gamma_0", {"gamma": 0.0}, "no damping at all"),
    Reading("gamma_1e-6", {"gamma": 1e-6}, "damping time 10^6 steps (100 episodes)"),
    Reading("gamma_1e-5", {"gamma": 1e-5}, "damping time 10^5 steps (10 episodes)"),
    Reading("gamma_ep_1e-4", {"gamma": 1e-4, "gamma_per": "episode"}, "1e-4 once per episode"),
    Reading("gamma_ep_1e-2", {"gamma": 1e-2, "gamma_per": "episode"}, "1e-2 once per episode (100 episodes)"),
    Reading("mean", {"reward_aggregation": "mean"}, "rewards averaged over agents, not summed"),
    Reading("mean_gamma_1e-5", {"reward_aggregation": "mean", "gamma": 1e-5}, "mean, damping 10^5 steps"),
    Reading("mean_gamma_0", {"reward_aggregation": "mean", "gamma": 0.0}, "mean, no damping"),
    Reading("eta_0.1", {"eta": 0.1}, "glow reaching back about 10 steps"),
    Reading("theta_th_5", {"theta_th_deg": 5.0}, "aligned cone +-5 deg (one dtheta)"),
    Reading("theta_th_20", {"theta_th_deg": 20.0}, "aligned cone +-20 deg"),
    Reading("sign", {"distance_reward": "sign"}, "distance term +1 / -1 as the distance shrinks / grows"),
    Reading("cos_before", {"cosine_heading": "before"}, "cosine of the heading the agent perceived with"),
    Reading("sign_mean", {"distance_reward": "sign", "reward_aggregation": "mean"}, "sign and mean together"),
)
READING_NAMES = tuple(r.name for r in READINGS)

#: stage-2 settings: name -> agent overrides on top of the reading
SETTINGS: dict[str, dict[str, Any]] = {
    "coarse": {"m": 5, "dtheta_deg": 35.0 / 2},
    "fine": {"m": 35, "dtheta_deg": 35.0 / 17},
    "distance": {"w_d": 0.9, "w_o": 0.1},
}
#: which stage-2 figure each setting gives (setting, rollout/policy key, target key)
STAGE2_FIGURES = (("fine", "entropy", "fine_entropy"),
                  ("coarse", "polarization_mean", "coarse_polarization_mean"),
                  ("coarse", "elongation_peak", "coarse_elongation_peak"),
                  ("distance", "polarization_mean", "distance_polarization_mean"))

ROLLOUT_KEYS = ("polarization_aligned", "polarization_mean", "polarization_steady_mean", "elongation_peak",
                "elongation_steady", "polarization_after_arrival", "first_arrival", "success")
POLICY_KEYS = ("entropy", "certainty", "deterministic_rows", "conflict_miss", "state2_action", "state2_p",
               "state6_action", "state6_p")
OWNED = ("train", "runs.csv", "calibration.csv", "calibration.json", "calibration.md", "calibration.png")


def policy_figures(pol: Policy) -> dict[str, Any]:
    """The policy half of the target vector, from one final H."""
    info = inspect_policy(pol)
    P = np.asarray(info["probabilities"])
    r2, r6 = info["rules"][2], info["rules"][6]
    return {"entropy": info["average_entropy"], "certainty": info["average_certainty"],
            "deterministic_rows": len(info["deterministic_states"]), "conflict_miss": conflict_miss(P),
            "state2_action": r2["action"], "state2_turn_deg": r2["turn_deg"], "state2_p": r2["p"],
            "state6_action": r6["action"], "state6_turn_deg": r6["turn_deg"], "state6_p": r6["p"]}


def run_median(vals) -> float | None:
    v = [float(x) for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(v)) if v else None


def run_interval(vals) -> tuple[float | None, float | None]:
    v = [float(x) for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    if not v:
        return None, None
    lo, hi = np.percentile(v, [2.5, 97.5])
    return float(lo), float(hi)


def select_readings(names: Sequence[str] | None) -> list[Reading]:
    if not names:
        return list(READINGS)
    by = {r.name: r for r in READINGS}
    bad = [n for n in names if n not in by]
    if bad:
        raise CalibrationError(f"unknown reading {bad[0]!r}; choose from {', '.join(READING_NAMES)}")
    return [by[n] for n in names]


def calibration_config(base: Config, agent: dict, runs: int, episodes: int, steps: int, N: int, seed: int) -> Config:
    try:
        return base.replace(agent={**FIRST_READING, **agent}, scenario={"steps": int(steps), "N": int(N)},
                            training={"runs": int(runs), "episodes": int(episodes), "seed": int(seed),
                                      "snapshots": [], "checkpoint_every": 10})
    except ValueError as exc:
        raise CalibrationError(str(exc)) from None


def train_reading(cfg: Config, tdir: Path, workers: int, progress: bool, scheduler: str | None) -> dict[str, Any]:
    from pssim.training import train

    resume = (tdir / "manifest.json").exists()
    return train(cfg, tdir, workers=workers, resume=resume, progress=progress, scheduler=scheduler,
                 command="reproduce calibrate")


def evaluate_rows(policies: list[tuple[dict, Policy]], base: Config, N: int, seeds: list[int], steps: int,
              workers: int, progress: bool, scheduler: str | None, desc: str) -> list[dict[str, Any]]:
    """One row per (policy, seed): the fields, the policy figures and the rollout summary."""
    from evaluation.experiments.common import eval_scenario
    from evaluation.experiments.sweep import Case, batch_run

    scen = eval_scenario(base, N)
    cases = [Case(fields, pol, scen, 0.0, fields["name"]) for fields, pol in policies]
    _, groups = batch_run(cases, seeds, steps, workers=workers, scheduler=scheduler, progress=progress, desc=desc)
    rows = []
    for (fields, pol), res in zip(policies, groups):
        pf = policy_figures(pol)
        for r in res:
            s = r.summary()
            rows.append({**fields, **pf, "seed": s["seed"], **{k: s.get(k) for k in ROLLOUT_KEYS}})
    return rows


def aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians (and 2.5-97.5% intervals) of one reading-setting's rows: policy figures over
    runs (one value per run), rollout figures over every (run, seed)."""
    per_run = {r["run"]: r for r in rows}
    out: dict[str, Any] = {"runs": len(per_run), "rollouts": len(rows)}
    for k in POLICY_KEYS + ("state2_turn_deg", "state6_turn_deg"):
        vals = [per_run[r][k] for r in sorted(per_run)]
        out[k] = run_median(vals)
        out[k + "_lo"], out[k + "_hi"] = run_interval(vals)
    for k in ROLLOUT_KEYS:
        vals = [float(r[k]) if r[k] is not None else None for r in rows]
        out[k] = run_median(vals)
        out[k + "_lo"], out[k + "_hi"] = run_interval(vals)
    out["success_rate"] = float(np.mean([bool(r["success"]) for r in rows])) if rows else None
    return out


def train_and_evaluate(items: list[tuple[str, str, dict]], out: Path, base: Config, scale: StudyScale,
                       progress: bool, scheduler: str | None) -> dict[tuple[str, str], dict[str, Any]]:
    """Train every (reading, setting, agent overrides) of ``items`` into ``out/train`` and
    evaluate every final H on the scale's seeds: per (reading, setting), its aggregate and rows."""
    pols: list[tuple[dict, Policy]] = []
    for rname, setting, agent in items:
        cfg = calibration_config(base, agent, scale.runs, scale.episodes, scale.train_steps, scale.N, scale.seed)
        folder = rname if setting == "moderate" else f"{rname}__{setting}"
        tdir = out / "train" / folder
        summ = train_reading(cfg, tdir, scale.workers, progress, scheduler)
        for pr in summ["per_run"]:
            pol = Policy.load(tdir / pr["policy"])
            pols.append(({"name": folder, "reading": rname, "setting": setting, "run": pr["run"]}, pol))
    rows = evaluate_rows(pols, base, scale.N, scale.eval_seeds, scale.steps, scale.workers, progress, scheduler,
                         desc="calibration: evaluate")
    res: dict[tuple[str, str], dict[str, Any]] = {}
    for rname, setting, _ in items:
        sel = [r for r in rows if r["reading"] == rname and r["setting"] == setting]
        res[(rname, setting)] = {"aggregate": aggregate(sel), "rows": sel}
    return res


def _stage1_entry(r: Reading, agg: dict[str, Any]) -> dict[str, Any]:
    figs = {f.key: agg.get(f.key) for f in TARGETS if f.stage == 1}
    return {"reading": r.name, "overrides": r.agent, "why": r.why, **agg, "figures": figs,
            "score_stage1": score(figs, 1)["score"]}


def _add_stage2(t: dict[str, Any], s2: dict[tuple[str, str], dict[str, Any]]) -> None:
    t["stage2"] = {sname: s2[(t["reading"], sname)]["aggregate"] for sname in SETTINGS}
    for sname, key, tkey in STAGE2_FIGURES:
        t["figures"][tkey] = t["stage2"][sname].get(key)
    t["score_stage2"] = score(t["figures"], 2)["score"]


def run_calibration(out: str | Path, scale: StudyScale = StudyScale(), *, readings: Sequence[str] | None = None,
                    top: int = 3, resume: bool = False, force: bool = False, progress: bool = True,
                    scheduler: str | None = None, base: Config | None = None) -> dict[str, Any]:
    """Train, evaluate and score every reading (stage 1), then the ``top`` best in stage 2."""
    if not isinstance(top, (int, np.integer)) or top < 0:
        raise CalibrationError(f"top must be an integer >= 0, got {top!r}")
    chosen = select_readings(readings)
    base = load_preset("paper") if base is None else base
    out = Path(out)
    if resume:
        if not (out / "train").is_dir():
            raise CalibrationError(f"{out}: nothing to resume (no train/ folder)")
    else:
        prepare_output_dir(out, force, CalibrationError, command="reproduce calibrate", owned=OWNED)
    t0 = time.perf_counter()
    s1 = train_and_evaluate([(r.name, "moderate", r.agent) for r in chosen], out, base, scale, progress, scheduler)
    table = {r.name: _stage1_entry(r, s1[(r.name, "moderate")]["aggregate"]) for r in chosen}
    ranked = sorted(chosen, key=lambda r: (table[r.name]["score_stage1"] is None, table[r.name]["score_stage1"] or 0))
    finalists = ranked[:top]
    s2 = train_and_evaluate([(r.name, sname, {**r.agent, **sover}) for r in finalists
                             for sname, sover in SETTINGS.items()], out, base, scale, progress, scheduler) \
        if finalists else {}
    for r in finalists:
        _add_stage2(table[r.name], s2)
    for r in chosen:
        t = table[r.name]
        sc = score(t["figures"])
        t["errors"], t["score_all"], t["n_figures"] = sc["errors"], sc["score"], sc["n"]
    all_rows = [row for res in (s1, s2) for v in res.values() for row in v["rows"]]
    best_pool = finalists if finalists else chosen
    best = min(best_pool, key=lambda r: table[r.name]["score_all"])
    summary = {
        "format": "pssim-calibration", "adopted": best.name,
        "rule": f"lowest mean capped error over every figure, among the {len(best_pool)} readings with "
                f"stage-2 figures" if finalists else "lowest stage-1 score",
        "scale": {"runs": scale.runs, "episodes": scale.episodes, "train_steps": scale.train_steps, "N": scale.N,
                  "eval_seeds": scale.eval_seeds, "eval_steps": scale.steps, "top": top, "training_seed": scale.seed,
                  "workers": scale.workers, "wall_seconds": time.perf_counter() - t0},
        "targets": [{"key": f.key, "paper": f.paper, "scale": f.scale, "what": f.what, "stage": f.stage}
                    for f in TARGETS],
        "settings": SETTINGS, "readings": [table[r.name] for r in ranked],
    }
    write_csv(out / "runs.csv", all_rows)
    write_csv(out / "calibration.csv", [_flat(table[r.name]) for r in ranked])
    atomic_write_text(out / "calibration.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    atomic_write_text(out / "calibration.md", format_markdown(summary))
    plot_calibration(summary, out / "calibration.png")
    return summary


def _flat(t: dict[str, Any]) -> dict[str, Any]:
    row = {"reading": t["reading"], "overrides": json.dumps(t["overrides"]), "score_stage1": t["score_stage1"],
           "score_stage2": t.get("score_stage2"), "score_all": t["score_all"], "n_figures": t["n_figures"]}
    for f in TARGETS:
        row[f.key] = t["figures"].get(f.key)
    for k in ("state2_turn_deg", "state2_p", "state6_turn_deg", "state6_p", "certainty", "elongation_steady",
              "polarization_steady_mean", "first_arrival", "success_rate"):
        row[k] = t.get(k)
    return row


def _cell(v: Any, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def format_markdown(summary: dict[str, Any]) -> str:
    sc = summary["scale"]
    lines = ["# Calibration of the paper's lost numbers", "",
             f"Scale: {sc['runs']} runs x {sc['episodes']} episodes x {sc['train_steps']} steps per reading and "
             f"setting, N = {sc['N']}; every run's final H evaluated on {len(sc['eval_seeds'])} seeds x "
             f"{sc['eval_steps']} steps. Medians over runs (policy figures) and over runs x seeds (rollouts). "
             f"Wall time {sc['wall_seconds'] / 60:.0f} min with {sc['workers']} workers.", "",
             f"Score: mean over the figures of min({3:g}, |ours - paper| / scale) (evaluation/reproduce/targets.py, "
             "fixed before the study ran); 0 is a perfect match. Stage 2 (coarse m = 5, fine m = 35, "
             "distance-dominated w = (0.9, 0.1)) ran for the best "
             f"{sc['top']} readings of stage 1.", "",
             f"Adopted: **{summary['adopted']}** ({summary['rule']}).", ""]
    figs = [f for f in TARGETS]
    head = ["reading", "score", "s1"] + [f.key for f in figs] + ["state 2", "state 6"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    lines.append("| **paper** | 0 | 0 | " + " | ".join(f.paper_text for f in figs) + " | +10 deg p 1 | -10 deg p 1 |")
    for t in summary["readings"]:
        cells = [t["reading"], _cell(t["score_all"]), _cell(t["score_stage1"])]
        cells += [_cell(t["figures"].get(f.key), 0 if f.key == "deterministic_rows" else 2) for f in figs]
        cells += [f"{_cell(t.get('state2_turn_deg'), 0)} deg p {_cell(t.get('state2_p'))}",
                  f"{_cell(t.get('state6_turn_deg'), 0)} deg p {_cell(t.get('state6_p'))}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Figures: " + "; ".join(f"`{f.key}`: {f.what} (scale {f.scale:g})" for f in figs), "",
              "Readings:", ""]
    lines += [f"- `{t['reading']}` {json.dumps(t['overrides'])}: {t['why']}" for t in summary["readings"]]
    return "\n".join(lines) + "\n"


__all__ = ["FIRST_READING", "READINGS", "READING_NAMES", "SETTINGS", "StudyScale", "run_calibration",
           "train_and_evaluate", "policy_figures", "aggregate", "format_markdown", "CalibrationError", "BY_KEY"]


def plot_calibration(summary: dict[str, Any], path: str | Path) -> Path:
    """A heatmap of the capped errors, readings (rows, best first) x figures: the table to look at."""
    from evaluation.figures import plt

    figs = [f for f in TARGETS]
    rows = summary["readings"]
    E = np.full((len(rows), len(figs)), np.nan)
    for i, t in enumerate(rows):
        for j, f in enumerate(figs):
            e = f.error(t["figures"].get(f.key))
            if e is not None:
                E[i, j] = e
    fig, ax = plt.subplots(figsize=(1.5 + 0.8 * len(figs), max(4.0, 2.2 + 0.36 * len(rows))), layout="constrained")
    im = ax.imshow(E, cmap="RdYlGn_r", vmin=0, vmax=3, aspect="auto")
    for i in range(len(rows)):
        for j, f in enumerate(figs):
            v = rows[i]["figures"].get(f.key)
            if v is not None:
                ax.text(j, i, f"{v:.2f}" if f.key != "deterministic_rows" else f"{v:.0f}", ha="center", va="center",
                        fontsize=7)
    ax.set_xticks(range(len(figs)), [f"{f.key}\n(paper {f.paper_text})" for f in figs], rotation=60, ha="right",
                  fontsize=7)
    ax.set_yticks(range(len(rows)), [f"{t['reading']} ({t['score_all']:.2f})" for t in rows], fontsize=8)
    sc = summary["scale"]
    ax.set_title(f"error / scale (capped at 3) per reading; {sc['runs']} runs x {sc['episodes']} episodes, "
                 f"N = {sc['N']}", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.01, label="capped error (scale units)")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
