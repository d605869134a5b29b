"""Validation of a shared H-matrix on physics: the same policy, scenario and seeds in the
point-agent twin (:class:`pssim.kinematic.KinematicWorld`) and in PyBullet
(:class:`robots.world.PyBulletWorld`), reported side by side, with verdicts that can say
PASS, FAIL or INCONCLUSIVE.

Python use (stable API)::

    from evaluation.validate import validate
    report = validate(policy, "epuck", n=20, seeds=10, out_dir="val", workers=2)
    report["outcome"], report["verdicts"]

Files written into ``out_dir`` (which must be empty or absent unless ``force=True``):
``validation.json`` (the report dict below), ``validation.md`` (a plain-language summary,
tables and verdict lines), ``validation.png`` (both worlds' polarization, elongation and
distance to the target over time, arrivals and the steady window marked),
``timeseries.csv`` (the per-step means over seeds) and ``report.html`` (all of it in one
self-contained page, the video embedded when one is given: :mod:`evaluation.report`).

The scenario must be decidable (:func:`decidable_scenario`): the target lies beyond the start
disc plus the arrival radius, and the run is long enough for the twin to arrive. Its defaults
scale with the robot (:func:`robots.world.robot_scenario` for R0, spacing and arrival radius;
the target distance and the run length from the speed).

Verdicts (:func:`verdicts`), each on per-seed figures paired by seed:

- twin vs PyBullet: polarization, elongation, first arrival, success, path until arrival and
  the speed ratio. The statistic (a difference of means, or a ratio of means minus 1) gets a
  seeded bootstrap 95% interval (resampling seeds, pairs kept together).
- PyBullet only, each against a threshold: robot-robot contacts per robot-minute during
  navigation, the 95th percentile of the relative speed at impact, the 5th percentile of the
  per-period minimum centre distance (in body diameters), commands beyond the wheel limit,
  achieved / planned turn, the share of robot time stuck, and tipped robots (a count).

A verdict is PASS when the whole interval lies inside the tolerance, FAIL when it lies wholly
outside, INCONCLUSIVE when it straddles the boundary, or when it cannot be decided (fewer than
:data:`MIN_SEEDS` seeds, nobody arrived in either world). The run's outcome is FAIL if any
verdict fails (or the robot's calibration fails), else INCONCLUSIVE if any is, else PASS.

The twin runs the same scenario in metres: one step = the control period T, an agent moves
v * T per step, the policy's turns are applied exactly. In PyBullet the same turns are wheel
commands, saturated at the robot's wheel limit (see :mod:`robots.drive`).

Seeds and worlds are jobs of :func:`pssim.runner.run_jobs` (spawned processes, each with its
own PyBullet client); the progress bar counts control steps. The output folder follows
:func:`pssim.fileio.prepare_output_dir` (``--force`` replaces only the files listed in
:data:`FILES`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.fileio import json_default, prepare_output_dir
from pssim.kinematic import KinematicWorld
from pssim.perception import make_perception
from pssim.policy import Policy, atomic_write_text, utc_now
from pssim.rollout import rollout
from pssim.runner import run_jobs
from robots.monitors import DistanceMonitor, SpeedMonitor, summarize
from robots.physics import PhysicsConfig
from robots.spec import RobotSpec, load_robot, resolve_robot
from robots.world import PyBulletWorld

from .common import _SERIES, FAIL, INCONCLUSIVE, PASS, WORLDS, ValidationError, _num, _pct  # noqa: F401
from .scenario import SHORT_RUN, DEFAULT_LENGTH_FACTOR, TARGET_SECONDS, TRAVEL_MARGIN, decidable_scenario  # noqa: F401
from .verdicts import (BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, DEFAULT_TOLERANCES, MIN_SEEDS, bootstrap_interval,  # noqa: F401
                       decide, overall, verdicts)
from .verdicts import _stat, _verdict
from .writing import _COMPARED, _PHYSICS, explain, markdown_report  # noqa: F401
from .writing import _write_csv, _write_png  # noqa: F401


log = logging.getLogger(__name__)

FORMAT = "pssim-validation"
VERSION = 2

#: default tolerances of the verdicts
#: what validate writes into its folder (``force`` removes these and nothing else)
FILES = ("validation.json", "validation.md", "validation.png", "timeseries.csv", "report.html")



# -- one rollout -----------------------------------------------------------------------------------
class _NavigationSnapshot:
    """Observer: the figures of ``monitors`` at the first arrival, i.e. over the navigation phase.

    After arrival robots crowd the target, so whole-run feasibility, turn, contact and stuck
    figures mostly describe the jam; this snapshot keeps the navigation phase apart.
    """

    def __init__(self, arrival_radius: float, monitors: Callable[[Any], Sequence]):
        self.r2 = arrival_radius ** 2
        self.monitors = monitors
        self.figures: dict | None = None

    def on_reset(self, world, obs) -> None:
        self.figures = None

    def on_step(self, world, obs, states, actions) -> None:
        if self.figures is None:
            d = obs.positions - obs.target[None, :]
            if np.any(d[:, 0] ** 2 + d[:, 1] ** 2 <= self.r2):
                self.figures = summarize(self.monitors(world), world.t)


def _job(job: dict, progress=None) -> dict:
    """One rollout in a worker (plain data in and out; each process has its own PyBullet client).

    ``job``: kind, seed, scenario, policy, robot ({path, overrides}), physics (dicts), steps,
    sigma_deg. ``progress(1)`` after every control step.
    """
    kind, seed, steps, sigma_deg, robot = job["kind"], job["seed"], job["steps"], job["sigma_deg"], job["robot"]
    sc = ScenarioConfig.from_dict(job["scenario"])
    pol = Policy.from_dict(job["policy"], source="policy")
    arena = ArenaConfig.from_dict(job.get("arena", {}))
    perception = make_perception(PerceptionConfig.from_dict(job.get("perception", {})), pol.k)
    # actuation and faults (docs/physics.md, section 17): the same draws in both worlds; the twin
    # turns its gain noise and radius bias into turn and speed errors with the robot's track
    actuation = ActuationConfig.from_dict(job.get("actuation", {}))
    faults = FaultConfig.from_dict(job.get("faults", {}))
    t0 = time.perf_counter()
    observers: list = []
    if kind == "kinematic":
        world = KinematicWorld(sc, perception=perception, arena=arena, actuation=actuation, faults=faults,
                               track_m=job.get("track_m"))
        twin_monitors = [DistanceMonitor(), SpeedMonitor()]
        observers += twin_monitors
        snap = _NavigationSnapshot(sc.arrival_radius, lambda w: twin_monitors)
    else:
        world = PyBulletWorld(sc, robot["path"], PhysicsConfig.from_dict(job["physics"]),
                              robot_overrides=robot["overrides"], perception=perception, arena=arena,
                              actuation=actuation, faults=faults)
        snap = _NavigationSnapshot(sc.arrival_radius, lambda w: w.monitors)
    observers.append(snap)
    try:
        res = rollout(world, pol, steps, seed, sigma_deg=sigma_deg, progress=progress, observers=observers)
        summary = res.summary()
        if kind == "pybullet":
            summary.update(world.physics_summary())
            whole = world.physics_summary()
            summary["prepared_changes"] = list(world.prepared.changes)
        else:
            whole = summarize(twin_monitors, world.t)
            summary.update(whole)
        nav = snap.figures if snap.figures is not None else whole
        summary.update({f"nav_{k}": val for k, val in nav.items()})
    finally:
        world.close()
    summary["wall_s"] = time.perf_counter() - t0
    flt = getattr(world, "faults", None)
    # per-robot arrival steps (-1: never) and the robots that stopped: the stress suite's
    # success among healthy robots (evaluation.stress)
    return {"kind": kind, "seed": seed, "summary": summary,
            "series": {k: getattr(res, k).tolist() for k in _SERIES},
            "arrival_step": res.arrival_step.tolist(),
            "stopped": [] if flt is None else [int(i) for i in flt.stopped]}


def _calibration(robot_path, overrides: dict, physics: PhysicsConfig, v: float, dt: float,
                 allow_missing_collision: bool = False) -> dict | None:
    """The robot's calibration (cached by robots.calibrate), as {verdict, lines, result}; None when
    this tree has no robots.calibrate."""
    try:
        from robots.calibrate import calibrate  # noqa: PLC0415
    except ImportError:
        return None
    robot = load_robot(robot_path, **overrides) if overrides else robot_path
    res = calibrate(robot, physics=physics, v=v, dt=dt, cache=True, allow_missing_collision=allow_missing_collision)
    d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
    verdict = str(d.get("verdict", getattr(res, "verdict", "")) or "").upper()
    lines = getattr(res, "lines", None)
    lines = lines() if callable(lines) else lines
    if not lines:
        lines = [x.get("line") if isinstance(x, dict) else str(x) for x in d.get("verdicts", d.get("lines", []))]
    return {"verdict": verdict, "lines": [str(x) for x in lines if x], "result": d}


def _calibrated_physics(calib: dict | None, physics: PhysicsConfig, notes: dict) -> PhysicsConfig:
    """The physics the runs use: the calibration's solver settings when it raised them."""
    solver = ((calib or {}).get("result") or {}).get("solver") or {}
    chosen = solver.get("chosen") or {}
    if not solver.get("raised") or not chosen:
        return physics
    new = dataclasses.replace(physics, solver_iterations=int(chosen["solver_iterations"]),
                              solver_residual_threshold=float(chosen["solver_residual_threshold"]))
    if new != physics:
        notes["solver"] = (f"the runs use the solver settings calibration chose: {solver.get('line') or chosen}")
    return new


