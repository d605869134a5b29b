"""What a validation writes: the plain-language paragraph, validation.md, timeseries.csv,
validation.png, report.html and validation.json (:func:`write_validation`, the last step of
:func:`evaluation.validate.validate`), and the tables and number formats :mod:`evaluation.report`
shares."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np

from pssim.fileio import atomic_write_text, json_default, write_csv

from .common import SERIES, FAIL, INCONCLUSIVE, PASS, WORLDS, fmt_num, fmt_pct
from .verdicts import ARRIVAL_KEYS, PAIRED, MIN_SEEDS

log = logging.getLogger(__name__)

#: the figures compared between the worlds in the side-by-side table
COMPARED = (  # (key in summaries, label, unit)
    ("polarization_aligned", "polarization at t=100", ""),
    ("polarization_steady_mean", "polarization, steady window mean", ""),
    ("elongation_steady", "elongation, steady-window median", ""),
    ("elongation_peak", "elongation, peak before first arrival", ""),
    ("first_arrival_s", "first arrival", "s"),
    ("last_arrival_s", "last arrival (all arrived)", "s"),
    ("arrived_fraction", "arrived fraction", ""),
    ("success", "success rate", ""),
    ("mean_path_to_arrival", "mean path until arrival", "m"),
    ("mean_path_length", "mean path length, whole run", "m"),
    ("final_centroid_distance", "final centroid distance to target", "m"),
)
#: the PyBullet-only figures (key, label), each reported over the navigation and the whole run
PHYSICS_FIGURES = (
    ("contacts_per_robot_minute", "robot-robot contacts per robot-minute"),
    ("impact_speed_median_m_s", "impact speed, median (m/s)"),
    ("impact_speed_p95_m_s", "impact speed, 95th percentile (m/s)"),
    ("min_centre_distance_min_m", "minimum centre distance, smallest (m)"),
    ("min_centre_distance_p5_m", "minimum centre distance, 5th percentile (m)"),
    ("min_centre_distance_median_m", "minimum centre distance, median (m)"),
    ("min_gap_min_m", "smallest gap between footprints, smallest (m)"),
    ("min_gap_p5_m", "smallest gap between footprints, 5th percentile (m)"),
    ("mean_speed_m_s", "mean forward speed (m/s)"),
    ("saturated_fraction", "commands at the wheel limit (share)"),
    ("turn_achieved_over_commanded", "achieved / commanded turn"),
    ("turn_planned_over_commanded", "saturated (planned) / commanded turn"),
    ("turn_achieved_over_planned", "achieved / planned turn"),
    ("feasible_turn_achieved_over_commanded", "achieved / commanded turn, feasible commands"),
    ("stuck_time_share", "robot time stuck (share)"),
    ("tipped_robots", "tipped robots"),
    ("stuck_robots", "robots stuck at least once"),
)


# -- the plain-language paragraph --------------------------------------------------------------------
class _Facts:
    """A report's verdicts by check and its PyBullet means, as :func:`explain`'s parts read them."""

    def __init__(self, report: dict):
        self.report = report
        self.by = {v["check"]: v for v in report["verdicts"]}
        self.agg = report["aggregate"]
        self.name = report["robot"]["name"]

    def pmean(self, key):
        return (self.agg["pybullet"].get(key) or {}).get("mean")

    def out(self, check):
        return self.by.get(check, {}).get("outcome")


def _contact_text(f: _Facts) -> str | None:
    if not (f.out("contacts_per_robot_minute") == FAIL or f.out("impact_speed_p95") == FAIL):
        return None
    imp = f.by.get("impact_speed_p95", {}).get("statistic")
    return (f"robots touched each other {fmt_num(f.pmean('nav_contacts_per_robot_minute'))} times per robot-minute "
            "while navigating" + (f", at up to {fmt_num(imp)} m/s (95th percentile)" if imp is not None else "")
            + ": the twin's point agents pass through one another, robots cannot")


def _model_causes(f: _Facts) -> tuple[list[str], str | None]:
    """The calibration and turn causes, and the contact text when it was not folded into the turn."""
    report, causes = f.report, []
    cal = report.get("calibration")
    if cal and cal.get("verdict") == FAIL:
        failing = [ln.split(" ", 1)[1] for ln in cal.get("lines", []) if ln.startswith(FAIL)]
        causes.append(f"the {f.name} alone failed its calibration ({'; '.join(failing) or 'see below'}): it does not "
                      "drive as its file says, so the swarm figures below rest on a robot model that is off")
    turn = f.pmean("nav_turn_achieved_over_planned")
    turn_fail = f.out("turn_achieved_over_planned") == FAIL and turn is not None
    contact_text = _contact_text(f)
    # a turn larger than planned cannot come from pushing: the robot model is off; a smaller one
    # with failing contacts is most likely the pushing
    if turn_fail and turn < 1 and contact_text:
        causes.append(contact_text + f", and pushing bent their turns to {turn:.2f}x the planned turn")
        contact_text = None
    elif turn_fail:
        causes.append(f"the robots turned {turn:.2f}x the turn their wheel commands planned: the drive's robot "
                      f"model (track {report['robot']['track'] * 1000:.1f} mm, wheel radius "
                      f"{report['robot']['wheel_radius'] * 1000:.1f} mm) does not match how the body moves; check the "
                      "track and wheel radius (pssim robots calibrate)")
    return causes, contact_text


def _causes(f: _Facts) -> list[str]:
    """The causes, in the order in which one leads to the next (:func:`explain`)."""
    report = f.report
    causes, contact_text = _model_causes(f)
    sat = f.pmean("nav_saturated_fraction")
    ratio_v = f.by.get("nav_mean_speed_m_s", {}).get("statistic")
    arr_v = f.by.get("first_arrival_s", {})
    slow = f.out("nav_mean_speed_m_s") in (FAIL, INCONCLUSIVE) and ratio_v is not None and ratio_v < 1
    if sat is not None and f.out("saturated_fraction") == FAIL:
        s = (f"{sat:.0%} of commands exceeded the {f.name}'s wheel limit (it turns at most "
             f"{report['max_turn_per_period_deg']:.3g} deg per period at {report['scenario']['v']:g} m/s; the policy "
             f"asks up to {_turn(report['largest_commanded_turn_deg'])} deg)")
        if slow:
            how = ("keeping the curvature" if report["physics"].get("saturation") == "curvature" else "clipping the wheels")
            s += f"; {how} slowed the robots to {ratio_v:.0%} of the twin's speed"
        if arr_v.get("twin") and arr_v.get("pybullet") and arr_v["pybullet"] > arr_v["twin"] * (1 + 0.05):
            s += f", so the first arrival came {arr_v['pybullet'] / arr_v['twin']:.2g}x later"
        causes.append(s)
        slow = False
    if contact_text:
        causes.append(contact_text)
    if slow:
        contacts_fail = f.out("contacts_per_robot_minute") == FAIL or f.out("impact_speed_p95") == FAIL
        causes.append(f"the robots drove at {ratio_v:.0%} of the twin's speed"
                      + (" (pushing in contacts)" if contacts_fail else " (motor effort, slip or crowding)"))
    if f.out("stuck_time_share") == FAIL:
        causes.append(f"robots spent {fmt_pct(f.pmean('nav_stuck_time_share'))} of the navigation stuck")
    if f.out("tipped_robots") == FAIL:
        causes.append(f"{f.by['tipped_robots'].get('pybullet')} robots tipped over")
    return causes


def _decidability(f: _Facts, n_seeds: int) -> list[str]:
    """Why figures could not be decided: nobody arrived, too few seeds."""
    report, parts = f.report, []
    if all(f.by.get(c, {}).get("reason") == "nobody arrived in either world" for c in ARRIVAL_KEYS):
        sc = report["scenario"]
        need = report.get("scenario_notes", {}).get("twin_needs_steps")
        parts.append(f"Nobody arrived in either world within {report['steps']} steps ({report['steps'] * sc['dt']:g} s), "
                     "so the arrival figures cannot be decided" + (f"; the twin needs about {need} steps" if need else "")
                     + ".")
    if n_seeds < MIN_SEEDS:
        parts.append(f"With {n_seeds} seed{'s' if n_seeds != 1 else ''} there is no 95% interval (at least "
                     f"{MIN_SEEDS} are needed), so most checks are INCONCLUSIVE; run more seeds.")
    return parts


def _swarm(f: _Facts, n_seeds: int, causes: list[str]) -> list[str]:
    """The swarm figures that held, differed and stayed open; the all-clear; the scenario notes."""
    report, parts = f.report, []
    swarm = [c for c, *_ in PAIRED if c != "nav_mean_speed_m_s"]
    held = [f.by[c]["label"] for c in swarm if f.out(c) == PASS]
    failed = [f.by[c]["label"] for c in swarm if f.out(c) == FAIL]
    open_ = [f.by[c]["label"] for c in swarm if f.out(c) == INCONCLUSIVE]
    if held:
        parts.append("The swarm figures that held (the interval inside the tolerance): " + ", ".join(held) + ".")
    if failed:
        parts.append("Differing beyond the tolerance: " + ", ".join(failed) + ".")
    if open_ and n_seeds >= MIN_SEEDS:
        parts.append("Undecided (the interval straddles the tolerance, or not measurable): " + ", ".join(open_) + ".")
    if not causes and report["outcome"] == PASS:
        parts.append(f"The {f.name} executes the policy as the twin does: commands beyond the wheel limit "
                     f"{fmt_pct(f.pmean('nav_saturated_fraction'))}, speed "
                     f"{fmt_pct(f.by.get('nav_mean_speed_m_s', {}).get('statistic'))} of the twin's, contacts "
                     f"{fmt_num(f.pmean('nav_contacts_per_robot_minute'))} per robot-minute while navigating.")
    notes = report.get("scenario_notes", {})
    if notes.get("short_run"):
        parts.append("Run length: " + notes["short_run"] + ".")
    if notes.get("effective_track"):
        parts.append("Drive: " + notes["effective_track"] + ".")
    return parts


def explain(report: dict) -> str:
    """The opening paragraph of validation.md: what held, what did not, and the likely cause.

    Causes are named in the order in which one leads to the next: a robot model that does not
    turn as planned (track, wheel radius), commands beyond the wheel limit, the speed lost to
    them, contacts and stuck robots, and only then the swarm figures they move.
    """
    f = _Facts(report)
    counts = {o: sum(v["outcome"] == o for v in report["verdicts"]) for o in (PASS, FAIL, INCONCLUSIVE)}
    n_seeds = len(report["seeds"])
    parts = [f"Verdict: {report['outcome']} ({counts[PASS]} checks passed, {counts[FAIL]} failed, "
             f"{counts[INCONCLUSIVE]} inconclusive, {n_seeds} seeds)."]
    causes = _causes(f)
    if causes:
        parts.append("Dominant cause: " + causes[0] + ".")
        if len(causes) > 1:
            parts.append("Also: " + "; ".join(causes[1:]) + ".")
    return " ".join(parts + _decidability(f, n_seeds) + _swarm(f, n_seeds, causes))


# -- files -------------------------------------------------------------------------------------------
def fmt_stat(st: dict, unit: str = "") -> str:
    """A table cell of a :func:`~evaluation.validate.verdicts.seed_stat`: mean ± sd (median, range), 'n/a' when empty."""
    if st is None or st.get("mean") is None:
        return "n/a"
    u = f" {unit}" if unit else ""
    if st.get("std") is None:
        return f"{fmt_num(st['mean'], 4)}{u} (1 seed)"
    return f"{fmt_num(st['mean'], 4)} ± {fmt_num(st['std'], 2)}{u} (median {fmt_num(st['median'])}, {fmt_num(st['min'])}-{fmt_num(st['max'])})"


def _perturbation_lines(report: dict) -> list[str]:
    """One line each for non-default ``[actuation]`` and ``[faults]`` (docs/physics.md, section 17)."""
    from pssim.config import ActuationConfig, FaultConfig  # noqa: PLC0415

    out = []
    for key, default, label in (("actuation", ActuationConfig().to_dict(), "Actuation"),
                                ("faults", FaultConfig().to_dict(), "Faults")):
        got = report.get(key) or {}
        diff = {k: v for k, v in got.items() if default.get(k) != v}
        if diff:
            out.append(f"- {label} (both worlds, the same draws): " + ", ".join(f"{k} = {v}" for k, v in diff.items()) + ".")
    return out


def _turn(deg) -> str:
    return "n/a" if deg is None else f"{deg:g}"


def decider_line(report: dict) -> str:
    """The report's line on what decided: the PS policy's m, dtheta and k, or the controller."""
    pol = report["policy"]
    tail = (f"largest commanded turn {_turn(report['largest_commanded_turn_deg'])} deg per period, "
            f"the robot's largest at v: {report['max_turn_per_period_deg']:.3g} deg.")
    if "controller" in pol:
        return f"- Controller: `{pol['controller']}` (k = {pol['k']}, m = {pol['m']}); {tail}"
    return f"- Policy: m = {pol['m']}, dtheta = {pol['dtheta_deg']:g} deg, k = {pol['k']}; {tail}"


def _acted_text(safety: dict) -> str:
    parts = []
    for w, name in (("pybullet", "PyBullet"), ("kinematic", "the twin")):
        share = safety.get(f"acted_share_{w}")
        if share is not None:
            parts.append(f"{100 * share:.2f}% of robot-periods in {name}")
    text = f"; it acted in {' and '.join(parts)}" if parts else ""
    if safety.get("sensor_ms_per_step"):
        text += f"; sensors {safety['sensor_ms_per_step']:.3f} ms per control step"
    if safety.get("firmware"):
        text += (f"; firmware in the loop: the C policy and layer `{Path(safety['firmware']).name}` drove the robots, "
                 f"and the Python policy, deciding alongside, chose another action in "
                 f"{safety.get('firmware_action_mismatches')} of {safety.get('firmware_decisions')} decisions")
    return text


def markdown_report(report: dict) -> str:
    """The Markdown text of a validation report."""
    r, sc, agg = report["robot"], report["scenario"], report["aggregate"]
    lines = [f"# Validation of a shared H-matrix on `{r['name']}`: point agents vs PyBullet", "",
             f"**{report['outcome']}.** {report.get('summary', '')}", ""]
    lines += [
        f"- Robot: `{report['robot_argument']}` ({r['urdf']}): wheel radius {r['wheel_radius'] * 1000:.1f} mm, track "
        f"{r['track'] * 1000:.1f} mm, top speed {r['max_speed']:.4g} m/s, motor effort {r['max_effort']:g} N m, "
        f"footprint radius {r['footprint_radius'] * 1000:.1f} mm.",
        f"- Scenario: N = {sc['N']}, start disc R0 = {sc['R0']:g} m (min separation {sc['min_separation']:.3g} m), "
        f"target ({sc['target'][0]:g}, {sc['target'][1]:g}) m, v = {sc['v']:g} m/s, T = {sc['dt']:g} s, "
        f"{report['steps']} steps ({report['steps'] * sc['dt']:g} s; the twin needs about "
        f"{report['scenario_notes'].get('twin_needs_steps', 'n/a')}), arrival radius {sc['arrival_radius']:.3g} m.",
        decider_line(report),
        f"- Safety: {report.get('safety', {}).get('line', 'avoidance layer: off')}"
        + _acted_text(report.get("safety", {})) + ".",
        f"- Physics: {1 / report['physics']['timestep']:g} Hz, {report['physics']['solver_iterations']} solver "
        f"iterations, saturation `{report['physics']['saturation']}`.",
        f"- Seeds: {report['seeds']}; sensory noise {report['sigma_deg']:g} deg. Intervals: percentile bootstrap, "
        f"{report['bootstrap']['resamples']} resamples of the seeds (paired), seed {report['bootstrap']['seed']}; "
        f"fewer than {report['min_seeds']} seeds give INCONCLUSIVE.", *_perturbation_lines(report), "",
        "## Verdicts", "",
        "PASS: the 95% interval lies inside the tolerance; FAIL: wholly outside; INCONCLUSIVE: it straddles "
        "the tolerance, or the figure cannot be decided.", "",
    ]
    lines += [f"- {v['line']}" for v in report["verdicts"]]
    cal = report.get("calibration")
    if cal:
        lines += ["", f"## Calibration of the robot ({cal.get('verdict') or 'n/a'})", ""]
        lines += [f"- {ln}" for ln in cal.get("lines", [])]
    lines += ["", "## Side by side (mean ± sample sd over seeds, median and range)", "",
              "| metric | point agents | PyBullet |", "|---|---|---|"]
    for key, label, unit in COMPARED:
        lines.append(f"| {label} | {fmt_stat(agg['kinematic'].get(key), unit)} | {fmt_stat(agg['pybullet'].get(key), unit)} |")
    lines.append(f"| mean forward speed, navigating | {fmt_stat(agg['kinematic'].get('nav_mean_speed_m_s'), 'm/s')} | "
                 f"{fmt_stat(agg['pybullet'].get('nav_mean_speed_m_s'), 'm/s')} |")
    lines.append(f"| closest pair, 5th percentile, navigating | "
                 f"{fmt_stat(agg['kinematic'].get('nav_min_centre_distance_p5_m'), 'm')} | "
                 f"{fmt_stat(agg['pybullet'].get('nav_min_centre_distance_p5_m'), 'm')} |")
    lines += ["", "## Physics only", "",
              "| metric | PyBullet, navigation (until the first arrival) | PyBullet, whole run |", "|---|---|---|"]
    for key, label in PHYSICS_FIGURES:
        lines.append(f"| {label} | {fmt_stat(agg['pybullet'].get('nav_' + key))} | {fmt_stat(agg['pybullet'].get(key))} |")
    lines.append(f"| wall time per seed, s | | {fmt_stat(agg['pybullet'].get('wall_s'))} |")
    lines += ["", "Tolerances: " + ", ".join(f"{k} {fmt_num(v)}" for k, v in report["tolerances"].items()) + "."]
    if report["prepared_changes"]:
        lines += ["", "## Changes made to load the URDF (a prepared copy; the file itself is untouched)", ""]
        lines += [f"- {c}" for c in report["prepared_changes"]]
    lines += ["", "Contacts: a robot pair touching at the end of a period but not at the end of the previous "
              "one is one contact; per robot-minute counts both robots; impact speed is the two bodies' relative "
              "base velocity at the end of the period before. Closest robots: the smallest gap between two robots' "
              "collision footprints (convex hulls in the ground plane), every period, as 1 + gap / body diameter "
              "(centre distances are between axle midpoints). Feasibility: the share of commands whose outer wheel exceeded "
              "the wheel limit, and the simulated heading change summed along each command over the planned "
              "(saturated) one. Stuck: robot-periods in which a robot covered less than a tenth of the commanded "
              "distance over the stuck window, over all robot-periods.", ""]
    return "\n".join(lines)


def write_timeseries_csv(path: Path, means: dict, dt: float) -> None:
    """timeseries.csv: per step, each world's mean over seeds of every :data:`SERIES`."""
    n = len(means["kinematic"]["polarization"])
    write_csv(path, ([i, f"{i * dt:.6g}"] + [f"{means[wld][k][i]:.6g}" for wld in WORLDS for k in SERIES]
                     for i in range(n)),
              ["step", "time_s"] + [f"{wld}_{k}" for wld in WORLDS for k in SERIES])


