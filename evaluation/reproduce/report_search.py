"""Section 0 of ``REPRODUCTION.md``: the reading search of issue 21 (:mod:`.search`).

The search's verdict on each central claim of the paper (:data:`CENTRAL`), from the best
reading's own protocol when one is given (the report's one rule, :func:`.report.matches`), its
coverage, the best reading's held-out claims (:mod:`.holdout`) and the best rule table
(:mod:`.tables`). :func:`.report.build_report` puts it first.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .report import format_interval, format_value, load_result, matches, result_file


#: the central claims of issue 21 the search's section gives a verdict: (label, figure, paper, tolerance)
CENTRAL = (("whole-run mean polarization", "polarization_mean", 0.95, 0.025),
           ("polarization after arrival (the group circles as one body)", "polarization_after_arrival", 0.98, 0.05),
           ("conflict states take actions 9 / 5 with p = 1 (miss, 0 = exact)", "conflict_miss", 0.0, 0.25),
           ("average entropy (m = 15), nats", "entropy", 0.44, 0.125),
           ("deterministic states (of 9)", "deterministic_rows", 6.0, 0.75),
           ("peak elongation before arrival (the queue)", "elongation_peak", (7.9, 8.3), 1.0))


def _near(paper, value, tol) -> bool:
    if value is None:
        return False
    if isinstance(paper, tuple):
        return paper[0] - tol <= value <= paper[1] + tol
    return abs(value - paper) <= tol


def _dist(paper, value) -> float:
    if value is None:
        return math.inf
    if isinstance(paper, tuple):
        return max(0.0, paper[0] - value, value - paper[1])
    return abs(value - paper)

def _best(srch: dict[str, Any]) -> dict[str, Any]:
    return srch["best"][0] if srch.get("best") else {}


def _search_intro(srch: dict[str, Any]) -> tuple[list[str], str]:
    """Section 0's first paragraph (the search, its coverage, the best reading) and the scale of
    the search's figures (its highest rung)."""
    cov = srch["coverage"]
    rungs = srch.get("rungs") or []
    hi = srch.get("highest_rung")
    top = rungs[hi] if hi is not None and hi < len(rungs) else {}
    scale = (f"search rung {hi}: {top.get('runs')} runs x {top.get('episodes')} episodes x 10000 steps, "
             f"{top.get('seeds')} seeds each" if top else "search")
    best = _best(srch)
    rung_text = "; ".join(f"{r['runs']} x {r['episodes']}" for r in rungs)
    trials = sum(cov["trials"].values())
    lines = ["## 0. The reading search (issue 21)", "",
             f"`pssim reproduce search` (evaluation/reproduce/search.py): Optuna's multivariate TPE over every lost "
             f"number and the training readings of docs/model.md 6.1 at once, with successive halving over "
             f"{len(rungs)} rungs ({rung_text}; runs x episodes). "
             f"Coverage: {trials} trials ({', '.join(f'{k.lower()} {v}' for k, v in sorted(cov['trials'].items()))}), "
             f"{cov['cpu_hours']:.1f} worker-hours (trial wall time, one core each), {cov['episodes']} episodes trained "
             f"(the calibration study: 84,000). The best reading by the rule fixed before the search "
             f"({srch['rule']}) is trial {best.get('trial')}: `{best.get('reading')}`.", "",
             ]
    return lines, scale