def _measured_track(calib: dict | None) -> float | None:
    """The track a calibration measured (the effective one for skid steer), metres, or None."""
    res = (calib or {}).get("result") or {}
    for key in ("effective_track_m", "track_m"):
        val = res.get(key)
        if isinstance(val, dict) and isinstance(val.get("measured"), (int, float)) and val["measured"] > 0:
            return float(val["measured"])
    return None


# -- validate --------------------------------------------------------------------------------------
def validate(policy: Policy, robot: str | Path | RobotSpec = "epuck", n: int = 20, seeds: int | Sequence[int] = 10,
             steps: int | None = None, out_dir: str | Path | None = None, *, v: float | None = None,
             dt: float = 0.1, R0: float | None = None, target: tuple[float, float] | None = None,
             arrival_radius: float | None = None, min_separation: float | None = None,
             physics: PhysicsConfig | None = None, robot_overrides: dict[str, Any] | None = None,
             sigma_deg: float = 0.0, tolerances: dict[str, float] | None = None, progress: bool = True,
             workers: int = 1, force: bool = False, short_run: str = "refuse", calibrate: bool = True,
             video: str | Path | None = None, perception: PerceptionConfig | None = None,
             arena: ArenaConfig | None = None, actuation: ActuationConfig | None = None,
             faults: FaultConfig | None = None, allow_missing_collision: bool = False) -> dict:
    """Run one policy in both worlds on the same scenario and seeds; write and return the report.

    Args:
        policy: the frozen policy (:func:`pssim.policy.load_policy`).
        robot: a shipped robot's name, a path to any differential-drive URDF, or a RobotSpec.
        n: robots (agents).
        seeds: a count S (seeds 0..S-1) or an explicit list of seeds (at least :data:`MIN_SEEDS`
            for a decided verdict).
        steps: control steps per run (None: long enough, see :func:`decidable_scenario`).
        out_dir: folder for validation.json/.md/.png and timeseries.csv; None = write nothing.
        v, dt, R0, target, arrival_radius, min_separation: scenario overrides in metres and
            seconds (defaults: :func:`decidable_scenario`).
        physics: :class:`PhysicsConfig` (default: 240 Hz, physics.md's settings).
        robot_overrides: ``inspect_urdf`` overrides (wheel_radius, track, max_wheel_speed, ...).
        sigma_deg: sensory noise on the perceived angles, degrees (both worlds).
        tolerances: overrides of :data:`DEFAULT_TOLERANCES` (unknown keys are errors).
        progress: show a progress bar on stderr.
        workers: processes (each with its own PyBullet client); seeds and worlds run in parallel.
        force: allow a non-empty out_dir: a pssim folder's validation files are replaced; in a
            folder of yours pssim writes beside your files and refuses if one has a name it writes.
        short_run: what to do with ``steps`` too few for the twin to arrive: "refuse", "extend", "warn".
        calibrate: run :func:`robots.calibrate.calibrate` first (cached) when this tree has it;
            a calibration FAIL makes the validation FAIL. When calibration had to raise the
            solver settings to keep the drift within its tolerance (``robots.calibrate``'s
            ``solver``), the runs use what it chose (``scenario_notes["solver"]`` says so).
        allow_missing_collision: a collision mesh that cannot be found is reported on the first
            verdict line instead of failing the validation.
        video: a video of the run (the demo's side-by-side) for report.html: embedded when small
            enough, else linked (:mod:`evaluation.report`).
        perception, arena: ``[perception]`` and ``[arena]`` (docs/model.md, section 16).
        actuation, faults: ``[actuation]`` and ``[faults]`` (docs/physics.md, section 17), in
            both worlds with the same draws (the twin gets the robot's track).

    Returns:
        The report: ``format``, ``version``, ``created``, ``robot`` (RobotSpec dict, ``urdf`` =
        the user's file), ``scenario``, ``scenario_notes``, ``physics``, ``policy``, ``seeds``,
        ``steps``, ``runs`` ({world: [per-seed summary]}), ``aggregate`` ({world: {metric:
        {mean, std (ddof=1), median, min, max, n, values}}}), ``verdicts`` (list of {check,
        label, outcome, passed, twin, pybullet, statistic, interval, tolerance, kind, reason,
        line}), ``outcome`` (PASS/FAIL/INCONCLUSIVE), ``passed`` (outcome == PASS),
        ``summary`` (the plain-language paragraph), ``calibration``, ``prepared_changes``,
        ``files`` and ``wall_s``. Times are in seconds, lengths in metres.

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
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val >= 0 and math.isfinite(val)):
            raise ValidationError(f"tolerance {key} must be a number >= 0, got {val!r}")
        tol[key] = val
    seed_list = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 for s in seed_list) or len(set(seed_list)) != len(seed_list):
        raise ValidationError("seeds must be a positive count or a list of distinct non-negative seeds")
    if steps is not None and not (isinstance(steps, int) and steps >= 1):
        raise ValidationError(f"steps must be a positive integer, got {steps!r}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValidationError(f"workers must be a positive integer, got {workers!r}")
    overrides = dict(robot_overrides or {})
    if isinstance(robot, RobotSpec):
        spec, robot_path, user_file = robot, robot.urdf, robot.urdf
    else:
        spec = load_robot(robot, **overrides)
        robot_path = str(robot)
        user_file = str(resolve_robot(robot))
    if not isinstance(n, int) or n < 2:
        raise ValidationError(f"n must be an integer >= 2, got {n!r}")
    if policy.k >= n:
        raise ValidationError(f"the policy looks at k = {policy.k} neighbours: n must be larger than {policy.k}")
    scenario, notes = decidable_scenario(spec, n, v=v, dt=dt, steps=steps, target=target, R0=R0,
                                         arrival_radius=arrival_radius, min_separation=min_separation,
                                         short_run=short_run)
    steps = scenario.steps
    physics = physics or PhysicsConfig()
    # fail fast, in this process, on a scenario the robot cannot drive
    # perception and arena (docs/model.md, section 16): both worlds, the twin's clearance at walls
    # and obstacles the robot's footprint radius
    perception, arena = perception or PerceptionConfig(), arena or ArenaConfig()
    perception.check_scenario(scenario)
    actuation, faults = actuation or ActuationConfig(), faults or FaultConfig()
    actuation.check_scenario(scenario)
    faults.check_scenario(scenario)
    probe = PyBulletWorld(scenario, robot_path, physics, robot_overrides=overrides, arena=arena)
    prepared_changes = list(probe.prepared.changes)
    missing_collision = list(probe.prepared.missing_collision)
    missing_collision_line = probe.prepared.missing_collision_line()
    world_spec = probe.spec
    probe.close()
    out = None
    if out_dir is not None:
        out = prepare_output_dir(out_dir, force, ValidationError, command="validate", owned=FILES)
    calib = _calibration(robot_path if not isinstance(robot, RobotSpec) else robot, overrides, physics,
                         scenario.v, scenario.dt, allow_missing_collision) if calibrate else None
    physics = _calibrated_physics(calib, physics, notes)
    measured_track = _measured_track(calib)
    healthy = bool(((calib or {}).get("result") or {}).get("health_ok", True))
    if calib is not None and world_spec.skid_steer and not healthy:
        notes["effective_track"] = ("skid steer: the calibrated track is not applied: "
                                    + str(calib["result"].get("diagnosis") or "a calibration health check failed"))
    if (calib is not None and world_spec.skid_steer and "effective_track" not in overrides
            and not isinstance(robot, RobotSpec) and measured_track and healthy):
        # skid steer turns about an effective track wider than the wheels' (scrubbing): the
        # drive uses the calibrated one, and the calibration is checked again with it
        overrides["effective_track"] = measured_track
        notes["effective_track"] = (f"skid steer: the drive uses the calibrated effective track "
                                    f"{measured_track * 1000:.1f} mm (geometric {world_spec.track * 1000:.1f} mm)")
        calib = _calibration(robot_path, overrides, physics, scenario.v, scenario.dt, allow_missing_collision)
        physics = _calibrated_physics(calib, physics, notes)

    sc_dict = scenario.to_dict()
    ph_dict = physics.to_dict()
    pol_dict = policy.to_dict()
    rob = {"path": robot_path, "overrides": overrides}
    twin_arena = dataclasses.replace(arena, agent_radius_m=max(arena.agent_radius_m, world_spec.footprint_radius))
    jobs = [{"kind": kind, "seed": s, "scenario": sc_dict, "policy": pol_dict, "robot": rob, "physics": ph_dict,
             "steps": steps, "sigma_deg": sigma_deg, "perception": perception.to_dict(),
             "arena": (arena if kind == "pybullet" else twin_arena).to_dict(),
             "actuation": actuation.to_dict(), "faults": faults.to_dict(), "track_m": world_spec.effective_track_m}
            for s in seed_list for kind in ("pybullet", "kinematic")]
    results: list[dict] = run_jobs(_job, jobs, workers=workers, desc=f"validate {world_spec.name}", unit="step",
                                   progress=progress, total=len(jobs) * steps, report=True)

    runs: dict[str, list] = {w: [] for w in WORLDS}
    series = {w: {k: [] for k in _SERIES} for w in WORLDS}
    for r in sorted(results, key=lambda r: (r["kind"], r["seed"])):
        s = r["summary"]
        for key in ("first_arrival", "last_arrival"):
            s[f"{key}_s"] = None if s.get(key) is None else s[key] * scenario.dt
        s["success"] = float(bool(s.get("success")))
        s["mean_path_length_m"] = s.get("mean_path_length")
        runs[r["kind"]].append(s)
        for k in _SERIES:
            series[r["kind"]][k].append(r["series"][k])
    agg: dict[str, dict] = {w: {} for w in WORLDS}
    for w in WORLDS:
        for key, _, _ in _COMPARED:
            agg[w][key] = _stat([s.get(key) for s in runs[w]])
        for key in ("wall_s", "nav_mean_speed_m_s", "nav_min_centre_distance_p5_m", "min_centre_distance_min_m"):
            agg[w][key] = _stat([s.get(key) for s in runs[w]])
    for key, _ in _PHYSICS:
        agg["pybullet"][key] = _stat([s.get(key) for s in runs["pybullet"]])
        agg["pybullet"][f"nav_{key}"] = _stat([s.get(f"nav_{key}") for s in runs["pybullet"]])
    diameter = 2 * world_spec.footprint_radius
    vlist = verdicts(runs, tol, v=scenario.v, diameter=diameter)
    if calib is not None:
        cv = calib["verdict"]
        outcome = FAIL if cv == FAIL else PASS
        bad = [ln for ln in calib["lines"] if ln.split(" ", 1)[0] in (FAIL, "WARN")]
        tail = f"{cv or 'n/a'}" + (f"; {'; '.join(bad)}" if bad else f" ({len(calib['lines'])} checks, see the report)")
        vlist.insert(0, _verdict("calibration", "robot calibration", outcome, tail, tolerance=None, kind="calibration",
                                 reason=None if outcome == PASS else "; ".join(
                                     ln for ln in calib["lines"] if ln.startswith(FAIL))))
    if missing_collision:
        line = missing_collision_line
        if allow_missing_collision:
            vlist.insert(0, _verdict("collision_geometry", "collision geometry", PASS,
                                     f"ALLOWED by --allow-missing-collision: {line}", tolerance=None,
                                     kind="robot file"))
        else:
            vlist.insert(0, _verdict("collision_geometry", "collision geometry", FAIL,
                                     f"{line}; fix the path or pass --allow-missing-collision", tolerance=None,
                                     kind="robot file", reason=line))
    user_robot = dict(world_spec.to_dict())
    user_robot["urdf"] = user_file
    report = {
        "format": FORMAT, "version": VERSION, "created": utc_now(),
        "robot": user_robot, "robot_argument": robot_path if not isinstance(robot, RobotSpec) else user_file,
        "scenario": sc_dict, "scenario_notes": notes, "physics": ph_dict,
        "policy": {"k": policy.k, "m": policy.m, "dtheta_deg": policy.dtheta_deg, "theta_th_deg": policy.theta_th_deg,
                   "provenance": policy.provenance},
        "perception": perception.to_dict(), "arena": arena.to_dict(),
        "actuation": actuation.to_dict(), "faults": faults.to_dict(),
        "sigma_deg": sigma_deg, "seeds": seed_list, "steps": steps, "workers": workers,
        "max_turn_per_period_deg": math.degrees(world_spec.max_turn_per_period(scenario.v, scenario.dt)),
        "largest_commanded_turn_deg": (policy.m - 1) / 2 * policy.dtheta_deg,
        "diameter_m": diameter,
        "tolerances": tol, "min_seeds": MIN_SEEDS,
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "level": 0.95},
        "runs": runs, "aggregate": agg, "verdicts": vlist, "calibration": calib,
        "outcome": overall(vlist), "prepared_changes": prepared_changes,
        "files": {}, "wall_s": None,
    }
    report["passed"] = report["outcome"] == PASS
    report["summary"] = explain(report)
    report["wall_s"] = time.perf_counter() - t_start
    if out is not None:
        files = {"json": out / "validation.json", "markdown": out / "validation.md",
                 "png": out / "validation.png", "csv": out / "timeseries.csv"}
        report["files"] = {k: str(v) for k, v in files.items()}
        means = {w: {k: np.mean(np.array(series[w][k]), axis=0) for k in _SERIES} for w in WORLDS}
        _write_csv(files["csv"], means, scenario.dt)
        try:
            _write_png(files["png"], series, runs, scenario.dt, world_spec.name)
        except ImportError:  # matplotlib is optional
            log.warning("matplotlib is not installed: no validation.png")
            report["files"].pop("png")
        atomic_write_text(files["markdown"], markdown_report(report))
        from ..report import write_validation_report  # noqa: PLC0415

        report["files"]["html"] = str(write_validation_report(report, out, png=report["files"].get("png"),
                                                              video=video))
        atomic_write_text(files["json"], json.dumps(report, indent=1, default=json_default) + "\n")
    return report


__all__ = ["validate", "verdicts", "decidable_scenario", "bootstrap_interval", "decide", "overall", "explain",
           "markdown_report", "DEFAULT_TOLERANCES", "MIN_SEEDS", "ValidationError", "PASS", "FAIL", "INCONCLUSIVE"]
