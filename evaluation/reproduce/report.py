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


def load_result(path: str | Path | None, fmt: str | None = None) -> dict[str, Any] | None:
    """A result file's JSON (a folder: its ``fmt``'s summary file), checked to be of format ``fmt``;
    None for no path. A missing, unreadable or other file is one :class:`ReportError` line."""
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


def format_value(v: Any, nd: int = 2) -> str:
    """A figure as the report prints it: ``nd`` decimals (none from 1000 up), ``-`` for none."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if abs(v) >= 1000:
            return f"{v:.0f}"
        return f"{v:.{nd}f}"
    return str(v)


def format_interval(median, lo, hi, nd: int = 2) -> str:
    """``median [lo, hi]`` by :func:`format_value` (the median alone without an interval)."""
    if median is None:
        return "-"
    if lo is None or hi is None:
        return format_value(median, nd)
    return f"{format_value(median, nd)} [{format_value(lo, nd)}, {format_value(hi, nd)}]"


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


def result_file(path: str | Path, name: str) -> Path:
    """``path`` itself, or the file ``name`` in it when it is a folder."""
    p = Path(path)
    return p / name if p.is_dir() else p


#: the report's opening paragraph: what it is made from and its one verdict rule
INTRO = ("Generated by `pssim reproduce report` from the result files named below; every number is a "
         "median over independent training runs (and evaluation seeds) with its 2.5-97.5% interval in "
         "brackets (the spread of the runs). Verdicts follow one rule (evaluation/reproduce/report.py): "
         "*reproduced* when the paper's value lies in the bootstrap 95% interval of our median or within half "
         "the figure's scale of it (a drop claimed against the moderate setting must also be a drop here); "
         "*depends on a lost number* when another reading of the lost numbers reproduces it; else *not "
         "reproduced*.")


def _calibration_lines(cal: dict[str, Any]) -> list[str]:
    """Section 1: the calibration's readings and their scores, the adopted one marked."""
    adopted, sc = cal["adopted"], cal["scale"]
    lines = ["## 1. Calibration of the lost numbers", "",
             f"{len(cal['readings'])} readings, each {sc['runs']} runs x {sc['episodes']} episodes x "
             f"{sc['train_steps']} steps at N = {sc['N']}, every final H evaluated on {len(sc['eval_seeds'])} seeds x "
             f"{sc['eval_steps']} steps; stage 2 for the best {sc['top']}. Adopted: **{adopted}** "
             f"({cal['rule']}). Full table: `calibration.md` beside this study's results.", ""]
    lines += ["| reading | score (all) | stage 1 | stage 2 |", "|---|---|---|---|"]
    for t in cal["readings"]:
        lines.append(f"| {t['reading']}{' (adopted)' if t['reading'] == adopted else ''} | {format_value(t['score_all'])} | "
                     f"{format_value(t['score_stage1'])} | {format_value(t.get('score_stage2'))} |")
    return lines