def _median_or_none(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def write_timeseries_png(path: Path, series: dict, runs: dict, dt: float, name: str) -> None:
    """validation.png: both worlds' series over time (every seed and the mean), arrivals and the
    twin's steady window marked (needs matplotlib: ImportError without it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8.6), sharex=True)
    colours = {"kinematic": "tab:blue", "pybullet": "tab:red"}
    labels = {"kinematic": "point agents (twin)", "pybullet": f"PyBullet ({name})"}
    first = {w: _median_or_none([s.get("first_arrival_s") for s in runs[w]]) for w in WORLDS}
    windows = [s.get("steady_window") for s in runs["kinematic"] if s.get("steady_window")]
    steady = (float(np.median([w[0] for w in windows])) * dt, float(np.median([w[1] for w in windows])) * dt) \
        if windows else None
    for ax, key, ylabel in zip(axes, SERIES, ("polarization", "elongation ratio", "centroid distance to target (m)")):
        if steady is not None:
            ax.axvspan(*steady, color="0.85", alpha=0.6, lw=0, label="steady window (twin, median)")
        for w in WORLDS:
            arr = np.array(series[w][key])
            t = np.arange(arr.shape[1]) * dt
            for row in arr:
                ax.plot(t, row, color=colours[w], alpha=0.15, lw=0.6)
            ax.plot(t, arr.mean(axis=0), color=colours[w], lw=1.6, label=f"{labels[w]}, mean over seeds")
            if first[w] is not None:
                ax.axvline(first[w], color=colours[w], ls="--", lw=1.0,
                           label=f"first arrival, {labels[w]} (median {first[w]:.0f} s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[-1].set_xlabel("time (s)")
    handles, labs = axes[0].get_legend_handles_labels()
    fig.suptitle(f"Same policy, scenario and seeds: point agents vs PyBullet {name}")
    # the legend sits below the axes, off the data
    fig.legend(handles, labs, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def write_validation(report: dict, out: Path, series: dict, video=None) -> dict:
    """Write a judged report's files into the prepared folder ``out`` (:data:`~evaluation.validate.common.FILES`):
    timeseries.csv and validation.png from ``series`` (:func:`evaluation.validate.judge.series_of`),
    validation.md, report.html (with ``video``) and, last, validation.json. Fills and returns
    ``report["files"]`` (no "png" without matplotlib)."""
    dt, name = report["scenario"]["dt"], report["robot"]["name"]
    files = {"json": out / "validation.json", "markdown": out / "validation.md",
             "png": out / "validation.png", "csv": out / "timeseries.csv"}
    report["files"] = {k: str(v) for k, v in files.items()}
    means = {w: {k: np.mean(np.array(series[w][k]), axis=0) for k in SERIES} for w in WORLDS}
    write_timeseries_csv(files["csv"], means, dt)
    try:
        write_timeseries_png(files["png"], series, report["runs"], dt, name)
    except ImportError:  # matplotlib is optional
        log.warning("matplotlib is not installed: no validation.png")
        report["files"].pop("png")
    atomic_write_text(files["markdown"], markdown_report(report))
    from ..report import write_validation_report  # noqa: PLC0415

    report["files"]["html"] = str(write_validation_report(report, out, png=report["files"].get("png"), video=video))
    atomic_write_text(files["json"], json.dumps(report, indent=1, default=json_default) + "\n")
    return report["files"]


__all__ = ["COMPARED", "PHYSICS_FIGURES", "explain", "markdown_report", "fmt_stat", "write_timeseries_csv",
           "write_timeseries_png", "write_validation"]