def _central_claims(srch: dict[str, Any], prot: dict[str, Any] | None, scale: str) -> list[str]:
    """The table of the central claims: the search's verdict (``prot`` None) or the verdict of
    the best reading's own protocol ``prot``, beside the closest value of any trial."""
    best = _best(srch)
    rows = srch.get("top_rung") or srch.get("best") or []
    if prot is None:
        lines = ["A verdict needs the figure within the tolerance of the paper's (half a scale unit) for the best "
                 "reading; *not found* says the search's coverage did not find it, which is not a proof that no "
                 "reading gives it. The last column is the closest value any trial at that rung reached, with its "
                 "trial (a different reading per column: no single reading is claimed by it).", "",
                 "| claim | paper | best reading | verdict | closest of any trial | scale |", "|---|---|---|---|---|---|"]
    else:
        sc = prot["scale"]
        scale = (f"protocol of {prot['reading']}: {sc['runs']} runs x {sc['episodes']} episodes x "
                 f"{sc['train_steps']} steps, {len(sc['eval_seeds'])} seeds each")
        lines = ["Verdicts come from the best reading's own protocol (its runs trained anew, every final H on the "
                 "same seeds): *reproduced* when the paper's value lies in the bootstrap 95% interval of the median "
                 "over runs or within half a scale unit of it (the rule of section 2). The search's figure (its "
                 "highest rung, few runs) is beside it: a reading chosen as the best of many is flattered by its "
                 "own selection, which its protocol corrects. The closest-of-any-trial column is a different "
                 "reading per row: no single reading is claimed by it.", "",
                 "| claim | paper | best reading (search) | its protocol: median [spread of runs]; median's 95% CI "
                 "| verdict (protocol) | closest of any trial | scale |", "|---|---|---|---|---|---|---|"]
    for label, key, paper, tol in CENTRAL:
        closest = min(rows, key=lambda r: _dist(paper, r.get(key)), default=None)
        ptxt = f"{paper[0]:g}-{paper[1]:g}" if isinstance(paper, tuple) else f"{paper:g}"
        ctxt = "-" if closest is None else f"{format_value(closest.get(key))} (trial {closest['trial']})"
        if prot is None:
            verdict = "reproduced at search scale" if _near(paper, best.get(key), tol) else "not found"
            lines.append(f"| {label} | {ptxt} | {format_value(best.get(key))} | {verdict} | {ctxt} | {scale} |")
            continue
        d = prot["distributions"].get(key) or {}
        ok = matches(paper, d.get("median"), d.get("ci_lo"), d.get("ci_hi"), tol)
        cell = (f"{format_interval(d.get('median'), d.get('lo'), d.get('hi'))}; CI {format_value(d.get('ci_lo'))}-{format_value(d.get('ci_hi'))}"
                if d else "-")
        lines.append(f"| {label} | {ptxt} | {format_value(best.get(key))} | {cell} | "
                     f"{'reproduced' if ok else 'not reproduced' if ok is not None else 'not measured'} | "
                     f"{ctxt} | {scale} |")
    return lines


def _holdout_lines(hold: dict[str, Any]) -> list[str]:
    """The best reading's claims kept out of the search's objective (``reproduce holdout``)."""
    held = [c for c in hold["claims"]]
    n_ok = sum(c["verdict"] == "reproduced" for c in held)
    lines = ["", f"Claims kept out of the objective, for the best reading (trial {hold['trial']}, "
                 f"{hold['policies']} policies; `pssim reproduce holdout`): {n_ok} of {len(held)} reproduced.", "",
             "| claim | paper | ours | verdict |", "|---|---|---|---|"]
    lines += [f"| {c['section']}: {c['claim']} | {c['paper']} | {c['ours']} | {c['verdict']} |" for c in held]
    return lines


def _tables_lines(tables: str | Path) -> list[str]:
    """Where the rule tables are, and the figures of the best one (``reproduce tables``)."""
    tab = load_result(result_file(tables, "tables.json"))
    if tab is None:
        return []
    lines = ["", "Rule tables (`pssim reproduce tables`, mirror-symmetric 9-state tables scored on the "
                 "same objective): see `" + str(tables) + "` for the tables and their figures."]
    bt = (tab.get("best") or [None])[0]
    if isinstance(bt, dict):
        f = bt.get("figures", bt)
        turns = bt.get("turns_deg")
        lines.append(f"Best table (states 0-8 turn {turns} deg, eps {bt.get('eps')}): objective "
                     f"{format_value(bt.get('objective'))}; " + ", ".join(
                         f"{k} {format_value(f.get(k))}" for k in ("polarization_aligned", "polarization_mean",
                                                           "polarization_after_arrival", "conflict_miss",
                                                           "entropy", "deterministic_rows", "elongation_peak")
                         if k in f) + ".")
    return lines


def search_section(search: str | Path, holdout: str | Path | None = None,
                   tables: str | Path | None = None, protocol: str | Path | None = None) -> list[str]:
    """Section 0 of REPRODUCTION.md: the reading search's verdict on each central claim, its
    coverage, the best reading's held-out claims and the rule tables that give the figures."""
    srch = load_result(result_file(search, "search.json"), "pssim-reproduce-search")
    hold = None if holdout is None else load_result(result_file(holdout, "holdout.json"), "pssim-reproduce-holdout")
    lines, scale = _search_intro(srch)
    prot = None if protocol is None else load_result(result_file(protocol, "protocol.json"), "pssim-protocol")
    lines += _central_claims(srch, prot, scale)
    if hold is not None:
        lines += _holdout_lines(hold)
    if tables is not None:
        lines += _tables_lines(tables)
    return lines + [""]


__all__ = ["CENTRAL", "search_section"]