def _protocol_claims(prot: dict[str, Any], readings: dict[str, dict[str, Any]]) -> list[tuple[str, ...]]:
    """The claims the protocol measures (its distributions over runs); the calibration's other
    readings decide whether a miss depends on a lost number."""
    rows = []
    ps = prot["scale"]
    scale = f"protocol: {ps['runs']} runs x {ps['episodes']} episodes, {len(ps['eval_seeds'])} seeds each"
    for what, key, tkey in PROTOCOL_CLAIMS:
        f = BY_KEY[tkey]
        d = prot["distributions"].get(key, {})
        tol = TOLERANCE * f.scale
        ok = matches(f.paper, d.get("median"), d.get("ci_lo"), d.get("ci_hi"), tol)
        others = [matches(f.paper, t["figures"].get(tkey), None, None, tol)
                  for n, t in readings.items() if n != prot.get("reading")]
        cell = format_interval(d.get("median"), d.get("lo"), d.get("hi"))
        if d.get("ci_lo") is not None:
            cell += f"; median's 95% CI {format_value(d['ci_lo'])}-{format_value(d['ci_hi'])}"
        rows.append((what, f.paper_text, cell, scale, verdict(ok, others)))
    d2, d6 = prot["distributions"]["state2_turn_deg"], prot["distributions"]["state6_turn_deg"]
    prio = (d2["median"] or 0) > 0 and (d6["median"] or 0) < 0
    rows.append(("target priority: both conflict states turn towards the target", "yes",
                 f"state 2 {format_interval(d2['median'], d2['lo'], d2['hi'], 0)} deg, state 6 "
                 f"{format_interval(d6['median'], d6['lo'], d6['hi'], 0)} deg", scale,
                 "reproduced" if prio else "not reproduced"))
    fa, su = prot["distributions"]["first_arrival"], prot["distributions"]["success"]
    rows.append(("leaders reach the target near step 4200", "~4200",
                 format_interval(fa["median"], fa["lo"], fa["hi"], 0), scale,
                 verdict(matches(4200.0, fa["median"], fa.get("ci_lo"), fa.get("ci_hi"), 300.0), [])))
    rows.append(("navigation success (every agent arrives)", "100%", format_interval(su["median"], su["lo"], su["hi"]),
                 scale, verdict(matches(1.0, su["median"], su.get("ci_lo"), su.get("ci_hi"), 0.05), [])))
    return rows


def _stage2_claims(cal: dict[str, Any], readings: dict[str, dict[str, Any]]) -> list[tuple[str, ...]]:
    """The claims of the calibration's stage-2 settings, for the adopted reading; a contrast
    claim also needs the setting to differ from the reading's moderate setting."""
    rows = []
    adopted, sc = cal["adopted"], cal["scale"]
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
        text = format_value(v)
        if moderate_key is not None and a["figures"].get(moderate_key) is not None:
            text += f" (moderate setting: {format_value(a['figures'][moderate_key])})"
        rows.append((what, f.paper_text, text, cscale + " (settings are lost numbers too)", verdict(ok, others)))
    return rows


def _queue_claim(que: dict[str, Any]) -> list[tuple[str, ...]]:
    """PS's queue against weighted Vicsek's clusters (the queue experiment's summary)."""
    ps_row = next((t for t in que["table"] if t["model"] == "PS"), None)
    vic = [t for t in que["table"] if t["model"].lower().startswith("vicsek")]
    if not (ps_row and vic):
        return []
    best_v = max(t["longitudinal_order_steady"] for t in vic)
    ok = ps_row["longitudinal_order_steady_lo"] > best_v
    qs = que["scale"]
    return [("PS forms queues where weighted Vicsek clusters (steady longitudinal order above every "
             "Vicsek w)", "yes",
             f"PS {format_interval(ps_row['longitudinal_order_steady'], ps_row['longitudinal_order_steady_lo'], ps_row['longitudinal_order_steady_hi'], 3)}"
             f"; best Vicsek {best_v:.3f}; isotropic 0.637",
             f"queue experiment: {len(qs.get('eval_seeds') or [])} seeds x {qs.get('eval_steps')} steps, "
             f"N = {qs.get('N')}, PS = {que.get('policy') or 'the shipped policy'}",
             "reproduced" if ok else "not reproduced")]


