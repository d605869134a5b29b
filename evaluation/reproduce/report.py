"""``REPRODUCTION.md`` from the reproduction suite's results (issue 9, item 5).

Inputs (each optional except the calibration): the calibration's ``calibration.json``, the
protocol's ``protocol.json`` and the ``queue`` experiment's ``summary.json``. Every claim gets
the paper's value, ours (median and 95% interval over runs), the scale it was measured at,
and a verdict by one rule (:func:`verdict`):

- **reproduced**: the paper's value lies inside the 95% interval of our median (a bootstrap
  over runs; not the spread of the runs), or within the figure's tolerance (half its scale
  in :mod:`.targets`) of our median; a claim of a *contrast* (coarse granularity or
  distance-dominated weights against the moderate setting) also needs our setting to differ
  from our moderate setting by more than that tolerance;
- **depends on a lost number**: not reproduced with the adopted reading, but reproduced by at
  least one other reading of the calibration study (so a number the text lost decides it);
- **not reproduced**: neither;
- **not measured**: no result at the scale this report was built from.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from pssim.errors import PssimError
from pssim.fileio import atomic_write_text

from .targets import BY_KEY


class ReportError(PssimError, ValueError):
    """A result file is missing or unreadable (one line)."""


def _load(path: str | Path | None, fmt: str | None = None) -> dict[str, Any] | None:
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        p = p / {"pssim-calibration": "calibration.json", "pssim-protocol": "protocol.json"}.get(fmt or "", "summary.json")
    if not p.exists():
        raise ReportError(f"{p}: no such result file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ReportError(f"{p}: unreadable ({exc.__class__.__name__})") from None
    if fmt and data.get("format") != fmt:
        raise ReportError(f"{p}: not a {fmt} result (format {data.get('format')!r})")
    return data


def matches(paper: float | tuple[float, float], median: float | None, lo: float | None, hi: float | None,
            tol: float) -> bool | None:
    """Whether a result matches the paper (see the module docstring); None without a result."""
    if median is None or not math.isfinite(median):
        return None
    if isinstance(paper, tuple):
        p_lo, p_hi = paper
    else:
        p_lo = p_hi = float(paper)
    if lo is not None and hi is not None and lo <= p_hi and hi >= p_lo:
        return True
    dist = max(0.0, p_lo - median, median - p_hi)
    return dist <= tol


#: the tolerance of a claim, in units of its target's scale
TOLERANCE = 0.5


def verdict(adopted: bool | None, others: list[bool | None]) -> str:
    if adopted is None:
        return "not measured"
    if adopted:
        return "reproduced"
    if any(o for o in others):
        return "depends on a lost number"
    return "not reproduced"


def _fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if abs(v) >= 1000:
            return f"{v:.0f}"
        return f"{v:.{nd}f}"
    return str(v)


def _cell(median, lo, hi, nd: int = 2) -> str:
    if median is None:
        return "-"
    if lo is None or hi is None:
        return _fmt(median, nd)
    return f"{_fmt(median, nd)} [{_fmt(lo, nd)}, {_fmt(hi, nd)}]"


#: claims read from the protocol (key in its distributions, target key for the tolerance)
PROTOCOL_CLAIMS = (
    ("ECM average entropy (m = 15), nats", "entropy", "entropy"),
    ("deterministic states (of 9)", "deterministic_rows", "deterministic_rows"),
    ("conflict states take actions 9 / 5 with p = 1 (miss, 0 = exact)", "conflict_miss", "conflict_miss"),
    ("polarization at t = 100", "polarization_aligned", "polarization_aligned"),
    ("average alignment (Table 3), whole-run mean polarization", "polarization_mean", "polarization_mean"),
    ("peak elongation before arrival", "elongation_peak", "elongation_peak"),
    ("polarization after arrival (rotation around the target)", "polarization_after_arrival",
     "polarization_after_arrival"),
)
#: (claim, target key, the moderate setting's key when the claim is a contrast with it)
CAL_STAGE2 = (("coarse granularity: mean polarization drops (to 0.56)", "coarse_polarization_mean", "polarization_mean"),
              ("coarse granularity: peak elongation", "coarse_elongation_peak", None),
              ("fine granularity: ECM entropy", "fine_entropy", None),
              ("distance-dominated weights: mean polarization drops (to 0.46)", "distance_polarization_mean",
               "polarization_mean"))


def _rule_table(pdir: Path, prot: dict[str, Any]) -> list[str]:
    """Per state, what the runs' final H choose: the most likely turn of each run, counted over
    runs, and the median of its probability (an elementwise median table would mix runs whose
    rows peak at different actions). Reads the policies beside the protocol's summary."""
    import numpy as np

    from pssim.interpret import state_name
    from pssim.policy import Policy, action_turns_deg

    files = sorted((pdir / "policies").glob("run_*.json")) or sorted(pdir.glob("train/run_*/policy.json"))
    if not files:
        return []
    pols = [Policy.load(f) for f in files]
    P = np.array([p.probabilities() for p in pols])
    turns = action_turns_deg(pols[0].m, pols[0].dtheta_deg)
    out = ["", f"What the {len(pols)} runs' final H choose, state by state: each run's most likely turn, counted "
               "over runs, and the median over runs of that action's probability:", "",
           "| state | most likely turn (runs) | median p of it | paper |", "|---|---|---|---|"]
    paper = {2: "+10 deg (action 9), p = 1", 6: "-10 deg (action 5), p = 1"}
    for si in range(9):
        best = P[:, si, :].argmax(axis=1)
        counts: dict[float, int] = {}
        for a in best:
            counts[float(turns[a])] = counts.get(float(turns[a]), 0) + 1
        text = ", ".join(f"{t:+.0f} deg ({c})" for t, c in sorted(counts.items(), key=lambda kv: -kv[1]))
        pmax = float(np.median(P[np.arange(len(pols)), si, best]))
        out.append(f"| {si} {state_name(si)} | {text} | {pmax:.2f} | {paper.get(si, '-')} |")
    return out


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


