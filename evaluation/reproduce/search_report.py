"""The reading search's report (issue 21): ``trials.csv``, ``search.json`` and ``search.md``
from the study of a :mod:`.search` folder, the fixed rule that picks the best reading
(:func:`best_rows`), and the committable form of a search (:func:`publish`).

The fixed rule (set before the search ran): the best reading is the one with the lowest
objective among the trials that reached the highest rung any trial reached; ties go to the
lower trial number.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.fileio import atomic_write_text, json_default, write_csv
from pssim.policy import Policy

from . import objective as obj
from .search import load_study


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
    (mean total variation per state, :func:`.rule_tables.table_distance`) and that table's name, so a
    reader sees whether learning approaches a table that gives the paper's figures."""
    from .rule_tables import load_tables, nearest_table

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
             f"on a shared machine the CPU time is less); episodes trained {cov['episodes']}; training in "
             f"{(summary.get('settings') or {}).get('precision') or 'float64'} (evaluation in float64).", "",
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


__all__ = ["trial_rows", "best_rows", "table_distances", "write_report", "publish", "format_markdown", "PAPER_ROW"]
