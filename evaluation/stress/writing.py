"""What the stress suite writes: stress.md (summary first, then one table per perturbation) and
one PNG per perturbation (each figure against the level, 95% intervals, the threshold line)."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from pssim.fileio import atomic_write_text

from .curves import CHECK_FIGURE, FIGURES
from .suite import CHECKS

log = logging.getLogger(__name__)


def _f(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.3g}"


def _cross(p: dict, c: str) -> str:
    d = p["checks"][c]
    if d["crossing"] is None:
        return "n/a"
    x0, x1 = p["levels"][0], p["levels"][-1]

    def one(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "n/a"
        if v == -math.inf:
            return f"<= {_f(float(x0))}"
        if v == math.inf:
            return f"> {_f(float(x1))}"
        return _f(v)
    lo, hi = d["crossing_interval"]
    return f"{one(d['crossing'])} ({one(lo)} to {one(hi)})"


def _decider_text(report: dict) -> str:
    """What drove the robots: the policy or controller, and the avoidance layer (and firmware)."""
    pol = report.get("policy", {})
    who = (f"Controller `{pol['controller']}`" if "controller" in pol else
           f"Policy m = {pol.get('m')}, dtheta = {pol.get('dtheta_deg')} deg, k = {pol.get('k')}")
    safety = report.get("safety", {"line": "avoidance layer: off"})
    fw = f"; firmware in the loop ({Path(safety['firmware']).name})" if safety.get("firmware") else ""
    return f"{who}; {safety['line']}{fw}."


def markdown(report: dict) -> str:
    sc, rob = report["scenario"], report["robot"]
    lines = [f"# Stress suite `{report['suite']['name']}`: {rob['name']}", "", report["summary"], "",
             f"Scenario: {sc['N']} robots, target ({sc['target'][0]:g}, {sc['target'][1]:g}) m, v = {sc['v']:g} m/s, "
             f"dt = {sc['dt']:g} s, {report['steps']} steps; seeds {report['seeds']} (the same at every level); "
             + _cost_text(report["cost"], report["workers"]), "",
             _decider_text(report), "",
             "Rule: a check PASSes at a level when the 95% bootstrap interval over seeds lies wholly on the allowed "
             "side of its limit, FAILs when wholly beyond, else INCONCLUSIVE. A perturbation tolerates up to the last "
             "level of its leading run of PASSes (all checks together) and fails at its first FAIL. The crossing is "
             "where the point estimate crosses the limit, interpolated between levels, with its bootstrap interval. "
             "Checks that fail without perturbation are left out of the curves; healthy = robots that never stop.",
             "", "## Limits", "", "| check | limit | nominal | verdict |", "|---|---|---|---|"]
    for c, t in report["thresholds"].items():
        nom = report["nominal"]["checks"][c]
        limit = f"{t['side']} {_f(t['bound'])}" + (f" ({_f(t['value'])} x nominal)" if t["times_nominal"] else "")
        lines.append(f"| {t['label']} | {limit} | {_f(nom['point'])} ({_f(nom['interval'][0])} to "
                     f"{_f(nom['interval'][1])}) | {nom['outcome']} |")
    for p in report["perturbations"]:
        lines += ["", f"## {p['label']} (`{p['field']}`)", ""]
        cv = p["curve"]
        tol = "none" if cv["tolerated"] is None else p["shown"][cv["tolerated"]]
        fa = "none" if cv["fails_at"] is None else p["shown"][cv["fails_at"]]
        lines.append(f"Tolerated up to: **{tol}**; fails at: **{fa}**"
                     + (f" ({', '.join(p['failing_checks'])})" if p["failing_checks"] else "")
                     + ("" if cv["monotone"] else f"; not monotone (passes again at "
                        f"{', '.join(p['shown'][i] for i in cv['passes_again'])})")
                     + (f"; not checked: {', '.join(p['skipped_checks'])}" if p["skipped_checks"] else "")
                     + f". Figure: `stress_{p['name']}.png`.")
        lines += ["", "| figure | nominal | " + " | ".join(p["shown"]) + " |",
                  "|---|---|" + "---|" * len(p["shown"])]
        for key, label, _ in FIGURES:
            row = [f"{_f(report['nominal']['stats'][key]['mean'])}"]
            for s in p["stats"]:
                row.append(f"{_f(s[key]['mean'])} ({_f(s[key]['lo'])}-{_f(s[key]['hi'])})")
            lines.append(f"| {label} | " + " | ".join(row) + " |")
        lines += ["", "| check | " + " | ".join(p["shown"]) + " | crossing (95% CI) |",
                  "|---|" + "---|" * (len(p["shown"]) + 1)]
        for c, d in p["checks"].items():
            tag = (" (fails nominally)" if d["fails_nominally"] else
                   " (undecided nominally)" if d.get("undecided_nominally") else "")
            lines.append(f"| {CHECKS[c][0]}{tag} | " + " | ".join(x["outcome"] for x in d["levels"])
                         + f" | {_cross(p, c)} |")
    return "\n".join(lines) + "\n"


def _cost_text(cost: dict, workers: int) -> str:
    """'330 PyBullet runs of 33 configurations in 5808 s on 2 worker(s) (mean 35.1 s per run).',
    naming the runs a --resume kept from an earlier start (their wall time is not this one's)."""
    kept = cost.get("runs_resumed") or 0
    ran = cost["runs"] - kept
    head = f"{cost['runs']} PyBullet runs of {cost['configs']} configurations"
    if kept:
        head += (f" ({kept} kept from an earlier start by --resume; {ran} run now in {cost['runs_wall_s']:.0f} s on "
                 f"{workers} worker(s))")
    else:
        head += f" in {cost['runs_wall_s']:.0f} s on {workers} worker(s)"
    return head + f" (mean {_f(cost['run_wall_s_mean'])} s per run, each run's own time)."


def write_png(path: Path, report: dict, p: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [float(v) for v in p["levels"]]
    cols = 4
    rows = math.ceil(len(FIGURES) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 2.9 * rows))
    by_fig = {CHECK_FIGURE[c]: c for c in p["checks"]}
    colour = {"PASS": "tab:green", "FAIL": "tab:red", "INCONCLUSIVE": "0.5"}
    nom = report["nominal"]["stats"]
    for ax, (key, label, _) in zip(axes.flat, FIGURES):
        m = [s[key]["mean"] for s in p["stats"]]
        lo = [s[key]["lo"] for s in p["stats"]]
        hi = [s[key]["hi"] for s in p["stats"]]
        nm = nom[key]["mean"]
        if nm is not None:
            ax.axhline(nm, color="tab:blue", ls="--", lw=1, label="nominal")
            if nom[key]["lo"] is not None and math.isfinite(nom[key]["lo"]):
                ax.axhspan(nom[key]["lo"], nom[key]["hi"], color="tab:blue", alpha=0.1, lw=0)
        c = by_fig.get(key)
        pts = [(xi, mi, li, hi_) for xi, mi, li, hi_ in zip(x, m, lo, hi) if mi is not None]
        if pts:
            ax.plot([q[0] for q in pts], [q[1] for q in pts], color="k", lw=1)
            for i, (xi, mi, li, hi_) in enumerate(pts):
                oc = p["checks"][c]["levels"][x.index(xi)]["outcome"] if c else None
                err = [[max(mi - li, 0)], [max(hi_ - mi, 0)]] if math.isfinite(li) and math.isfinite(hi_) else None
                ax.errorbar([xi], [mi], yerr=err, fmt="o", color=colour.get(oc, "k"), capsize=3, ms=4)
        if c is not None and p["checks"][c]["bound"] is not None:
            d = p["checks"][c]
            ax.axhline(d["bound"], color="tab:red", lw=1.2, label=f"limit ({d['nominal']['side']})")
            if d["crossing"] is not None and math.isfinite(d["crossing"]):
                ax.axvline(d["crossing"], color="tab:red", ls=":", lw=1)
        ax.set_title(label + (" [check]" if c else ""), fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels(p["shown"], fontsize=7, rotation=20)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(FIGURES):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{report['robot']['name']}: {p['label']} ({p['field']}); points: mean over "
                 f"{len(report['seeds'])} seeds, bars: 95% bootstrap interval, green PASS / red FAIL / grey "
                 "INCONCLUSIVE", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(report: dict, out: Path) -> None:
    files = {"json": str(out / "stress.json"), "markdown": str(out / "stress.md"), "png": {}}
    try:
        import matplotlib  # noqa: F401
        for p in report["perturbations"]:
            path = out / f"stress_{p['name']}.png"
            write_png(path, report, p)
            files["png"][p["name"]] = str(path)
    except ImportError:
        log.warning("matplotlib is not installed: no stress PNGs")
    report["files"] = files
    atomic_write_text(out / "stress.md", markdown(report))
