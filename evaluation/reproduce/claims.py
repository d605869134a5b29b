"""The report's verdicts on the paper's other experiments (issue 9, item 4), from ``experiments.json``.

:func:`experiment_claims` gives one (section, claim, paper, ours, scale, verdict) row per claim
with a result, one function per experiment; the tolerances (half a scale unit) are
:data:`.experiments.TOL`, fixed with the plan before the results, and the verdict rule is the
report's one rule (:func:`.report.matches`, :func:`.report.verdict`). Used by the report's
section 3 and by the held-out claims of the reading search (:mod:`.holdout`).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .experiments import RISE, TOL


class Reference:
    """The moderate / balanced reference of the contrast claims: a protocol's distributions at
    the training experiments' scale (m = 15, balanced weights), or None when there is none."""

    def __init__(self, moderate: dict[str, Any] | None):
        self.moderate = moderate

    def median(self, f: str) -> float | None:
        return None if self.moderate is None else (self.moderate.get(f) or {}).get("median")

    def cell(self, f: str) -> str:
        v = self.median(f)
        return "-" if v is None else f"{v:.2f}"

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


def _granularity_claims(g: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``granularity`` experiment: coarse and fine granularity against the moderate setting."""
    rows: list[tuple[str, ...]] = []
    sc = _scale_text(g, False) + "; moderate: the protocol at the same episodes"
    coarse, fine = _setting(g, m=5.0), _setting(g, m=35.0)
    pm = _med(coarse, "polarization_mean")
    drop = None if pm is None or ref.median("polarization_mean") is None else ref.median("polarization_mean") - pm > TOL["polarization_coarse"]
    ok = near(0.56, coarse, "polarization_mean", TOL["polarization_coarse"])
    rows.append(("granularity", "coarse m: average alignment drops to 0.56", "0.56",
                 f"m = 5: {format_cell(coarse, 'polarization_mean')}; moderate {ref.cell('polarization_mean')}", sc,
                 _verdict(None if ok is None else bool(ok and drop))))
    rows.append(("granularity", "coarse m: peak elongation only 3.43", "3.43",
                 f"m = 5: {format_cell(coarse, 'elongation_peak')}", sc,
                 _verdict(near(3.43, coarse, "elongation_peak", TOL["elongation"]))))
    rows.append(("granularity", "fine m: strategy entropy 2.22", "2.22", f"m = 35: {format_cell(fine, 'entropy')}", sc,
                 _verdict(near(2.22, fine, "entropy", TOL["entropy"]))))
    vals = [(_med(coarse, "polarization_mean"), _med(fine, "polarization_mean"), ref.median("polarization_mean")),
            (_med(coarse, "elongation_peak"), _med(fine, "elongation_peak"), ref.median("elongation_peak"))]
    ok = None if any(v is None for t in vals for v in t) else all(t[2] > max(t[0], t[1]) for t in vals)
    rows.append(("granularity", "moderate m has the highest alignment (0.95) and the largest elongation (7.92)",
                 "non-monotone: moderate highest",
                 f"alignment coarse / moderate / fine {vals[0][0] or 0:.2f} / {vals[0][2] or 0:.2f} / "
                 f"{vals[0][1] or 0:.2f}; peak elongation {vals[1][0] or 0:.2f} / {vals[1][2] or 0:.2f} / "
                 f"{vals[1][1] or 0:.2f}", sc, _verdict(ok)))
    return rows


def _weights_claims(w: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``weights`` experiment: the reward-weight sweep against the balanced weights."""
    rows: list[tuple[str, ...]] = []
    sc = _scale_text(w, False) + "; balanced: the protocol at the same episodes"
    cands = {name: _setting(w, w_d=a, w_o=b) for name, (a, b) in (("0.9:0.1", (0.9, 0.1)), ("1:0", (1.0, 0.0)))}

    def dd(s):
        ok = near(0.46, s, "polarization_mean", TOL["polarization_coarse"])
        pm = _med(s, "polarization_mean")
        drop = None if pm is None or ref.median("polarization_mean") is None else ref.median("polarization_mean") - pm > TOL["polarization_coarse"]
        return None if ok is None else bool(ok and drop)
    rows.append(("weights", "distance-dominated weights: polarization drops to 0.46", "0.46",
                 "; ".join(f"{n}: {format_cell(s, 'polarization_mean')}" for n, s in cands.items())
                 + f"; balanced {ref.cell('polarization_mean')}", sc + " (the paper's w_d was lost)",
                 _verdict(dd(cands["0.9:0.1"]), [dd(cands["1:0"])])))
    others = [s for s in w["settings"]]
    ok = None
    if ref.median("polarization_mean") is not None and others:
        ok = all(ref.median("polarization_mean") >= (_med(s, "polarization_mean") or 0) - TOL["polarization"]
                 and ref.median("elongation_peak") >= (_med(s, "elongation_peak") or 0) - TOL["elongation"] for s in others)
    best = max(others, key=lambda s: _med(s, "polarization_mean") or 0) if others else None
    rows.append(("weights", "balanced weights maximise polarization and elongation together (Pareto-optimal)",
                 "balanced best in both",
                 f"balanced {ref.cell('polarization_mean')} / {ref.cell('elongation_peak')}; best other "
                 f"{best['w_d'] if best else '-'}:{best['w_o'] if best else '-'} "
                 f"{_med(best, 'polarization_mean') or 0:.2f} / {_med(best, 'elongation_peak') or 0:.2f}"
                 " (alignment / peak elongation)", sc, _verdict(ok)))
    succ = [s for s in others if (_med(s, "success") or 0) >= 0.5]
    tp = [(_med(s, "target_priority") or 0) for s in succ]
    rows.append(("weights", "target priority in the conflict states at every weight pair that navigates",
                 "yes", "; ".join(f"{s['w_d']}:{s['w_o']} {_med(s, 'target_priority') or 0:.2f} of runs"
                                  for s in succ) or "no pair navigates", sc,
                 _verdict(None if not succ else all(t >= 0.5 for t in tp))))
    return rows


def _noise_claims(n: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``noise`` experiment: sensory noise."""
    rows: list[tuple[str, ...]] = []
    sc = _scale_text(n, True)
    sig = [s for s in n["settings"]]
    hi = max(sig, key=lambda s: s["sigma_deg"])
    lo = min(sig, key=lambda s: s["sigma_deg"])
    ok = all((_med(s, "polarization_steady_mean") or 0) >= 0.9 for s in sig)
    rows.append(("noise", "polarization stays high up to the largest noise (our threshold 0.9; the paper's "
                          "numbers were lost)", "high",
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
    return rows


def _targets_claims(t: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``targets`` experiment: rotated and moving targets."""
    rows: list[tuple[str, ...]] = []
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
    return rows


def _scale_claims(s_: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``scale`` experiment: group size."""
    rows: list[tuple[str, ...]] = []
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
    return rows


def _queue_claims(q: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``queue`` experiment: the queue against weighted Vicsek, and the circling after arrival."""
    rows: list[tuple[str, ...]] = []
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
    return rows


def _dqn_claims(d: dict[str, Any], ref: Reference) -> list[tuple[str, ...]]:
    """The claims of the ``dqn`` experiment: DQN against PS at the same budget."""
    rows: list[tuple[str, ...]] = []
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


#: the experiments with claims, in the report's order, and the function that reads each
_CLAIMS_BY_EXPERIMENT = (("granularity", _granularity_claims), ("weights", _weights_claims),
                         ("noise", _noise_claims), ("targets", _targets_claims), ("scale", _scale_claims),
                         ("queue", _queue_claims), ("dqn", _dqn_claims))


def experiment_claims(res: dict[str, Any], moderate: dict[str, Any] | None) -> list[tuple[str, ...]]:
    """(section, claim, paper, ours, scale, verdict) rows for every item-4 claim with a result.

    ``moderate``: a protocol's distributions at the training experiments' scale (m = 15,
    balanced weights), the reference of the contrast claims."""
    ex = res.get("experiments", {})
    ref = Reference(moderate)
    rows: list[tuple[str, ...]] = []
    for name, claims in _CLAIMS_BY_EXPERIMENT:
        if name in ex:
            rows += claims(ex[name], ref)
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


__all__ = ["experiment_claims", "format_cell", "near", "Reference"]
