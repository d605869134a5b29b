"""Validation of a shared H-matrix on physics: the same policy, scenario and seeds in the
point-agent twin (:class:`pssim.kinematic.KinematicWorld`) and in PyBullet
(:class:`robots.world.PyBulletWorld`), reported side by side.

Python use (stable API)::

    from evaluation.validate import validate
    report = validate(policy, "epuck", n=20, seeds=5, steps=3000, out_dir="val", workers=2)
    report["passed"], report["verdicts"]

Files written into ``out_dir`` (which must be empty or absent unless ``force=True``):
``validation.json`` (the report dict below), ``validation.md`` (tables and verdict lines),
``validation.png`` (both worlds' polarization, elongation and distance to the target over time)
and ``timeseries.csv`` (the per-step means over seeds).

The twin runs the same scenario in metres: one step = the control period T, an agent moves
v * T per step, the policy's turns are applied exactly. In PyBullet the same turns are wheel
commands, saturated at the robot's wheel limit (see :mod:`robots.drive`).

Seeds and worlds are jobs of :func:`pssim.runner.run_jobs` (spawned processes, each with its
own PyBullet client); the progress bar counts control steps. The output folder follows
:func:`pssim.fileio.prepare_output_dir` (``--force`` replaces only the files listed in
:data:`FILES`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.fileio import json_default, prepare_output_dir, write_csv
from pssim.config import ScenarioConfig
from pssim.errors import PssimError
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy, atomic_write_text, utc_now
from pssim.rollout import rollout
from pssim.runner import run_jobs
from robots.physics import PhysicsConfig
from robots.world import PyBulletWorld, robot_scenario
from robots.spec import RobotSpec, load_robot

log = logging.getLogger(__name__)

FORMAT = "pssim-validation"
VERSION = 1

#: default tolerances of the verdicts (absolute for polarization and success rate, relative otherwise)
DEFAULT_TOLERANCES = {
    "polarization": 0.05,   # |PyBullet - twin| of polarization at t=100 and in the steady window
    "elongation": 0.25,     # |PyBullet - twin| / twin of the steady-window median elongation
    "arrival": 0.20,        # relative difference of the mean first-arrival time
    "success": 0.20,        # |difference| of the success rate (share of seeds where all arrived)
    "path": 0.15,           # relative difference of the mean path length
    "tipped": 0,            # tipped robots allowed in PyBullet, in all seeds together
}

WORLDS = ("kinematic", "pybullet")
#: what validate writes into its folder (``force`` removes these and nothing else)
FILES = ("validation.json", "validation.md", "validation.png", "timeseries.csv")
_SERIES = ("polarization", "elongation", "centroid_distance")


class ValidationError(PssimError, ValueError):
    """Bad validation arguments (one-line message)."""


class _NavigationSnapshot:
    """Observer: the world's physics figures at the first arrival, i.e. over the navigation phase.

    After arrival robots crowd the target, so whole-run feasibility, turn and stuck figures
    mostly describe the jam; this snapshot keeps the navigation phase apart.
    """

    def __init__(self, arrival_radius: float):
        self.r2 = arrival_radius ** 2
        self.figures: dict | None = None

    def on_step(self, world, obs, states, actions) -> None:
        if self.figures is None:
            d = obs.positions - obs.target[None, :]
            if np.any(d[:, 0] ** 2 + d[:, 1] ** 2 <= self.r2):
                self.figures = world.physics_summary()


def _job(job: dict, progress=None) -> dict:
    """One rollout in a worker (plain data in and out; each process has its own PyBullet client).

    ``job``: kind, seed, scenario, policy, robot ({path, overrides}), physics (dicts), steps,
    sigma_deg. ``progress(1)`` after every control step.
    """
    kind, seed, steps, sigma_deg, robot = job["kind"], job["seed"], job["steps"], job["sigma_deg"], job["robot"]
    sc = ScenarioConfig.from_dict(job["scenario"])
    pol = Policy.from_dict(job["policy"], source="policy")
    t0 = time.perf_counter()
    if kind == "kinematic":
        world = KinematicWorld(sc)
    else:
        world = PyBulletWorld(sc, robot["path"], PhysicsConfig.from_dict(job["physics"]),
                              robot_overrides=robot["overrides"])
    try:
        snap = _NavigationSnapshot(sc.arrival_radius) if kind == "pybullet" else None
        res = rollout(world, pol, steps, seed, sigma_deg=sigma_deg, progress=progress,
                      observers=[snap] if snap else [])
        summary = res.summary()
        if kind == "pybullet":
            summary.update(world.physics_summary())
            nav = snap.figures if snap.figures is not None else world.physics_summary()
            summary.update({f"nav_{k}": v for k, v in nav.items()})
            summary["prepared_changes"] = list(world.prepared.changes)
    finally:
        world.close()
    summary["wall_s"] = time.perf_counter() - t0
    summary["mean_path_length_m"] = summary.get("mean_path_length")
    return {"kind": kind, "seed": seed, "summary": summary,
            "series": {k: getattr(res, k).tolist() for k in _SERIES}}


def _stat(values: list) -> dict:
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return {"mean": None, "std": None, "n": 0, "values": values}
    return {"mean": float(np.mean(vals)), "std": float(np.std(vals)), "n": len(vals), "values": values}


_COMPARED = (  # (key in summaries, label, unit)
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
_PHYSICS = (
    ("contacts_per_robot_minute", "robot-robot contacts per robot-minute"),
    ("saturated_fraction", "commands at the wheel limit (share)"),
    ("turn_achieved_over_commanded", "achieved / commanded turn"),
    ("turn_planned_over_commanded", "saturated (planned) / commanded turn"),
    ("feasible_turn_achieved_over_commanded", "achieved / commanded turn, feasible commands"),
    ("tipped_robots", "tipped robots"),
    ("stuck_robots", "robots stuck at least once"),
    ("wall_s", "wall time per seed, s"),
)


def _verdicts(agg: dict, tol: dict) -> list[dict]:
    k, p = agg["kinematic"], agg["pybullet"]
    out = []

    def add(name, key, kind):
        a, b = k.get(key, {}).get("mean"), p.get(key, {}).get("mean")
        t = tol[name]
        if a is None or b is None:
            out.append({"check": key, "twin": a, "pybullet": b, "difference": None, "tolerance": t,
                        "kind": kind, "passed": a is None and b is None,
                        "line": f"{'PASS' if a is None and b is None else 'FAIL'} {key}: twin {a}, PyBullet {b}"})
            return
        diff = abs(b - a) if kind == "absolute" else abs(b - a) / max(abs(a), 1e-12)
        ok = diff <= t
        what = "|diff|" if kind == "absolute" else "relative diff"
        out.append({"check": key, "twin": a, "pybullet": b, "difference": diff, "tolerance": t, "kind": kind,
                    "passed": bool(ok),
                    "line": f"{'PASS' if ok else 'FAIL'} {key}: twin {a:.4g}, PyBullet {b:.4g} "
                            f"({what} {diff:.3g} {'<=' if ok else '>'} {t:g})"})

    add("polarization", "polarization_aligned", "absolute")
    add("polarization", "polarization_steady_mean", "absolute")
    add("elongation", "elongation_steady", "relative")
    add("arrival", "first_arrival_s", "relative")
    add("success", "success", "absolute")
    # the path until arrival: after arriving, point agents circle the target freely while
    # robots jam there, so the whole-run path length compares two different phases
    add("path", "mean_path_to_arrival", "relative")
    tipped = sum(v for v in p.get("tipped_robots", {}).get("values", []) if v is not None)
    ok = tipped <= tol["tipped"]
    out.append({"check": "tipped_robots", "twin": 0, "pybullet": tipped, "difference": tipped,
                "tolerance": tol["tipped"], "kind": "count", "passed": bool(ok),
                "line": f"{'PASS' if ok else 'FAIL'} tipped robots: {tipped} (allowed {tol['tipped']})"})
    return out


def validate(policy: Policy, robot: str | Path | RobotSpec = "epuck", n: int = 20, seeds: int | Sequence[int] = 5,
             steps: int = 3000, out_dir: str | Path | None = None, *, v: float | None = None, dt: float = 0.1,
             R0: float | None = None, target: tuple[float, float] = (3.0, 3.0), arrival_radius: float | None = None,
             min_separation: float | None = None, physics: PhysicsConfig | None = None,
             robot_overrides: dict[str, Any] | None = None, sigma_deg: float = 0.0,
             tolerances: dict[str, float] | None = None, progress: bool = True, workers: int = 1,
             force: bool = False) -> dict:
    """Run one policy in both worlds on the same scenario and seeds; write and return the report.

    Args:
        policy: the frozen policy (:func:`pssim.policy.load_policy`).
        robot: a shipped robot's name, a path to any differential-drive URDF, or a RobotSpec.
        n: robots (agents).
        seeds: a count S (seeds 0..S-1) or an explicit list of seeds.
        steps: control steps per run.
        out_dir: folder for validation.json/.md/.png and timeseries.csv; None = write nothing.
        v, dt, R0, target, arrival_radius, min_separation: scenario overrides in metres and
            seconds (defaults: :func:`robots.world.robot_scenario`).
        physics: :class:`PhysicsConfig` (default: 240 Hz, physics.md's settings).
        robot_overrides: ``inspect_urdf`` overrides (wheel_radius, track, max_wheel_speed, ...).
        sigma_deg: sensory noise on the perceived angles, degrees (both worlds).
        tolerances: overrides of :data:`DEFAULT_TOLERANCES` (unknown keys are errors).
        progress: show a progress bar on stderr.
        workers: processes (each with its own PyBullet client); seeds and worlds run in parallel.
        force: allow a non-empty out_dir: a pssim folder's validation files are replaced; in a
            folder of yours pssim writes beside your files and refuses if one has a name it writes.

    Returns:
        The report: ``format``, ``version``, ``created``, ``robot`` (RobotSpec dict),
        ``scenario``, ``physics``, ``policy`` (k, m, dtheta, provenance), ``seeds``, ``steps``,
        ``runs`` ({world: [per-seed summary]}), ``aggregate`` ({world: {metric: {mean, std, n,
        values}}}), ``verdicts`` (list of {check, twin, pybullet, difference, tolerance, passed,
        line}), ``passed``, ``prepared_changes``, ``files`` and ``wall_s``. Times are in
        seconds, lengths in metres.

    Raises:
        RobotError, ValidationError: bad robot, scenario or arguments (one-line messages).
    """
    t_start = time.perf_counter()
    tol = dict(DEFAULT_TOLERANCES)
    for key, val in (tolerances or {}).items():
        if key not in tol:
            raise ValidationError(f"unknown tolerance {key!r}; known: {', '.join(tol)}")
        if val is None:
            continue
        if not (isinstance(val, (int, float)) and val >= 0):
            raise ValidationError(f"tolerance {key} must be >= 0, got {val!r}")
        tol[key] = val
    seed_list = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 for s in seed_list):
        raise ValidationError("seeds must be a positive count or a list of non-negative seeds")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValidationError(f"steps must be a positive integer, got {steps!r}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValidationError(f"workers must be a positive integer, got {workers!r}")
    overrides = dict(robot_overrides or {})
    if isinstance(robot, RobotSpec):
        spec, robot_path = robot, robot.urdf
    else:
        spec = load_robot(robot, **overrides)
        robot_path = str(robot)
    if not isinstance(n, int) or n < 2:
        raise ValidationError(f"n must be an integer >= 2, got {n!r}")
    if policy.k >= n:
        raise ValidationError(f"the policy looks at k = {policy.k} neighbours: n must be larger than {policy.k}")
    scenario = robot_scenario(spec, n, v=v, dt=dt, steps=steps, target=target, R0=R0,
                              arrival_radius=arrival_radius, min_separation=min_separation)
    physics = physics or PhysicsConfig()
    # fail fast, in this process, on a scenario the robot cannot drive
    probe = PyBulletWorld(scenario, robot_path, physics, robot_overrides=overrides)
    prepared_changes = list(probe.prepared.changes)
    world_spec = probe.spec
    probe.close()
    out = None
    if out_dir is not None:
        out = prepare_output_dir(out_dir, force, ValidationError, command="validate", owned=FILES)

    sc_dict = scenario.to_dict()
    ph_dict = physics.to_dict()
    pol_dict = policy.to_dict()
    rob = {"path": robot_path, "overrides": overrides}
    jobs = [{"kind": kind, "seed": s, "scenario": sc_dict, "policy": pol_dict, "robot": rob, "physics": ph_dict,
             "steps": steps, "sigma_deg": sigma_deg} for s in seed_list for kind in ("pybullet", "kinematic")]
    results: list[dict] = run_jobs(_job, jobs, workers=workers, desc=f"validate {world_spec.name}", unit="step",
                                   progress=progress, total=len(jobs) * steps, report=True)

    runs = {w: [] for w in WORLDS}
    series = {w: {k: [] for k in _SERIES} for w in WORLDS}
    for r in sorted(results, key=lambda r: (r["kind"], r["seed"])):
        s = r["summary"]
        for key in ("first_arrival", "last_arrival"):
            s[f"{key}_s"] = None if s.get(key) is None else s[key] * scenario.dt
        s["success"] = float(bool(s.get("success")))
        runs[r["kind"]].append(s)
        for k in _SERIES:
            series[r["kind"]][k].append(r["series"][k])
    agg = {w: {} for w in WORLDS}
    for w in WORLDS:
        for key, _, _ in _COMPARED:
            agg[w][key] = _stat([s.get(key) for s in runs[w]])
        agg[w]["wall_s"] = _stat([s.get("wall_s") for s in runs[w]])
    for key, _ in _PHYSICS:
        agg["pybullet"][key] = _stat([s.get(key) for s in runs["pybullet"]])
        agg["pybullet"][f"nav_{key}"] = _stat([s.get(f"nav_{key}") for s in runs["pybullet"]])
    verdicts = _verdicts(agg, tol)
    report = {
        "format": FORMAT, "version": VERSION, "created": utc_now(),
        "robot": world_spec.to_dict(), "robot_argument": robot_path,
        "scenario": sc_dict, "physics": ph_dict,
        "policy": {"k": policy.k, "m": policy.m, "dtheta_deg": policy.dtheta_deg, "theta_th_deg": policy.theta_th_deg,
                   "provenance": policy.provenance},
        "sigma_deg": sigma_deg, "seeds": seed_list, "steps": steps, "workers": workers,
        "max_turn_per_period_deg": math.degrees(world_spec.max_turn_per_period(scenario.v, scenario.dt)),
        "largest_commanded_turn_deg": (policy.m - 1) / 2 * policy.dtheta_deg,
        "tolerances": tol, "runs": runs, "aggregate": agg, "verdicts": verdicts,
        "passed": all(v["passed"] for v in verdicts), "prepared_changes": prepared_changes,
        "files": {}, "wall_s": None,
    }
    report["wall_s"] = time.perf_counter() - t_start
    if out is not None:
        files = {"json": out / "validation.json", "markdown": out / "validation.md",
                 "png": out / "validation.png", "csv": out / "timeseries.csv"}
        report["files"] = {k: str(v) for k, v in files.items()}
        means = {w: {k: np.mean(np.array(series[w][k]), axis=0) for k in _SERIES} for w in WORLDS}
        _write_csv(files["csv"], means, scenario.dt)
        try:
            _write_png(files["png"], series, scenario.dt, world_spec.name)
        except ImportError:  # matplotlib is optional
            log.warning("matplotlib is not installed: no validation.png")
            report["files"].pop("png")
        atomic_write_text(files["markdown"], markdown_report(report))
        atomic_write_text(files["json"], json.dumps(report, indent=1, default=json_default) + "\n")
    return report


def _fmt(st: dict, unit: str = "") -> str:
    if st is None or st.get("mean") is None:
        return "n/a"
    u = f" {unit}" if unit else ""
    return f"{st['mean']:.4g} ± {st['std']:.2g}{u}"


def markdown_report(report: dict) -> str:
    """The Markdown text of a validation report."""
    r, sc, agg = report["robot"], report["scenario"], report["aggregate"]
    lines = [
        f"# Validation of a shared H-matrix on `{r['name']}`: point agents vs PyBullet", "",
        f"- Robot: `{report['robot_argument']}`: wheel radius {r['wheel_radius'] * 1000:.1f} mm, track "
        f"{r['track'] * 1000:.1f} mm, top speed {r['max_speed']:.4g} m/s, motor effort {r['max_effort']:g} N m, "
        f"footprint radius {r['footprint_radius'] * 1000:.1f} mm.",
        f"- Scenario: N = {sc['N']}, start disc R0 = {sc['R0']:g} m (min separation {sc['min_separation']:.3g} m), "
        f"target {tuple(sc['target'])} m, v = {sc['v']:g} m/s, T = {sc['dt']:g} s, {report['steps']} steps "
        f"({report['steps'] * sc['dt']:g} s), arrival radius {sc['arrival_radius']:.3g} m.",
        f"- Policy: m = {report['policy']['m']}, dtheta = {report['policy']['dtheta_deg']:g} deg, k = "
        f"{report['policy']['k']}; largest commanded turn {report['largest_commanded_turn_deg']:g} deg per period, "
        f"the robot's largest at v: {report['max_turn_per_period_deg']:.3g} deg.",
        f"- Physics: {1 / report['physics']['timestep']:g} Hz, {report['physics']['solver_iterations']} solver "
        f"iterations, saturation `{report['physics']['saturation']}`.",
        f"- Seeds: {report['seeds']}; sensory noise {report['sigma_deg']:g} deg.", "",
        "## Side by side (mean ± sd over seeds)", "",
        "| metric | point agents | PyBullet |", "|---|---|---|",
    ]
    for key, label, unit in _COMPARED:
        lines.append(f"| {label} | {_fmt(agg['kinematic'].get(key), unit)} | {_fmt(agg['pybullet'].get(key), unit)} |")
    lines += ["", "## Physics only", "",
              "| metric | PyBullet, navigation (until the first arrival) | PyBullet, whole run |", "|---|---|---|"]
    for key, label in _PHYSICS:
        if key == "wall_s":
            continue
        lines.append(f"| {label} | {_fmt(agg['pybullet'].get('nav_' + key))} | {_fmt(agg['pybullet'].get(key))} |")
    lines.append(f"| wall time per seed, s | | {_fmt(agg['pybullet'].get('wall_s'))} |")
    lines += ["", "## Verdicts", ""]
    lines += [f"- {v['line']}" for v in report["verdicts"]]
    lines += ["", f"**{'PASSED' if report['passed'] else 'FAILED'}** (tolerances: "
              + ", ".join(f"{k} {v:g}" for k, v in report["tolerances"].items()) + ")"]
    if report["prepared_changes"]:
        lines += ["", "## Changes made to load the URDF (a prepared copy; the file itself is untouched)", ""]
        lines += [f"- {c}" for c in report["prepared_changes"]]
    lines += ["", "Contacts: a robot pair touching at the end of a period but not at the end of the previous "
              "one is one contact; per robot-minute counts both robots. Feasibility: the share of commands "
              "whose outer wheel exceeded the wheel limit, and the simulated heading change summed along "
              "each command over the commanded one.", ""]
    return "\n".join(lines)


def _write_csv(path: Path, means: dict, dt: float) -> None:
    n = len(means["kinematic"]["polarization"])
    write_csv(path, ([i, f"{i * dt:.6g}"] + [f"{means[wld][k][i]:.6g}" for wld in WORLDS for k in _SERIES]
                     for i in range(n)),
              ["step", "time_s"] + [f"{wld}_{k}" for wld in WORLDS for k in _SERIES])


def _write_png(path: Path, series: dict, dt: float, name: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    colours = {"kinematic": "tab:blue", "pybullet": "tab:red"}
    labels = {"kinematic": "point agents (twin)", "pybullet": f"PyBullet ({name})"}
    for ax, key, ylabel in zip(axes, _SERIES, ("polarization", "elongation ratio", "centroid distance to target (m)")):
        for w in WORLDS:
            arr = np.array(series[w][key])
            t = np.arange(arr.shape[1]) * dt
            for row in arr:
                ax.plot(t, row, color=colours[w], alpha=0.15, lw=0.6)
            ax.plot(t, arr.mean(axis=0), color=colours[w], lw=1.6, label=labels[w])
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[0].legend(loc="lower right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Same policy, scenario and seeds: point agents vs PyBullet {name}")
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


__all__ = ["validate", "markdown_report", "DEFAULT_TOLERANCES", "ValidationError"]
