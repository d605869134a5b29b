"""Calibration: drive one robot alone in PyBullet and measure what the physics makes of its file.

``calibrate(robot)`` runs the robot through the same loading and physics path as a validation
(:class:`~robots.world.PyBulletWorld` with a :func:`~robots.world.robot_scenario`, the
world's own drive conversion and motor commands) at the scenario speed, in segments:

- **straight**: 30 s with no turn command;
- **spins** in place, left and right (wheel rims at the scenario speed, v = 0);
- **arcs** left and right at 25%, 50% and 100% of the largest feasible turn per control
  period (:meth:`RobotSpec.max_turn_per_period`).

Each segment starts with a settling time that is not measured (the transient of the new
command). Per segment the wheel joints' rotation (``getJointStates``: the angle each wheel
really turned, so slip shows), the heading change and the path of the axle midpoint (the
wheel link frames, which lie on the wheel axis) are recorded. From them:

- **effective wheel radii** (left, right): least squares of distance travelled against wheel
  rotation, ``ds = (r_l phi_l + r_r phi_r) / 2``, over all segments (on a skid-steer robot
  only the straight run, where the wheels do not scrub, so both sides get its one figure);
- **effective track**: least squares of ``dtheta = (r_r phi_r - r_l phi_l) / b`` over the
  spins and arcs (for skid steer this is the track that reproduces its turns: pass it as the
  drive's effective track override);
- **straight-line drift**: yaw drift (deg/min) and lateral drift (m over the run, from the
  start heading's line);
- **speed ratio**: achieved / commanded forward speed on the straight run;
- **turn gain**: achieved / planned heading change (the drive's planned turn) on each arc;
- **largest feasible turn per control period**: file (from the spec) and measured (the heading
  change per period achieved on the 100% arc).

Tolerances (:data:`DEFAULT_TOLERANCES`) turn these into PASS / WARN / FAIL lines; the worst
line is the verdict. Measurements are cached as JSON per (URDF content hash, spec, physics,
speed, period, segment durations) in ``$PSSIM_CACHE_DIR/calibrate`` (default
``~/.cache/pssim/calibrate``); verdicts are recomputed from the tolerances on every call.

The scenario has two robots (a ``ScenarioConfig`` needs N >= 2) placed at least 40 m apart,
so each drives alone; they get the same commands (from different start headings) and the
figures are their means, except the drifts, which are the worse robot's (the two are also a
repeatability check: ``measured["spread"]``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .calibration_drive import ARC_FRACTIONS, HEADINGS, measure_segments
from .calibration_figures import file_figures, plain
from .calibration_health import diagnosis, health_checks
from .calibration_judge import check, compare_checks, judge, skipped_checks
from .errors import RobotError
from .physics import PHYSICS_VERSION, PhysicsConfig
from .spec import RobotSpec, load_robot, resolve_robot

log = logging.getLogger(__name__)

__all__ = ["CalibrationResult", "DEFAULT_TOLERANCES", "DEFAULT_DURATIONS", "calibrate", "cache_dir"]

#: bump when the measurement changes, so that old cache entries are not reused
#: (2: eight robots at evenly spaced headings, health data per segment; issue 23;
#: 3: the health checks' contact forces as finally measured, so no entry of an earlier draft is reused)
CALIBRATION_VERSION = 3

#: the solver settings calibration climbs (iterations, residual threshold) when the drift at the
#: given ones fails: Bullet stops early at its residual threshold, so the last rung runs every
#: iteration (docs/physics.md, section 9)
SOLVER_LADDER = ((30, 1e-7), (50, 1e-7), (100, 1e-7), (100, 0.0))

#: relative (``*_rel``) or absolute tolerances: within ``pass`` PASS, within ``warn`` WARN, else FAIL
DEFAULT_TOLERANCES: dict[str, float] = {
    "radius_pass_rel": 0.02, "radius_warn_rel": 0.05,
    "track_pass_rel": 0.02, "track_warn_rel": 0.05,
    "drift_pass_deg_per_min": 0.5, "drift_warn_deg_per_min": 2.0,
    "lateral_pass_rel": 0.01, "lateral_warn_rel": 0.03,  # lateral drift / distance driven
    "speed_pass_rel": 0.02, "speed_warn_rel": 0.05,
    "turn_pass_rel": 0.02, "turn_warn_rel": 0.05,
    # --compare-iterations: WARN when doubling the solver iterations moves a figure more than this
    "compare_rel": 0.01, "compare_drift_deg_per_min": 0.25,
    # health checks: each wheel carries at least this share of an equal split of the weight (FAIL
    # below), the wheels together at least this share of it (WARN below)
    "wheel_load_fail_share": 0.1, "wheel_load_warn_total": 0.5,
    # the wheels turn through their commanded angle within this (relative) on every segment
    "follow_pass_rel": 0.05, "follow_warn_rel": 0.2,
    # the robot covers at least this share of the commanded distance / spin (FAIL below)
    "moving_min_ratio": 0.5,
    # tilt of the body z axis: WARN above this (FAIL above physics.tip_angle_deg)
    "tilt_warn_deg": 10.0,
    # the robots' measured tracks (or radii) differ by more than this (relative): WARN
    "spread_warn_rel": 0.05,
}

#: the checks that say whether the derived figures mean anything at all
HEALTH_CHECKS = ("collision_geometry", "wheels_on_ground", "upright", "wheels_follow_commands", "moving")

#: seconds: settling before each segment (not measured), straight run, each spin, each arc
DEFAULT_DURATIONS: dict[str, float] = {"settle_s": 1.0, "straight_s": 30.0, "spin_s": 5.0, "arc_s": 8.0}


def cache_dir() -> Path:
    """The calibration cache folder: ``$PSSIM_CACHE_DIR/calibrate`` or ``~/.cache/pssim/calibrate``."""
    root = os.environ.get("PSSIM_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "pssim") / "calibrate"


@dataclass
class CalibrationResult:
    """What :func:`calibrate` measured, next to what the file says, and the verdict.

    Attributes:
        robot: the robot's name.
        urdf: the path of the user's URDF file.
        settings: v (m/s), dt (s), physics (a dict), durations (s), skid_steer.
        file: the spec's figures (radius, per-side radii, track, effective track when set,
            largest turn per period).
        measured: the measured figures (see :func:`calibrate`) and the raw segments.
        tolerances: the tolerances the lines were judged with.
        checks: one dict per line: check, status (PASS/WARN/FAIL), file, measured, error,
            tolerance, line.
        verdict: the worst status.
        cached: the measurements came from the cache.
        cache_key: the cache entry's key (sha256 hex).
        compare: with ``compare_iterations``: the run at doubled solver iterations (its
            iterations and measured figures); the comparison lines are in ``checks``.
        solver: the solver settings the figures were measured with: ``chosen``
            (solver_iterations, solver_residual_threshold), ``raised`` (calibration climbed
            :data:`SOLVER_LADDER` because the drift failed at the given ones), ``tried`` (each
            rung's drift, radius and track) and ``line``. ``pssim validate`` runs with ``chosen``.
        contacts: per wheel, caster and link with file ``<contact>`` values, each contact
            parameter's value in the engine and its source (file / setting / default).
        health_ok: no health check failed (:data:`HEALTH_CHECKS`); when False the derived
            figures are SKIP lines and not printed as measurements.
        missing_collision: the collision meshes that were not found (:mod:`robots.prepare`).
        diagnosis: one plain sentence on what went wrong or, for skid steer, what the measured
            track is ("" when there is nothing to say).
    """

    robot: str
    urdf: str
    settings: dict[str, Any]
    file: dict[str, Any]
    measured: dict[str, Any]
    tolerances: dict[str, float]
    checks: list[dict[str, Any]]
    verdict: str
    cached: bool = False
    cache_key: str = ""
    compare: dict[str, Any] | None = None
    solver: dict[str, Any] = field(default_factory=dict)
    contacts: list[dict[str, Any]] = field(default_factory=list)
    health_ok: bool = True
    missing_collision: list[dict[str, Any]] = field(default_factory=list)
    diagnosis: str = ""

    @property
    def lines(self) -> list[str]:
        return [c["line"] for c in self.checks]

    @property
    def effective_track(self) -> float:
        """The measured track (m): for skid steer, the override that makes the drive's turns match."""
        return float(self.measured["track_m"])

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: ``radius_m`` and ``track_m`` as ``{"file", "measured"}``, ``turn_gain``,
        ``drift_deg_per_min``, ``speed_ratio``, ``verdict``, ``lines`` and the rest."""
        f, m = self.file, self.measured
        out = {
            "robot": self.robot, "urdf": self.urdf, "verdict": self.verdict, "lines": self.lines,
            "radius_m": {"file": f["radius_m"], "measured": m["radius_m"]},
            "radius_left_m": {"file": f["radius_left_m"], "measured": m["radius_left_m"]},
            "radius_right_m": {"file": f["radius_right_m"], "measured": m["radius_right_m"]},
            "track_m": {"file": f["track_m"], "measured": m["track_m"]},
            "effective_track_m": {"file": f["effective_track_m"], "measured": m["track_m"]},
            "geometric_track_m": f["geometric_track_m"],
            "max_turn_per_period_deg": {"file": f["max_turn_per_period_deg"],
                                        "measured": m["max_turn_per_period_deg"]},
            "turn_gain": m["turn_gain"], "turn_gain_by_segment": m["turn_gain_by_segment"],
            "drift_deg_per_min": m["drift_deg_per_min"], "lateral_drift_m": m["lateral_drift_m"],
            "speed_ratio": m["speed_ratio"], "radius_straight_m": m["radius_straight_m"],
            "spread": m["spread"], "segments": m["segments"],
            "checks": self.checks, "tolerances": self.tolerances, "settings": self.settings,
            "cached": self.cached, "cache_key": self.cache_key, "compare": self.compare,
            "solver": self.solver, "contacts": self.contacts, "health_ok": self.health_ok,
            "missing_collision": self.missing_collision, "diagnosis": self.diagnosis,
            "health": m.get("health"),
        }
        return plain(out)


# ---------------------------------------------------------------------------------------------
def calibrate(robot: str | Path | RobotSpec, physics: PhysicsConfig | None = None, v: float | None = None,
              dt: float = 0.1, tolerances: dict[str, float] | None = None, cache: bool = True, *,
              robot_overrides: dict[str, Any] | None = None, compare_iterations: bool = False,
              cache_path: str | Path | None = None, durations: dict[str, float] | None = None,
              auto_solver: bool = True, allow_missing_collision: bool = False) -> CalibrationResult:
    """Drive one robot alone in PyBullet and measure its effective geometry and drive fidelity.

    Args:
        robot: a shipped robot's name, a path to a differential-drive URDF, or a
            :class:`RobotSpec` (its overrides are used: a deliberately wrong ``track`` shows
            up as a FAIL).
        physics: :class:`PhysicsConfig` (default: the defaults, as in a validation).
        v: forward speed, m/s (default: :func:`robot_scenario`'s, min(0.1, 0.78 x top speed)).
        dt: control period, s (a whole number of physics steps).
        tolerances: keys of :data:`DEFAULT_TOLERANCES` to change (unknown keys are an error).
        cache: reuse / store the measurements in the cache folder (False: always measure,
            store nothing).
        robot_overrides: ``inspect_urdf`` overrides when ``robot`` is a name or path.
        compare_iterations: also measure at twice ``physics.solver_iterations`` and add a
            WARN line for each of radius, track and drift that moves by more than
            ``compare_rel`` (relative) or ``compare_drift_deg_per_min``.
        cache_path: the cache folder (default :func:`cache_dir`).
        durations: keys of :data:`DEFAULT_DURATIONS` to change (seconds).
        auto_solver: when the drift fails at ``physics``' solver settings, climb
            :data:`SOLVER_LADDER` until it passes and the figures stop moving (the result's
            ``solver`` and ``settings["physics"]`` say what was used); False: measure only at
            the given settings.
        allow_missing_collision: a collision mesh that cannot be found is a WARN (first line)
            instead of a FAIL.

    Returns:
        :class:`CalibrationResult` (``to_dict()`` for JSON).

    Raises:
        RobotError: unknown robot, unusable URDF, bad settings, or a speed the robot cannot drive.
    """
    physics, tol, dur = _checked_settings(physics, tolerances, durations, dt)
    spec, source = _spec_of(robot, robot_overrides)
    v = _checked_speed(spec, v, dt)
    file_fig = file_figures(spec, v, dt)
    folder = Path(cache_path) if cache_path is not None else cache_dir()

    missing = _missing_collision(source)
    measured, cached, key, physics, solver = _measure_climbing(spec, source, physics, float(v), float(dt), dur,
                                                               cache, folder, tol, auto_solver)
    health = health_checks(measured, spec, physics, tol, missing, allow_missing_collision)
    failed = [c["check"] for c in health if c["status"] == "FAIL" and c["check"] != "collision_geometry"]
    health_ok = not failed
    said = diagnosis(health, measured, spec, health_ok)
    checks = health + (judge(file_fig, measured, tol, spec.skid_steer, said) if health_ok else
                       skipped_checks(failed[0]))
    checks += [check("collision_size", "WARN", None, None, None, None, line)
               for line in spec.collision_size_warnings]
    if solver.get("line"):
        checks.append(check("solver", solver["status"], None, solver["chosen"], None, None, solver["line"]))
    compare = None
    if compare_iterations:
        ph2 = dataclasses.replace(physics, solver_iterations=min(1000, 2 * physics.solver_iterations))
        m2, _, _ = _measure_cached(spec, source, ph2, float(v), float(dt), dur, cache, folder)
        compare = {"solver_iterations": ph2.solver_iterations,
                   **{k: m2[k] for k in ("radius_m", "track_m", "drift_deg_per_min", "speed_ratio", "turn_gain")}}
        if health_ok:
            checks += compare_checks(measured, m2, physics.solver_iterations, ph2.solver_iterations, tol)
    order = {"PASS": 0, "SKIP": 0, "WARN": 1, "FAIL": 2}
    verdict = max((c["status"] for c in checks), key=order.__getitem__, default="PASS")
    settings = {"v": float(v), "dt": float(dt), "physics": physics.to_dict(), "durations": dur,
                "arc_fractions": list(ARC_FRACTIONS), "skid_steer": spec.skid_steer,
                "overrides": list(spec.overrides), "headings": HEADINGS,
                "allow_missing_collision": bool(allow_missing_collision)}
    return CalibrationResult(robot=spec.name, urdf=str(source), settings=settings, file=file_fig,
                             measured=measured, tolerances=tol, checks=checks, verdict=verdict, cached=cached,
                             cache_key=key, compare=compare, solver=solver, contacts=measured.get("contacts", []),
                             health_ok=health_ok, missing_collision=missing, diagnosis=said)


def _checked_settings(physics, tolerances, durations, dt) -> tuple[PhysicsConfig, dict[str, float], dict[str, float]]:
    """The physics (default: the defaults), the tolerances and durations merged into the
    defaults, and ``dt`` checked; raises RobotError in one line."""
    physics = physics or PhysicsConfig()
    if not isinstance(physics, PhysicsConfig):
        raise RobotError(f"physics must be a PhysicsConfig, got {type(physics).__name__}")
    tol = _merge("tolerance", DEFAULT_TOLERANCES, tolerances)
    dur = _merge("duration", DEFAULT_DURATIONS, durations)
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise RobotError(f"dt must be a positive number of seconds, got {dt!r}")
    return physics, tol, dur


def _checked_speed(spec: RobotSpec, v, dt):
    """The speed to calibrate at (default: :func:`robot_scenario`'s), checked against the robot's top speed."""
    from .world import robot_scenario  # pybullet only when measuring

    if v is None:
        v = robot_scenario(spec, 2, dt=dt).v
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise RobotError(f"speed must be > 0 m/s, got {v!r}")
    if v >= spec.max_speed:
        raise RobotError(f"robot {spec.name!r} cannot drive at v = {v:g} m/s: its top speed is "
                         f"{spec.max_speed:.4g} m/s")
    return v


def _missing_collision(source: Path) -> list[dict[str, Any]]:
    """The collision meshes of the file that cannot be found (dropped by :mod:`robots.prepare`)."""
    from .prepare import prepare_urdf

    prep = prepare_urdf(source)
    prep.cleanup()
    return [dict(m) for m in prep.missing_collision]


def _measure_climbing(spec, source, physics, v, dt, dur, cache, folder, tol, auto):
    """Measure at ``physics``; while the straight-line drift fails its PASS tolerance (and the
    robot is healthy), climb :data:`SOLVER_LADDER` from the first rung above the given settings
    until the drift passes and radius and track stop moving (``compare_rel``). Returns (measured,
    cached, key, the physics measured with, the solver record)."""
    def rung_of(ph):
        return (ph.solver_iterations, ph.solver_residual_threshold)

    def row(ph, m):
        return {"solver_iterations": ph.solver_iterations, "solver_residual_threshold": ph.solver_residual_threshold,
                "drift_deg_per_min": m.get("drift_deg_per_min"), "radius_m": m.get("radius_m"),
                "track_m": m.get("track_m")}

    measured, cached, key = _measure_cached(spec, source, physics, v, dt, dur, cache, folder)
    tried = [row(physics, measured)]
    given = physics

    def drift_ok(m):
        d = m.get("drift_deg_per_min")
        return d is not None and abs(d) <= tol["drift_pass_deg_per_min"]

    def healthy(m):
        return not any(c["status"] == "FAIL" for c in health_checks(m, spec, physics, tol, [], True))

    rungs = [r for r in SOLVER_LADDER if r[0] > given.solver_iterations
             or (r[0] == given.solver_iterations and r[1] < given.solver_residual_threshold)]
    prev = measured
    def solver_helps():  # a drift that hardly shrinks when the solver does more is not the solver's
        if len(tried) < 2 or tried[-1]["drift_deg_per_min"] is None or tried[-2]["drift_deg_per_min"] is None:
            return True
        return abs(tried[-1]["drift_deg_per_min"]) < 0.75 * abs(tried[-2]["drift_deg_per_min"])

    while (auto and rungs and healthy(measured) and solver_helps()
           and not (drift_ok(measured) and _settled(tried, tol))):
        it, thr = rungs.pop(0)
        physics = dataclasses.replace(physics, solver_iterations=it, solver_residual_threshold=thr)
        prev = measured
        measured, cached, key = _measure_cached(spec, source, physics, v, dt, dur, cache, folder)
        tried.append(row(physics, measured))
    raised = rung_of(physics) != rung_of(given)

    def name(ph):
        return (f"{ph.solver_iterations} iterations" + ("" if ph.solver_residual_threshold == 1e-7 else
                                                        f", residual threshold {ph.solver_residual_threshold:g}"))

    first, last = tried[0], tried[-1]
    if not auto:
        line, status = "", "PASS"
    elif not raised:
        line = status = ""
    else:
        ok = drift_ok(measured)
        status = "PASS" if ok else "WARN"
        moved = ", ".join(f"{lbl} {(last[k] / prev_k - 1) * 100:+.2f}%" for lbl, k, prev_k in
                          (("radius", "radius_m", prev.get("radius_m")), ("track", "track_m", prev.get("track_m")))
                          if prev_k and last.get(k) is not None)
        line = (f"solver raised from {name(given)} to {name(physics)}: drift {first['drift_deg_per_min']:+.3f} -> "
                f"{last['drift_deg_per_min']:+.3f} deg/min over {HEADINGS} headings"
                + (f" (last step moved {moved})" if moved else "")
                + ("; pssim validate runs with these settings" if ok else
                   "; the drift still fails: " + ("it hardly shrinks with more solver work, so the solver is "
                                                  "not its cause" if rungs and not solver_helps()
                                                  else "at the top of the ladder")))
    solver = {"chosen": {"solver_iterations": physics.solver_iterations,
                         "solver_residual_threshold": physics.solver_residual_threshold},
              "given": {"solver_iterations": given.solver_iterations,
                        "solver_residual_threshold": given.solver_residual_threshold},
              "raised": raised, "auto": bool(auto), "tried": tried, "line": line, "status": status or "PASS"}
    return measured, cached, key, physics, solver


def _settled(tried: list[dict], tol: dict[str, float]) -> bool:
    """Radius and track moved less than ``compare_rel`` between the last two rungs (True with one)."""
    if len(tried) < 2:
        return True
    a, b = tried[-2], tried[-1]
    for k in ("radius_m", "track_m"):
        if not (a.get(k) and b.get(k)) or abs(b[k] / a[k] - 1) > tol["compare_rel"]:
            return False
    return True


# ---------------------------------------------------------------------------------------------
def _merge(what: str, defaults: dict[str, float], given: dict[str, float] | None) -> dict[str, float]:
    out = dict(defaults)
    for k, val in (given or {}).items():
        if k not in defaults:
            raise RobotError(f"unknown calibration {what} {k!r}; known: {', '.join(defaults)}")
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val) and val >= 0):
            raise RobotError(f"calibration {what} {k} must be a number >= 0, got {val!r}")
        out[k] = float(val)
    return out


def _spec_of(robot, overrides) -> tuple[RobotSpec, Path]:
    """The spec and the user's file (the path reported and hashed)."""
    if isinstance(robot, RobotSpec):
        if overrides:
            raise RobotError("give robot overrides either in the RobotSpec or as robot_overrides, not both")
        return robot, Path(robot.urdf)
    if not isinstance(robot, (str, Path)):
        raise RobotError(f"robot must be a name, a path or a RobotSpec, got {type(robot).__name__}")
    path = resolve_robot(robot)
    spec = load_robot(robot, **dict(overrides or {}))
    return spec, path


def _file_hash(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise RobotError(f"cannot read {path}: {exc.strerror or exc}") from None


def _measure_cached(spec, source, physics, v, dt, dur, cache, folder):
    spec_d = spec.to_dict()
    spec_d.pop("urdf", None)
    key_data = {"version": CALIBRATION_VERSION, "physics_version": PHYSICS_VERSION,
                "file_sha256": _file_hash(source), "spec": spec_d, "physics": physics.to_dict(),
                "v": v, "dt": dt, "durations": dur, "arc_fractions": list(ARC_FRACTIONS)}
    key = hashlib.sha256(json.dumps(plain(key_data), sort_keys=True).encode()).hexdigest()
    entry = folder / f"{key}.json"
    if cache and entry.is_file():
        try:
            data = json.loads(entry.read_text())
            if data.get("key") == key and isinstance(data.get("measured"), dict):
                return data["measured"], True, key
        except (OSError, ValueError):
            log.warning("calibration cache entry %s unreadable: measuring again", entry)
    measured = measure_segments(spec, physics, v, dt, dur)
    if cache:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=folder)
            with os.fdopen(fd, "w") as fh:
                json.dump({"key": key, "inputs": plain(key_data), "measured": measured}, fh)
            os.replace(tmp, entry)
        except OSError as exc:  # a read-only cache must not stop a calibration
            log.warning("calibration cache %s not written: %s", folder, exc)
    return measured, False, key