def _queue_measures(q: dict[str, Any]) -> list[str]:
    """The queue experiment's measures, every model on the same seeds."""
    from .claims import format_cell

    lines = ["", "### queue measures, every model on the same seeds", "",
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
    return lines


def _experiment_lines(exps: dict[str, Any], mod: dict[str, Any] | None, moderate: str | Path | None,
                      experiments: str | Path, out: str | Path | None) -> list[str]:
    """Section 3: the claims of the paper's other experiments (``mod``: the moderate reference
    protocol read from ``moderate``), the queue measures and the experiments' figures (linked
    relative to ``out``)."""
    from .claims import experiment_claims

    claims = experiment_claims(exps, None if mod is None else mod["distributions"])
    lines = ["", "## 3. The paper's other experiments with the adopted reading", "",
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
        lines += _queue_measures(q)
    figs = []
    base = Path(experiments) if Path(experiments).is_dir() else Path(experiments).parent
    for name in exps.get("experiments", {}):
        for png in sorted((base / name).glob("*.png")):
            rel = os.path.relpath(png, Path(out).parent if out is not None else Path.cwd())
            figs.append(f"![{name}: {png.stem}]({Path(rel).as_posix()})")
    if figs:
        lines += ["", "Figures:", ""] + figs
    return lines


def _notes_lines(notes: str | Path) -> list[str]:
    """The written findings (a Markdown file), quoted as they are."""
    try:
        text_notes = Path(notes).read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise ReportError(f"{notes}: unreadable notes ({exc.__class__.__name__})") from None
    return ["", "## Findings: why these claims do not reproduce (written, not generated)", "",
            f"From `{notes}`, by the people who ran the study; the tables above are generated.", "",
            text_notes]


def _sources_lines(calibration, protocol, prot, queue, que, experiments, exps) -> list[str]:
    """Section 4: the result files the report was made from."""
    lines = ["", "## 4. Sources", "", f"- calibration: `{calibration}`"]
    if prot is not None:
        lines.append(f"- protocol: `{protocol}` (reading {prot['reading']}; shipped run by rule: "
                     f"{prot['shipped']['run']}, {prot['shipped']['rule']})")
    if que is not None:
        lines.append(f"- queue experiment: `{queue}`")
    if exps is not None:
        lines.append(f"- experiments: `{experiments}` ({', '.join(exps.get('experiments', {}))})")
    return lines


def build_report(calibration: str | Path, protocol: str | Path | None = None, queue: str | Path | None = None,
                 out: str | Path | None = None, experiments: str | Path | None = None,
                 moderate: str | Path | None = None, notes: str | Path | None = None,
                 search: str | Path | None = None, holdout: str | Path | None = None,
                 tables: str | Path | None = None, search_protocol: str | Path | None = None) -> str:
    """REPRODUCTION.md's text from the result files (module docstring), written to ``out`` when given."""
    from .report_search import search_section

    cal = load_result(calibration, "pssim-calibration")
    prot = load_result(protocol, "pssim-protocol")
    que = load_result(queue)
    exps = None if experiments is None else load_result(result_file(experiments, "experiments.json"), "pssim-experiments")
    mod = load_result(moderate, "pssim-protocol")
    readings = {t["reading"]: t for t in cal["readings"]}
    lines = ["# Reproducing Kong et al. with pssim", "", INTRO, "",
             *(search_section(search, holdout, tables, search_protocol) if search is not None else []),
             *_calibration_lines(cal)]
    lines += ["", "## 2. Claims", ""]
    lines += ["| claim | paper | ours | scale | verdict |", "|---|---|---|---|---|"]
    rows = _protocol_claims(prot, readings) if prot is not None else []
    rows += _stage2_claims(cal, readings)
    if que is not None:
        rows += _queue_claim(que)
    for r in rows:
        lines.append("| " + " | ".join(r) + " |")
    if prot is not None:
        lines += _rule_table(Path(protocol) if Path(protocol).is_dir() else Path(protocol).parent, prot)
    if exps is not None:
        lines += _experiment_lines(exps, mod, moderate, experiments, out)
    else:
        lines += ["", "Not yet measured with the adopted reading: the experiments of issue 9 item 4 "
                      "(`pssim reproduce experiments`)."]
    if notes is not None:
        lines += _notes_lines(notes)
    lines += _sources_lines(calibration, protocol, prot, queue, que, experiments, exps)
    text = "\n".join(lines) + "\n"
    if out is not None:
        atomic_write_text(out, text)
    return text


__all__ = ["ReportError", "TOLERANCE", "build_report", "format_interval", "format_value", "load_result", "matches",
           "result_file", "verdict"]
