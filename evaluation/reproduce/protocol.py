"""The paper's protocol at full scale with one reading (issue 9, item 2), every run evaluated.

``runs`` independent runs train for ``episodes`` episodes of ``train_steps`` steps at N = 50
(the paper: 30 x 5000 x 10,000), resumable from the checkpoints of :mod:`pssim.training`.
Then the final H of *every* run is evaluated on the same ``seeds`` rollouts; nothing is
picked. Figures are reported as distributions over runs: each run contributes its policy
figures and the median of its rollouts, and the table gives the median and the 2.5-97.5%
interval over runs.

The one policy the project ships from a protocol is chosen by a rule fixed before the runs
(:func:`median_run`): the run whose stage-1 score against the paper's target vector
(:mod:`.targets`) is the median of all runs' scores (the lower median for an even count),
so neither the best nor the worst run is shipped, and no single claimed figure decides.

Layout of ``out``::

    train/                 the pssim training folder (logs, checkpoints, final policies)
    runs.csv               one row per (run, seed)
    per_run.csv            one row per run: policy figures, medians of its rollouts, its score
    protocol.json          scale, the distributions, the ECM tables, the shipped run and rule
    learning.png           mean reward and entropy per episode: median and spread over runs
    learning.csv           the same every 10 episodes (median and 2.5-97.5% band over runs)
    ecm_median.png         the median probability table over runs
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from pssim.config import Config, load_preset
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir, write_csv
from pssim.policy import Policy

from .calibrate import (POLICY_KEYS, ROLLOUT_KEYS, CalibrationError, StudyScale, calibration_config, evaluate_rows,
                        run_interval, run_median, select_readings, train_reading)
from .targets import TARGETS, score

OWNED = ("train", "runs.csv", "per_run.csv", "protocol.json", "learning.png", "learning.csv", "ecm_median.png")
DISTRIBUTION_KEYS = POLICY_KEYS + ("state2_turn_deg", "state6_turn_deg") + ROLLOUT_KEYS + ("score",)
#: the paper's protocol: 30 runs x 5000 episodes x 10,000 steps at N = 50, 10 evaluation seeds
PAPER_SCALE = StudyScale(runs=30, episodes=5000)


def median_run(scores: dict[int, float]) -> int:
    """The run whose score is the (lower) median of all runs' scores; ties go to the lower run."""
    if not scores:
        raise CalibrationError("no run to choose from")
    order = sorted(scores, key=lambda r: (scores[r], r))
    return order[(len(order) - 1) // 2]


def per_run_figures(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per run: its policy figures, the median of its rollouts and its stage-1 score."""
    out = []
    for run in sorted({r["run"] for r in rows}):
        sel = [r for r in rows if r["run"] == run]
        row: dict[str, Any] = {"run": run, "rollouts": len(sel)}
        for k in POLICY_KEYS + ("state2_turn_deg", "state6_turn_deg"):
            row[k] = sel[0][k]
        for k in ROLLOUT_KEYS:
            row[k] = run_median([r[k] if k != "success" else float(bool(r[k])) for r in sel])
        row["score"] = score({f.key: row.get(f.key) for f in TARGETS if f.stage == 1}, 1)["score"]
        out.append(row)
    return out


def median_ci(vals, resamples: int = 2000, seed: int = 0) -> tuple[float | None, float | None]:
    """Seeded bootstrap 95% interval of the median over runs (the uncertainty of the median,
    not the spread of the runs), by :func:`evaluation.validate.verdicts.bootstrap_interval`."""
    from evaluation.validate.verdicts import bootstrap_interval

    v = np.array([float(x) for x in vals if x is not None and np.isfinite(float(x))])
    if v.size == 0:
        return None, None
    return bootstrap_interval(lambda idx: np.median(v[idx], axis=1), v.size, resamples=resamples, seed=seed)


def distributions(per_run: list[dict[str, Any]]) -> dict[str, dict[str, float | None]]:
    """Per figure: the median over runs, the 2.5-97.5% spread of the runs (``lo``, ``hi``) and
    the bootstrap 95% interval of the median (``ci_lo``, ``ci_hi``)."""
    out = {}
    for k in DISTRIBUTION_KEYS:
        vals = [r.get(k) for r in per_run]
        lo, hi = run_interval(vals)
        clo, chi = median_ci(vals)
        out[k] = {"median": run_median(vals), "lo": lo, "hi": hi, "ci_lo": clo, "ci_hi": chi}
    return out


def learning_curves(tdir: Path, every: int = 10) -> list[dict[str, Any]]:
    """Median and 2.5-97.5% band over runs of each log column, every ``every`` episodes (the
    mean over each block of episodes per run first): the learning curves in a small file."""
    import csv

    logs = []
    for path in sorted(Path(tdir).glob("run_*/log.csv")):
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        logs.append({k: np.array([float(r[k]) for r in rows]) for k in ("episode", "mean_reward", "entropy",
                                                                         "certainty", "final_polarization")})
    if not logs:
        return []
    n = min(len(lg["episode"]) for lg in logs)
    out = []
    for start in range(0, n, every):
        stop = min(n, start + every)
        # the episodes the rows hold (a resumed run's log starts after the stage it resumed)
        row: dict[str, Any] = {"episode_from": int(logs[0]["episode"][start]),
                               "episode_to": int(logs[0]["episode"][stop - 1]), "runs": len(logs)}
        for k in ("mean_reward", "entropy", "certainty", "final_polarization"):
            vals = [float(np.mean(lg[k][start:stop])) for lg in logs]
            lo, hi = np.percentile(vals, [2.5, 97.5])
            row[k] = float(np.median(vals))
            row[k + "_lo"], row[k + "_hi"] = float(lo), float(hi)
        out.append(row)
    return out


def _reading(reading: str | None, search_reading: dict[str, Any] | None,
             reading_label: str | None) -> tuple[str, dict[str, Any] | None]:
    """The protocol's reading: (its name, its agent overrides; None for the preset's own agent)."""
    if search_reading is not None:
        if reading is not None:
            raise CalibrationError("give a calibration reading or a search reading, not both")
        return reading_label or "search", dict(search_reading)
    if reading is None:  # the preset's own agent, as it is
        return "preset", None
    (rd,) = select_readings([reading])
    return rd.name, rd.agent


def protocol_config(base: Config, overrides: dict[str, Any] | None, scale: StudyScale,
                    search: bool = False) -> Config:
    """The training config of the protocol: the preset's own agent (``overrides`` None), a
    calibration reading's overrides, or (``search``) a search reading with its arrival radius."""
    if search:
        from .search import Rung, reading_config

        return reading_config(base, overrides, Rung(int(scale.runs), int(scale.episodes), int(scale.seeds)),
                              N=scale.N, steps=scale.train_steps, seed=scale.seed).replace(
                                  training={"checkpoint_every": 10})
    if overrides is None:
        return base.replace(scenario={"steps": int(scale.train_steps), "N": int(scale.N)},
                            training={"runs": int(scale.runs), "episodes": int(scale.episodes),
                                      "seed": int(scale.seed), "snapshots": [], "checkpoint_every": 10})
    return calibration_config(base, overrides, scale.runs, scale.episodes, scale.train_steps, scale.N, scale.seed)


def _write_figures(out: Path, tdir: Path, rd_name: str, scale: StudyScale, ecm_median: list,
                   first: Policy) -> None:
    from evaluation.figures import plot_heatmap, plot_training

    plot_training(sorted(tdir.glob("run_*/log.csv")), out / "learning.png",
                  title=f"{rd_name}: {scale.runs} runs x {scale.episodes} episodes, median and 95% of runs")
    med = Policy(np.maximum(np.array(ecm_median), 1e-9), k=first.k, dtheta_deg=first.dtheta_deg,
                 theta_th_deg=first.theta_th_deg)
    plot_heatmap(med, out / "ecm_median.png", title=f"median p(a|s) over {scale.runs} runs")


def run_protocol(out: str | Path, scale: StudyScale = PAPER_SCALE, *, reading: str | None = None,
                 resume: bool = False, force: bool = False, progress: bool = True, scheduler: str | None = None,
                 figures: bool = True, base: Config | None = None, search_reading: dict[str, Any] | None = None,
                 reading_label: str | None = None, precision: str | None = None) -> dict[str, Any]:
    """The paper's protocol: ``scale.runs`` x ``scale.episodes`` of one reading, every final H
    evaluated on the same seeds, the shipped run chosen by :func:`median_run`.

    ``precision`` ("float64" or "float32"; None: the reading's, float64 unless it says otherwise)
    is the training's fast-path arithmetic (docs/speed.md, float32); the evaluation rollouts are
    float64 either way.

    The reading is the preset's own agent (``reading`` None), a calibration reading by name,
    or ``search_reading``: a reading of ``pssim reproduce search`` (agent fields and the
    arrival radius, :func:`.search.reading_config`), labelled ``reading_label``; it is then
    evaluated in its own scenario (its arrival radius)."""
    base = load_preset("paper") if base is None else base
    rd_name, overrides = _reading(reading, search_reading, reading_label)
    out = Path(out)
    if resume:
        if not (out / "train" / "manifest.json").exists():
            raise CalibrationError(f"{out}: nothing to resume (no train/manifest.json)")
    else:
        prepare_output_dir(out, force, CalibrationError, command="reproduce protocol", owned=OWNED)
    t0 = time.perf_counter()
    cfg = protocol_config(base, overrides, scale, search=search_reading is not None)
    if precision is not None:
        try:
            cfg = cfg.replace(agent={"precision": precision})
        except ValueError as exc:
            raise CalibrationError(f"precision {precision!r}: {exc}") from None
    if search_reading is not None:
        base = cfg  # evaluated in the reading's own scenario (its arrival radius)
    tdir = out / "train"
    summ = train_reading(cfg, tdir, scale.workers, progress, scheduler)
    train_s = time.perf_counter() - t0
    pols = [({"name": rd_name, "reading": rd_name, "setting": "moderate", "run": pr["run"]},
             Policy.load(tdir / pr["policy"])) for pr in summ["per_run"]]
    seed_list = scale.eval_seeds
    rows = evaluate_rows(pols, base, scale.N, seed_list, scale.steps, scale.workers, progress, scheduler,
                         desc="protocol: evaluate")
    per_run = per_run_figures(rows)
    dist = distributions(per_run)
    chosen = median_run({r["run"]: r["score"] for r in per_run if r["score"] is not None})
    P = np.array([p.probabilities() for _, p in pols])
    summary = {
        "format": "pssim-protocol", "reading": rd_name, "overrides": overrides, "config": cfg.to_dict(),
        "scale": {"runs": scale.runs, "episodes": scale.episodes, "train_steps": scale.train_steps, "N": scale.N,
                  "eval_seeds": seed_list, "eval_steps": scale.steps, "training_seed": scale.seed,
                  "workers": scale.workers, "train_seconds": summ.get("wall_seconds", train_s),
                  "wall_seconds": time.perf_counter() - t0},
        "statistic": "per run: policy figures of its final H, medians of its rollouts; over runs: median, "
                     "2.5-97.5 percentile spread of the runs (lo, hi) and a bootstrap 95% interval of the median "
                     "(ci_lo, ci_hi; 2000 resamples, seed 0)",
        "distributions": dist,
        "ecm": {"median": np.median(P, axis=0).round(4).tolist(), "lo": np.percentile(P, 2.5, axis=0).round(4).tolist(),
                "hi": np.percentile(P, 97.5, axis=0).round(4).tolist()},
        "shipped": {"run": chosen, "policy": f"train/run_{chosen:03d}/policy.json",
                    "rule": "the run whose stage-1 score against the paper's target vector is the lower median "
                            "of all runs' scores (evaluation.reproduce.protocol.median_run), fixed before the runs"},
        "per_run": per_run,
    }
    write_csv(out / "runs.csv", rows)
    write_csv(out / "per_run.csv", per_run)
    write_csv(out / "learning.csv", learning_curves(tdir))
    if figures:
        _write_figures(out, tdir, rd_name, scale, summary["ecm"]["median"], pols[0][1])
    atomic_write_text(out / "protocol.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    return summary


def merge_learning(earlier: str | Path, later: str | Path, out: str | Path, figure: str | Path | None = None,
                   title: str = "") -> list[dict[str, Any]]:
    """One learning file from a staged protocol: ``earlier``'s rows (episodes 1..E, from the stage
    whose run logs were not kept) then ``later``'s rows after E (the resumed runs' logs), written to
    ``out`` and drawn to ``figure``. The rows keep their own run counts."""
    import csv

    def read(p):
        with open(p, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))

    first, second = read(earlier), read(later)
    end = max((int(r["episode_to"]) for r in first), default=0)
    rows = [{k: (float(v) if k not in ("episode_from", "episode_to", "runs") else int(v)) for k, v in r.items()}
            for r in first + [r for r in second if int(r["episode_from"]) > end]]
    write_csv(Path(out), rows)
    if figure is not None and rows:
        plot_learning_rows(rows, figure, title=title)
    return rows


def plot_learning_rows(rows: list[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """Mean reward, entropy and final polarization per block of episodes: median over runs and the
    2.5-97.5% band (a learning.csv)."""
    import matplotlib.pyplot as plt

    x = np.array([(r["episode_from"] + r["episode_to"]) / 2 for r in rows], dtype=float)
    keys = [("mean_reward", "mean reward per agent-step"), ("entropy", "ECM average entropy (nats)"),
            ("final_polarization", "polarization at the episode's end")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), layout="constrained")
    for ax, (k, lab) in zip(axes, keys):
        med = np.array([r[k] for r in rows], dtype=float)
        ax.fill_between(x, [r[k + "_lo"] for r in rows], [r[k + "_hi"] for r in rows], alpha=0.25, lw=0)
        ax.plot(x, med, lw=1)
        ax.set_xlabel("episode")
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title or "learning: median and 2.5-97.5% band over runs", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def publish(out: str | Path, dest: str | Path, earlier_learning: str | Path | None = None) -> list[str]:
    """The small, committable form of a protocol folder ``out`` in ``dest``: protocol.json,
    per_run.csv, runs.csv, ecm_median.png, learning.csv/png (joined to ``earlier_learning``, the
    learning.csv of an earlier stage whose logs were not kept) and ``policies/run_XXX.json``
    (every run's final H, exact). Returns the files written. Never the raw training folder."""
    import shutil

    out, dest = Path(out), Path(dest)
    if not (out / "protocol.json").exists():
        raise CalibrationError(f"{out}: no protocol.json (run pssim reproduce protocol first)")
    summary = json.loads((out / "protocol.json").read_text(encoding="utf-8"))
    (dest / "policies").mkdir(parents=True, exist_ok=True)
    written = []
    for name in ("protocol.json", "per_run.csv", "runs.csv", "ecm_median.png"):
        if (out / name).exists():
            shutil.copyfile(out / name, dest / name)
            written.append(name)
    for pr in summary["per_run"]:
        run = int(pr["run"])
        src = out / "train" / f"run_{run:03d}" / "policy.json"
        shutil.copyfile(src, dest / "policies" / f"run_{run:03d}.json")
        written.append(f"policies/run_{run:03d}.json")
    sc = summary["scale"]
    title = f"{summary['reading']}: {sc['runs']} runs x {sc['episodes']} episodes, median and 95% of runs"
    if earlier_learning is not None:
        merge_learning(earlier_learning, out / "learning.csv", dest / "learning.csv", dest / "learning.png", title=title)
    else:
        shutil.copyfile(out / "learning.csv", dest / "learning.csv")
        if (out / "learning.png").exists():
            shutil.copyfile(out / "learning.png", dest / "learning.png")
    written += ["learning.csv", "learning.png"]
    return written


def rule_policy(published: str | Path) -> Policy:
    """The protocol's policy by its fixed rule (:func:`median_run`), from a published folder,
    with its selection in the provenance: the policy the project ships."""
    published = Path(published)
    summary = json.loads((published / "protocol.json").read_text(encoding="utf-8"))
    run = int(summary["shipped"]["run"])
    pol = Policy.load(published / "policies" / f"run_{run:03d}.json")
    sc = summary["scale"]
    row = next(r for r in summary["per_run"] if int(r["run"]) == run)
    pol.provenance.update({
        "source": "pssim reproduce protocol (docs/results/protocol)",
        "selection": {"rule": summary["shipped"]["rule"], "run": run, "score": row.get("score"),
                      "reading": summary["reading"], "runs": sc["runs"], "episodes": sc["episodes"],
                      "train_steps": sc["train_steps"], "N": sc["N"]},
    })
    return pol
