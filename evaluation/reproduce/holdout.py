"""The claims held out of the search's objective, for the search's best reading (issue 21).

A reading found by searching is a fit until claims outside the objective hold too. This module
takes the best reading by the search's fixed rule (:func:`.search_report.best_rows`). Its final
policies (every run at the highest rung it reached) go through the paper's frozen experiments
(noise, rotated and moving targets, group size), and the reading is trained again at coarse
and fine granularity. The experiment code and verdict rules are those of ``pssim reproduce
experiments`` (:func:`.experiments.run_experiments`, :func:`.claims.experiment_claims`).
The evaluation scenario is the reading's own (its arrival radius). Granularity holds the
reading's largest turn ``(m - 1) / 2 * dtheta`` fixed, as the paper's sweep holds 35 deg fixed.

Layout of ``out``::

    policies/          the best reading's final policies (copied from the search's trial folder)
    experiments/       one folder per experiment (as ``reproduce experiments`` writes)
    holdout.json       the reading, its figures in the search, and one verdict per held-out claim
    holdout.md         the same, readable
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from pssim.config import Config, load_preset
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir

from .search import RUNGS, SearchError, load_study, reading_config
from .search_report import best_rows, trial_rows

OWNED = ("policies", "experiments", "holdout.json", "holdout.md")

#: the held-out plan (fixed with the search, before its results were seen); granularity is
#: trained at ``runs`` x ``episodes`` (the scale is in every row)
PLAN = {"evaluation": {"seeds": 10, "first_seed": 1000, "steps": 10000},
        "noise": {"sigmas": [0, 5, 10, 20, 30]},
        "targets": {"distance": 4243.0, "direction": [1.0, -1.0], "moving_speeds": [0.1, 0.2, 0.2828, 0.4, 0.6]},
        "scale": {"sizes": [20, 50, 100, 200]},
        "granularity": {"m": [5, 35], "runs": 2, "episodes": 400, "train_steps": 10000}}


def best_reading(search: str | Path, rank: int = 0) -> dict[str, Any]:
    """The search's best row by its fixed rule (``rank`` 0), read from its study."""
    search = Path(search)
    _, ranked = best_rows(trial_rows(load_study(search)))
    if len(ranked) <= rank:
        raise SearchError(f"{search}: fewer than {rank + 1} trials have results")
    return ranked[rank]


def trial_reading(search: str | Path, trial: int) -> dict[str, Any]:
    """Trial ``trial``'s row at the highest rung it reached (a reading frozen by its number)."""
    rows = [r for r in trial_rows(load_study(Path(search))) if r["trial"] == int(trial)]
    if not rows:
        raise SearchError(f"{search}: no trial {trial} with results")
    return max(rows, key=lambda r: r["rung"])


def run_holdout(search: str | Path, out: str | Path, *, rank: int = 0, workers: int = 2, force: bool = False,
                resume: bool = False, progress: bool = True, plan: dict[str, Any] | None = None,
                only: list[str] | None = None, trial: int | None = None,
                policies: str | Path | None = None) -> dict[str, Any]:
    """Evaluate the held-out claims for the search's ``rank``-th best reading (or trial
    ``trial``) into ``out``; ``policies``: a folder of that reading's policies to use instead of
    the trial's own (a protocol's ``train/run_*/policy.json`` or ``policies/``)."""
    from .claims import experiment_claims
    from .experiments import run_experiments

    search, out = Path(search), Path(out)
    row = best_reading(search, rank) if trial is None else trial_reading(search, trial)
    reading = json.loads(row["reading"])
    if not resume:
        prepare_output_dir(out, force, SearchError, command="reproduce holdout", owned=OWNED)
    pol_dir = out / "policies"
    pol_dir.mkdir(parents=True, exist_ok=True)
    tdir = search / "trials" / row["key"] if policies is None else Path(policies)
    files = sorted(tdir.glob("run_*/policy.json")) or sorted(tdir.glob("*.json"))
    if not files:
        raise SearchError(f"{tdir}: no final policies")
    for f in files:
        shutil.copyfile(f, pol_dir / (f"{f.parent.name}.json" if f.name == "policy.json" else f.name))
    plan = json.loads(json.dumps(PLAN if plan is None else plan))
    saved = search / "search.toml"
    base = Config.from_dict(json.loads(saved.read_text())["base"]) if saved.is_file() else load_preset("paper")
    cfg = reading_config(base, reading, RUNGS[-1])
    if "granularity" in plan:
        plan["granularity"].setdefault("theta_max_deg", (cfg.agent.m - 1) / 2 * cfg.agent.dtheta_deg)
    res = run_experiments(out / "experiments", policies=pol_dir, plan=plan, only=only, workers=workers,
                          resume=resume, progress=progress, cfg=cfg)
    moderate = {k: {"median": row.get(k)} for k in ("polarization_mean", "elongation_peak", "entropy")}
    claims = [dict(zip(("section", "claim", "paper", "ours", "scale", "verdict"), c))
              for c in experiment_claims(res, moderate)]
    summary = {"format": "pssim-reproduce-holdout", "search": str(search), "trial": row["trial"],
               "rank": rank, "reading": reading, "search_figures": {k: v for k, v in row.items()
                                                                    if k not in ("reading",)},
               "policies": len(files), "plan": plan,
               "moderate": "the reading's own figures in the search (its highest rung) stand for the moderate m",
               "claims": claims}
    atomic_write_text(out / "holdout.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    atomic_write_text(out / "holdout.md", format_markdown(summary))
    return summary


def format_markdown(s: dict[str, Any]) -> str:
    lines = [f"# Held-out claims for the search's reading (trial {s['trial']})", "",
             f"Reading: `{json.dumps(s['reading'])}`", "",
             f"{s['policies']} final policies; {s['moderate']}.", "",
             "| section | claim | paper | ours | scale | verdict |", "|---|---|---|---|---|---|"]
    for c in s["claims"]:
        lines.append("| " + " | ".join(str(c[k]) for k in ("section", "claim", "paper", "ours", "scale", "verdict"))
                     + " |")
    held = sum(c["verdict"] == "reproduced" for c in s["claims"])
    lines += ["", f"{held} of {len(s['claims'])} held-out claims reproduced."]
    return "\n".join(lines) + "\n"


__all__ = ["PLAN", "best_reading", "trial_reading", "run_holdout", "format_markdown"]
