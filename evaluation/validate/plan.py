"""Plan a validation: check the arguments, size the scenario, probe and calibrate the robot.

:func:`plan_validation` does everything :func:`evaluation.validate.validate` does before the
runs, in the same order (so a bad argument fails before any file is written or any robot
calibrated), and returns a :class:`ValidationPlan`: what :func:`evaluation.validate.run.run_validation`
runs and :func:`evaluation.validate.judge.judge` reports.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.config.safety import SafetyConfig
from pssim.fileio import prepare_output_dir
from pssim.policy import Policy
from pssim.safety import SafetyGeometry, point_geometry
from robots.physics import PhysicsConfig
from robots.spec import RobotSpec, load_robot, resolve_robot
from robots.world import PyBulletWorld

from .calibration import calibrated_physics, measured_track, robot_calibration
from .common import FILES, ValidationError
from .scenario import decidable_scenario
from .verdicts import DEFAULT_TOLERANCES


@dataclasses.dataclass(frozen=True)
class ValidationSettings:
    """Everything a validation takes besides the policy and the robot (:func:`evaluation.validate.validate`'s
    arguments).

    Attributes:
        n: robots (agents).
        seeds: a count S (seeds 0..S-1) or an explicit list of seeds (at least
            :data:`~evaluation.validate.verdicts.MIN_SEEDS` for a decided verdict).
        steps: control steps per run (None: long enough, see :func:`decidable_scenario`).
        out_dir: folder for validation.json/.md/.png, timeseries.csv and report.html; None = write nothing.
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
        video: a video of the run (the demo's side-by-side) for report.html: embedded when small
            enough, else linked (:mod:`evaluation.report`).
        perception, arena: ``[perception]`` and ``[arena]`` (docs/model.md, section 16).
        actuation, faults: ``[actuation]`` and ``[faults]`` (docs/physics.md, section 17), in
            both worlds with the same draws (the twin gets the robot's track).
        allow_missing_collision: a collision mesh that cannot be found is reported on the first
            verdict line instead of failing the validation.
        safety: ``[safety]`` (docs/physics.md, section 19), the avoidance layer in both worlds. None:
            the default where robots are validated, the layer on (:data:`VALIDATE_SAFETY`), unless
            ``actuation`` or ``faults`` are set, which the twin does not combine with it (then off,
            and ``scenario_notes["safety"]`` says so). Every report names it.
        firmware: a folder ``pssim export --format c`` wrote: its header and the layer in C are
            compiled (system C compiler) and drive the PyBullet robots (percept in, wheel command
            out); the twin keeps the Python policy and layer. Needs a PS policy and the layer.
    """

    n: int = 20
    seeds: int | Sequence[int] = 10
    steps: int | None = None
    out_dir: str | Path | None = None
    v: float | None = None
    dt: float = 0.1
    R0: float | None = None
    target: tuple[float, float] | None = None
    arrival_radius: float | None = None
    min_separation: float | None = None
    physics: PhysicsConfig | None = None
    robot_overrides: dict[str, Any] | None = None
    sigma_deg: float = 0.0
    tolerances: dict[str, float] | None = None
    progress: bool = True
    workers: int = 1
    force: bool = False
    short_run: str = "refuse"
    calibrate: bool = True
    video: str | Path | None = None
    perception: PerceptionConfig | None = None
    arena: ArenaConfig | None = None
    actuation: ActuationConfig | None = None
    faults: FaultConfig | None = None
    allow_missing_collision: bool = False
    safety: SafetyConfig | None = None
    firmware: str | Path | None = None


#: the [safety] where robots are validated: the layer on, the robot's own sensors
VALIDATE_SAFETY = SafetyConfig(enabled=True)


@dataclasses.dataclass
class ValidationPlan:
    """A checked validation, ready to run: the settings resolved against the robot.

    ``robot_path`` is what the worlds load (the user's argument, or a RobotSpec's URDF);
    ``spec`` the robot as the PyBullet world reads it (the probe's); ``overrides`` the URDF
    overrides the runs use (the calibrated effective track of a skid steer included);
    ``physics`` the settings the runs use (the calibration's solver settings when it raised
    them); ``notes`` how the scenario and physics were chosen; ``out`` the prepared output
    folder (None: write nothing); ``safety`` the layer's geometry in both worlds
    (:class:`pssim.safety.SafetyGeometry`, ``enabled`` False when off) and ``firmware`` the
    compiled library's path (None: the Python controller).
    """

    policy: Policy
    settings: ValidationSettings
    robot_path: Any
    user_file: str
    spec: RobotSpec
    scenario: ScenarioConfig
    notes: dict
    physics: PhysicsConfig
    overrides: dict
    seeds: list[int]
    tolerances: dict
    perception: PerceptionConfig
    arena: ArenaConfig
    actuation: ActuationConfig
    faults: FaultConfig
    prepared_changes: list
    missing_collision: list
    missing_collision_line: str
    calibration: dict | None
    out: Path | None
    safety: SafetyGeometry | None = None
    firmware: str | None = None


def checked_tolerances(tolerances: dict[str, float] | None) -> dict[str, float]:
    """:data:`DEFAULT_TOLERANCES` with ``tolerances`` applied (None values keep the default)."""
    tol = dict(DEFAULT_TOLERANCES)
    for key, val in (tolerances or {}).items():
        if key not in tol:
            raise ValidationError(f"unknown tolerance {key!r}; known: {', '.join(tol)}")
        if val is None:
            continue
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val >= 0 and math.isfinite(val)):
            raise ValidationError(f"tolerance {key} must be a number >= 0, got {val!r}")
        tol[key] = val
    return tol


def seed_list(seeds: int | Sequence[int]) -> list[int]:
    """A seed count S as seeds 0..S-1, or a list of distinct non-negative seeds, checked."""
    out = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not out or any(s < 0 for s in out) or len(set(out)) != len(out):
        raise ValidationError("seeds must be a positive count or a list of distinct non-negative seeds")
    return out


def _robot(robot, overrides: dict) -> tuple[RobotSpec, Any, str]:
    """(spec, the path the worlds load, the user's file) of a robot argument."""
    if isinstance(robot, RobotSpec):
        return robot, robot.urdf, robot.urdf
    return load_robot(robot, **overrides), str(robot), str(resolve_robot(robot))


def _probe(scenario, robot_path, physics, overrides: dict, arena) -> tuple[RobotSpec, dict]:
    """Load the robot once, in this process (fail fast on a scenario it cannot drive): its spec
    in the world and what loading it changed or missed."""
    probe = PyBulletWorld(scenario, robot_path, physics, robot_overrides=overrides, arena=arena)
    found = {"prepared_changes": list(probe.prepared.changes),
             "missing_collision": list(probe.prepared.missing_collision),
             "missing_collision_line": probe.prepared.missing_collision_line()}
    spec = probe.spec
    probe.close()
    return spec, found


def _calibrate(robot, robot_path, overrides: dict, physics, scenario, world_spec, notes: dict,
               allow_missing: bool) -> tuple[dict | None, PhysicsConfig]:
    """Calibrate the robot (cached); a healthy skid steer is then driven, and calibrated again,
    with its measured effective track (``overrides`` gains it). Returns (calibration, physics)."""
    calib = robot_calibration(robot, overrides, physics, scenario.v, scenario.dt, allow_missing)
    physics = calibrated_physics(calib, physics, notes)
    track = measured_track(calib)
    healthy = bool(((calib or {}).get("result") or {}).get("health_ok", True))
    if calib is not None and world_spec.skid_steer and not healthy:
        notes["effective_track"] = ("skid steer: the calibrated track is not applied: "
                                    + str(calib["result"].get("diagnosis") or "a calibration health check failed"))
    if (calib is not None and world_spec.skid_steer and "effective_track" not in overrides
            and not isinstance(robot, RobotSpec) and track and healthy):
        # skid steer turns about an effective track wider than the wheels' (scrubbing): the
        # drive uses the calibrated one, and the calibration is checked again with it
        overrides["effective_track"] = track
        notes["effective_track"] = (f"skid steer: the drive uses the calibrated effective track "
                                    f"{track * 1000:.1f} mm (geometric {world_spec.track * 1000:.1f} mm)")
        calib = robot_calibration(robot_path, overrides, physics, scenario.v, scenario.dt, allow_missing)
        physics = calibrated_physics(calib, physics, notes)
    return calib, physics


def _check_counts(s: ValidationSettings) -> None:
    if s.steps is not None and not (isinstance(s.steps, int) and s.steps >= 1):
        raise ValidationError(f"steps must be a positive integer, got {s.steps!r}")
    if not (isinstance(s.workers, int) and s.workers >= 1):
        raise ValidationError(f"workers must be a positive integer, got {s.workers!r}")


def _check_swarm(policy, n) -> None:
    if not isinstance(n, int) or n < 2:
        raise ValidationError(f"n must be an integer >= 2, got {n!r}")
    k = int(getattr(policy, "k", 0) or 0)
    what = "policy" if isinstance(policy, Policy) else "controller"
    if k >= n:
        raise ValidationError(f"the {what} looks at k = {k} neighbours: n must be larger than {k}")
    if not isinstance(policy, Policy) and not callable(getattr(policy, "decide", None)):
        raise ValidationError(f"validate needs a Policy or a controller with m and decide(), got {type(policy).__name__}")


def _safety(s: ValidationSettings, actuation, faults, notes: dict) -> SafetyConfig:
    """The [safety] the runs use: ``s.safety``, or the layer on (:data:`VALIDATE_SAFETY`) unless
    [actuation] or [faults] are set (the twin does not combine them with it yet)."""
    perturbed = [name for name, cfg in (("actuation", actuation), ("faults", faults)) if cfg != type(cfg)()]
    if s.safety is None:
        if perturbed:
            notes["safety"] = (f"the avoidance layer is off: the point-agent twin does not combine it with "
                               f"[{'] and ['.join(perturbed)}] yet")
            return SafetyConfig(enabled=False)
        return VALIDATE_SAFETY
    if not isinstance(s.safety, SafetyConfig):
        raise ValidationError(f"safety must be a SafetyConfig, got {type(s.safety).__name__}")
    if s.safety.enabled and perturbed:
        raise ValidationError(f"the avoidance layer cannot run with [{'] and ['.join(perturbed)}] in the twin yet: "
                              "turn it off (--safety off, or [safety] enabled = false)")
    return s.safety


def _firmware(s: ValidationSettings, policy, geo: SafetyGeometry) -> str | None:
    """Compile ``s.firmware`` with the layer of ``geo``; the library's path (None without firmware)."""
    if s.firmware is None:
        return None
    from robots.firmware import compile_firmware

    if not isinstance(policy, Policy):
        raise ValidationError("--firmware drives the robots with an exported PS policy: it does not take --controller")
    if not geo.enabled:
        raise ValidationError("--firmware runs the policy with the avoidance layer in C: it needs the layer on")
    fw = compile_firmware(s.firmware, geo)
    if fw.m != policy.m:
        raise ValidationError(f"{s.firmware}: the firmware has m = {fw.m} actions, the policy {policy.m}: "
                              "export the policy you validate")
    return str(fw.path)


def plan_validation(policy: Policy, robot: str | Path | RobotSpec, settings: ValidationSettings) -> ValidationPlan:
    """Check ``settings``, size the scenario for the robot, probe it in PyBullet, prepare the
    output folder and calibrate the robot (in that order); raises RobotError or ValidationError."""
    s = settings
    tol = checked_tolerances(s.tolerances)
    seeds = seed_list(s.seeds)
    _check_counts(s)
    overrides = dict(s.robot_overrides or {})
    spec, robot_path, user_file = _robot(robot, overrides)
    _check_swarm(policy, s.n)
    scenario, notes = decidable_scenario(spec, s.n, v=s.v, dt=s.dt, steps=s.steps, target=s.target, R0=s.R0,
                                         arrival_radius=s.arrival_radius, min_separation=s.min_separation,
                                         short_run=s.short_run)
    physics = s.physics or PhysicsConfig()
    # perception and arena (docs/model.md, section 16): both worlds, the twin's clearance at walls
    # and obstacles the robot's footprint radius
    perception, arena = s.perception or PerceptionConfig(), s.arena or ArenaConfig()
    perception.check_scenario(scenario)
    actuation, faults = s.actuation or ActuationConfig(), s.faults or FaultConfig()
    actuation.check_scenario(scenario)
    faults.check_scenario(scenario)
    safety = _safety(s, actuation, faults, notes)
    world_spec, found = _probe(scenario, robot_path, physics, overrides, arena)
    from robots.safety import robot_geometry

    # the body edges are measured (ray casts on the robot alone) only when the layer runs
    # (the robot as the user's file says it: the probe's spec names a prepared copy, gone now)
    geo = robot_geometry(safety, spec) if safety.enabled else point_geometry(safety, spec)
    firmware = _firmware(s, policy, geo)
    out = None
    if s.out_dir is not None:
        out = prepare_output_dir(s.out_dir, s.force, ValidationError, command="validate", owned=FILES)
    calib = None
    if s.calibrate:
        calib, physics = _calibrate(robot if isinstance(robot, RobotSpec) else robot_path, robot_path, overrides,
                                    physics, scenario, world_spec, notes, s.allow_missing_collision)
    return ValidationPlan(policy=policy, settings=s, robot_path=robot_path, user_file=user_file, spec=world_spec,
                          scenario=scenario, notes=notes, physics=physics, overrides=overrides, seeds=seeds,
                          tolerances=tol, perception=perception, arena=arena, actuation=actuation, faults=faults,
                          calibration=calib, out=out, safety=geo, firmware=firmware, **found)


__all__ = ["ValidationSettings", "ValidationPlan", "VALIDATE_SAFETY", "plan_validation", "checked_tolerances", "seed_list"]