def search_section(search: str | Path, holdout: str | Path | None = None,
                   tables: str | Path | None = None, protocol: str | Path | None = None) -> list[str]:
    """Section 0 of REPRODUCTION.md: the reading search's verdict on each central claim, its
    coverage, the best reading's held-out claims and the rule tables that give the figures."""
    sp = Path(search)
    srch = _load(sp / "search.json" if sp.is_dir() else sp, "pssim-reproduce-search")
    hold = None
    if holdout is not None:
        hp = Path(holdout)
        hold = _load(hp / "holdout.json" if hp.is_dir() else hp, "pssim-reproduce-holdout")
    cov = srch["coverage"]
    rungs = srch.get("rungs") or []
    hi = srch.get("highest_rung")
    top = rungs[hi] if hi is not None and hi < len(rungs) else {}
    scale = (f"search rung {hi}: {top.get('runs')} runs x {top.get('episodes')} episodes x 10000 steps, "
             f"{top.get('seeds')} seeds each" if top else "search")
    best = srch["best"][0] if srch.get("best") else {}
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
    rows = srch.get("top_rung") or srch.get("best") or []
    prot = None
    if protocol is not None:
        pp = Path(protocol)
        prot = _load(pp / "protocol.json" if pp.is_dir() else pp, "pssim-protocol")
    if prot is None:
        lines += ["A verdict needs the figure within the tolerance of the paper's (half a scale unit) for the best "
                  "reading; *not found* says the search's coverage did not find it, which is not a proof that no "
                  "reading gives it. The last column is the closest value any trial at that rung reached, with its "
                  "trial (a different reading per column: no single reading is claimed by it).", "",
                  "| claim | paper | best reading | verdict | closest of any trial | scale |", "|---|---|---|---|---|---|"]
    else:
        sc = prot["scale"]
        scale = (f"protocol of {prot['reading']}: {sc['runs']} runs x {sc['episodes']} episodes x "
                 f"{sc['train_steps']} steps, {len(sc['eval_seeds'])} seeds each")
        lines += ["Verdicts come from the best reading's own protocol (its runs trained anew, every final H on the "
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
        ctxt = "-" if closest is None else f"{_fmt(closest.get(key))} (trial {closest['trial']})"
        if prot is None:
            verdict = "reproduced at search scale" if _near(paper, best.get(key), tol) else "not found"
            lines.append(f"| {label} | {ptxt} | {_fmt(best.get(key))} | {verdict} | {ctxt} | {scale} |")
            continue
        d = prot["distributions"].get(key) or {}
        ok = matches(paper, d.get("median"), d.get("ci_lo"), d.get("ci_hi"), tol)
        cell = (f"{_cell(d.get('median'), d.get('lo'), d.get('hi'))}; CI {_fmt(d.get('ci_lo'))}-{_fmt(d.get('ci_hi'))}"
                if d else "-")
        lines.append(f"| {label} | {ptxt} | {_fmt(best.get(key))} | {cell} | "
                     f"{'reproduced' if ok else 'not reproduced' if ok is not None else 'not measured'} | "
                     f"{ctxt} | {scale} |")
    if hold is not None:
        held = [c for c in hold["claims"]]
        n_ok = sum(c["verdict"] == "reproduced" for c in held)
        lines += ["", f"Claims kept out of the objective, for the best reading (trial {hold['trial']}, "
                      f"{hold['policies']} policies; `pssim reproduce holdout`): {n_ok} of {len(held)} reproduced.", "",
                  "| claim | paper | ours | verdict |", "|---|---|---|---|"]
        lines += [f"| {c['section']}: {c['claim']} | {c['paper']} | {c['ours']} | {c['verdict']} |" for c in held]
    if tables is not None:
        tp = Path(tables)
        tab = _load(tp / "tables.json" if tp.is_dir() else tp)
        if tab is not None:
            lines += ["", "Rule tables (`pssim reproduce tables`, mirror-symmetric 9-state tables scored on the "
                          "same objective): see `" + str(tables) + "` for the tables and their figures."]
            bt = (tab.get("best") or [None])[0]
            if isinstance(bt, dict):
                f = bt.get("figures", bt)
                turns = bt.get("turns_deg")
                lines.append(f"Best table (states 0-8 turn {turns} deg, eps {bt.get('eps')}): objective "
                             f"{_fmt(bt.get('objective'))}; " + ", ".join(
                                 f"{k} {_fmt(f.get(k))}" for k in ("polarization_aligned", "polarization_mean",
                                                                   "polarization_after_arrival", "conflict_miss",
                                                                   "entropy", "deterministic_rows", "elongation_peak")
                                 if k in f) + ".")
    return lines + [""]


def build_report(calibration: str | Path, protocol: str | Path | None = None, queue: str | Path | None = None,
                 out: str | Path | None = None, experiments: str | Path | None = None,
                 moderate: str | Path | None = None, notes: str | Path | None = None,
                 search: str | Path | None = None, holdout: str | Path | None = None,
                 tables: str | Path | None = None, search_protocol: str | Path | None = None) -> str:
    cal = _load(calibration, "pssim-calibration")
    prot = _load(protocol, "pssim-protocol")
    que = _load(queue)
    exps = None
    if experiments is not None:
        ep = Path(experiments)
        exps = _load(ep / "experiments.json" if ep.is_dir() else ep, "pssim-experiments")
    mod = _load(moderate, "pssim-protocol")
    adopted = cal["adopted"]
    readings = {t["reading"]: t for t in cal["readings"]}
    sc = cal["scale"]
    lines = ["# Reproducing Kong et al. with pssim", "",
             "Generated by `pssim reproduce report` from the result files named below; every number is a "
             "median over independent training runs (and evaluation seeds) with its 2.5-97.5% interval in "
             "brackets (the spread of the runs). Verdicts follow one rule (evaluation/reproduce/report.py): "
             "*reproduced* when the paper's value lies in the bootstrap 95% interval of our median or within half "
             "the figure's scale of it (a drop claimed against the moderate setting must also be a drop here); "
             "*depends on a lost number* when another reading of the lost numbers reproduces it; else *not "
             "reproduced*.", "",
             *(search_section(search, holdout, tables, search_protocol) if search is not None else []),
             "## 1. Calibration of the lost numbers", "",
             f"{len(readings)} readings, each {sc['runs']} runs x {sc['episodes']} episodes x {sc['train_steps']} "
             f"steps at N = {sc['N']}, every final H evaluated on {len(sc['eval_seeds'])} seeds x "
             f"{sc['eval_steps']} steps; stage 2 for the best {sc['top']}. Adopted: **{adopted}** "
             f"({cal['rule']}). Full table: `calibration.md` beside this study's results.", ""]
    lines += ["| reading | score (all) | stage 1 | stage 2 |", "|---|---|---|---|"]
    for t in cal["readings"]:
        lines.append(f"| {t['reading']}{' (adopted)' if t['reading'] == adopted else ''} | {_fmt(t['score_all'])} | "
                     f"{_fmt(t['score_stage1'])} | {_fmt(t.get('score_stage2'))} |")
    lines += ["", "## 2. Claims", ""]
    lines += ["| claim | paper | ours | scale | verdict |", "|---|---|---|---|---|"]
    rows = []
    if prot is not None:
        ps = prot["scale"]
        scale = f"protocol: {ps['runs']} runs x {ps['episodes']} episodes, {len(ps['eval_seeds'])} seeds each"
        for what, key, tkey in PROTOCOL_CLAIMS:
            f = BY_KEY[tkey]
            d = prot["distributions"].get(key, {})
            tol = TOLERANCE * f.scale
            ok = matches(f.paper, d.get("median"), d.get("ci_lo"), d.get("ci_hi"), tol)
            others = [matches(f.paper, t["figures"].get(tkey), None, None, tol)
                      for n, t in readings.items() if n != prot.get("reading")]
            cell = _cell(d.get("median"), d.get("lo"), d.get("hi"))
            if d.get("ci_lo") is not None:
                cell += f"; median's 95% CI {_fmt(d['ci_lo'])}-{_fmt(d['ci_hi'])}"
            rows.append((what, f.paper_text, cell, scale, verdict(ok, others)))
        d2, d6 = prot["distributions"]["state2_turn_deg"], prot["distributions"]["state6_turn_deg"]
        prio = (d2["median"] or 0) > 0 and (d6["median"] or 0) < 0
        rows.append(("target priority: both conflict states turn towards the target", "yes",
                     f"state 2 {_cell(d2['median'], d2['lo'], d2['hi'], 0)} deg, state 6 "
                     f"{_cell(d6['median'], d6['lo'], d6['hi'], 0)} deg", scale,
                     "reproduced" if prio else "not reproduced"))
        fa, su = prot["distributions"]["first_arrival"], prot["distributions"]["success"]
        rows.append(("leaders reach the target near step 4200", "~4200",
                     _cell(fa["median"], fa["lo"], fa["hi"], 0), scale,
                     verdict(matches(4200.0, fa["median"], fa.get("ci_lo"), fa.get("ci_hi"), 300.0), [])))
        rows.append(("navigation success (every agent arrives)", "100%", _cell(su["median"], su["lo"], su["hi"]),
                     scale, verdict(matches(1.0, su["median"], su.get("ci_lo"), su.get("ci_hi"), 0.05), [])))
    a = readings[adopted]
    cscale = f"calibration: {sc['runs']} runs x {sc['episodes']} episodes"
    for what, tkey, moderate_key in CAL_STAGE2:
        f = BY_KEY[tkey]
        tol = TOLERANCE * f.scale

        def ok_for(t):
            v = t["figures"].get(tkey)
            hit = matches(f.paper, v, None, None, tol)
            if hit and moderate_key is not None:  # a contrast: the moderate setting must differ
                mod = t["figures"].get(moderate_key)
                hit = mod is not None and abs(v - mod) > tol
            return hit

        v = a["figures"].get(tkey)
        ok = ok_for(a)
        others = [ok_for(t) for n, t in readings.items() if n != adopted]
        text = _fmt(v)
        if moderate_key is not None and a["figures"].get(moderate_key) is not None:
            text += f" (moderate setting: {_fmt(a['figures'][moderate_key])})"
        rows.append((what, f.paper_text, text, cscale + " (settings are lost numbers too)", verdict(ok, others)))
    if que is not None:
        ps_row = next((t for t in que["table"] if t["model"] == "PS"), None)
        vic = [t for t in que["table"] if t["model"].lower().startswith("vicsek")]
        if ps_row and vic:
            best_v = max(t["longitudinal_order_steady"] for t in vic)
            ok = ps_row["longitudinal_order_steady_lo"] > best_v
            qs = que["scale"]
            rows.append(("PS forms queues where weighted Vicsek clusters (steady longitudinal order above every "
                         "Vicsek w)", "yes",
                         f"PS {_cell(ps_row['longitudinal_order_steady'], ps_row['longitudinal_order_steady_lo'], ps_row['longitudinal_order_steady_hi'], 3)}"
                         f"; best Vicsek {best_v:.3f}; isotropic 0.637",
                         f"queue experiment: {len(qs.get('eval_seeds') or [])} seeds x {qs.get('eval_steps')} steps, "
                         f"N = {qs.get('N')}, PS = {que.get('policy') or 'the shipped policy'}",
                         "reproduced" if ok else "not reproduced"))
    for r in rows:
        lines.append("| " + " | ".join(r) + " |")
    if prot is not None:
        lines += _rule_table(Path(protocol) if Path(protocol).is_dir() else Path(protocol).parent, prot)
    if exps is not None:
        from .claims import experiment_claims

        claims = experiment_claims(exps, None if mod is None else mod["distributions"])
        lines += ["", "## 3. The paper's other experiments with the adopted reading", "",
                  "Settings and scale fixed in `evaluation/reproduce/plan.toml` before the runs (`pssim reproduce "
                  "experiments`). Ours: median over runs of each run's seed median [2.5-97.5% spread of the runs]; "
                  "CI: bootstrap 95% interval of the median. Frozen experiments evaluate every final policy of the "
                  "protocol; training experiments train their own runs. Tolerances: half a scale unit "
                  "(`evaluation.reproduce.experiments.TOL`)."]
        if mod is not None:
            ms = mod["scale"]
            lines.append(f"The moderate / balanced reference: protocol with {ms['runs']} runs x {ms['episodes']} "
                         f"episodes (`{moderate}`).")
        section = None
        for sec, *r in claims:
            if sec != section:
                lines += ["", f"### {sec}", "", "| claim | paper | ours | scale | verdict |", "|---|---|---|---|---|"]
                section = sec
            lines.append("| " + " | ".join(r) + " |")
        q = exps.get("experiments", {}).get("queue")
        if q is not None:
            from .claims import format_cell

            lines += ["", "### queue measures, every model on the same seeds", "",
                      "PS: median over the protocol's policies of each one's seed median [spread of the policies]; "
                      "the hand-set baselines: median over seeds [spread of the seeds]. Longitudinal order: mean |cos| between heading and the direction "
                      "to the nearest neighbour (1 a file, 0.637 an isotropic cloud).", "",
                      "| model | longitudinal order, steady | elongation, steady | elongation, peak | polarization "
                      "after arrival | centroid turn after arrival (rad/step) |", "|---|---|---|---|---|---|"]
            for st in q["settings"]:
                name = st["model"] if st.get("w") in (None, "") else f"{st['model']} w = {st['w']:g}"
                lines.append(f"| {name} | {format_cell(st, 'longitudinal_order_steady', 3)} | {format_cell(st, 'elongation_steady')} | "
                             f"{format_cell(st, 'elongation_peak')} | {format_cell(st, 'polarization_after_arrival')} | "
                             f"{format_cell(st, 'circling_turn_rate_abs', 4)} |")
        figs = []
        base = Path(experiments) if Path(experiments).is_dir() else Path(experiments).parent
        for name in exps.get("experiments", {}):
            for png in sorted((base / name).glob("*.png")):
                rel = os.path.relpath(png, Path(out).parent if out is not None else Path.cwd())
                figs.append(f"![{name}: {png.stem}]({Path(rel).as_posix()})")
        if figs:
            lines += ["", "Figures:", ""] + figs
    else:
        lines += ["", "Not yet measured with the adopted reading: the experiments of issue 9 item 4 "
                      "(`pssim reproduce experiments`)."]
    if notes is not None:
        try:
            text_notes = Path(notes).read_text(encoding="utf-8").strip()
        except OSError as exc:
            raise ReportError(f"{notes}: unreadable notes ({exc.__class__.__name__})") from None
        lines += ["", "## Findings: why these claims do not reproduce (written, not generated)", "",
                  f"From `{notes}`, by the people who ran the study; the tables above are generated.", "",
                  text_notes]
    lines += ["", "## 4. Sources", "", f"- calibration: `{calibration}`"]
    if prot is not None:
        lines.append(f"- protocol: `{protocol}` (reading {prot['reading']}; shipped run by rule: "
                     f"{prot['shipped']['run']}, {prot['shipped']['rule']})")
    if que is not None:
        lines.append(f"- queue experiment: `{queue}`")
    if exps is not None:
        lines.append(f"- experiments: `{experiments}` ({', '.join(exps.get('experiments', {}))})")
    text = "\n".join(lines) + "\n"
    if out is not None:
        atomic_write_text(out, text)
    return text
