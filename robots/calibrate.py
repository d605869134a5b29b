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

import numpy as np

from .errors import RobotError
from .physics import PHYSICS_VERSION, PhysicsConfig
from .spec import RobotSpec, load_robot, resolve_robot

log = logging.getLogger(__name__)

__all__ = ["CalibrationResult", "DEFAULT_TOLERANCES", "DEFAULT_DURATIONS", "calibrate", "cache_dir"]

#: bump when the measurement changes, so that old cache entries are not reused
#: (2: eight robots at evenly spaced headings, health data per segment; issue 23;
#: 3: the health checks' contact forces as finally measured, so no entry of an earlier draft is reused)
CALIBRATION_VERSION = 3

#: robots driven at once, at evenly spaced start headings (drift depends on the heading)
HEADINGS = 8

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

#: arcs at these fractions of the largest feasible turn per control period
ARC_FRACTIONS = (0.25, 0.5, 1.0)

_SEPARATION = 40.0  # m between the two robots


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
        return _plain(out)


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
    physics = physics or PhysicsConfig()
    if not isinstance(physics, PhysicsConfig):
        raise RobotError(f"physics must be a PhysicsConfig, got {type(physics).__name__}")
    tol = _merge("tolerance", DEFAULT_TOLERANCES, tolerances)
    dur = _merge("duration", DEFAULT_DURATIONS, durations)
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise RobotError(f"dt must be a positive number of seconds, got {dt!r}")
    spec, source = _spec_of(robot, robot_overrides)
    from .world import robot_scenario  # pybullet only when measuring

    if v is None:
        v = robot_scenario(spec, 2, dt=dt).v
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise RobotError(f"speed must be > 0 m/s, got {v!r}")
    if v >= spec.max_speed:
        raise RobotError(f"robot {spec.name!r} cannot drive at v = {v:g} m/s: its top speed is "
                         f"{spec.max_speed:.4g} m/s")
    file_fig = _file_figures(spec, v, dt)
    folder = Path(cache_path) if cache_path is not None else cache_dir()

    missing = _missing_collision(source)
    measured, cached, key, physics, solver = _measure_climbing(spec, source, physics, float(v), float(dt), dur,
                                                               cache, folder, tol, auto_solver)
    health = _health_checks(measured, spec, physics, tol, missing, allow_missing_collision)
    health_ok = not any(c["status"] == "FAIL" for c in health if c["check"] != "collision_geometry")
    diagnosis = _diagnosis(health, measured, spec, health_ok)
    if health_ok:
        checks = health + _judge(file_fig, measured, tol, spec.skid_steer, diagnosis)
    else:
        failed = next(c["check"] for c in health if c["status"] == "FAIL" and c["check"] != "collision_geometry")
        checks = health + [_check(name, "SKIP", None, None, None, None, f"not derived: {failed} failed")
                           for name in ("radius_left", "radius_right", "track", "drift", "lateral_drift",
                                        "speed_ratio", "turn_gain", "max_turn_per_period")]
    if solver.get("line"):
        checks.append(_check("solver", solver["status"], None, solver["chosen"], None, None, solver["line"]))
    compare = None
    if compare_iterations:
        ph2 = dataclasses.replace(physics, solver_iterations=min(1000, 2 * physics.solver_iterations))
        m2, _, _ = _measure_cached(spec, source, ph2, float(v), float(dt), dur, cache, folder)
        compare = {"solver_iterations": ph2.solver_iterations,
                   **{k: m2[k] for k in ("radius_m", "track_m", "drift_deg_per_min", "speed_ratio", "turn_gain")}}
        if health_ok:
            checks += _compare_checks(measured, m2, physics.solver_iterations, ph2.solver_iterations, tol)
    order = {"PASS": 0, "SKIP": 0, "WARN": 1, "FAIL": 2}
    verdict = max((c["status"] for c in checks), key=order.__getitem__, default="PASS")
    settings = {"v": float(v), "dt": float(dt), "physics": physics.to_dict(), "durations": dur,
                "arc_fractions": list(ARC_FRACTIONS), "skid_steer": spec.skid_steer,
                "overrides": list(spec.overrides), "headings": HEADINGS,
                "allow_missing_collision": bool(allow_missing_collision)}
    return CalibrationResult(robot=spec.name, urdf=str(source), settings=settings, file=file_fig,
                             measured=measured, tolerances=tol, checks=checks, verdict=verdict, cached=cached,
                             cache_key=key, compare=compare, solver=solver, contacts=measured.get("contacts", []),
                             health_ok=health_ok, missing_collision=missing, diagnosis=diagnosis)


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
        return not any(c["status"] == "FAIL" for c in _health_checks(m, spec, physics, tol, [], True))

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


def _side_radii(spec: RobotSpec) -> tuple[float, float]:
    """Left and right wheel radii the drive converts with (``RobotSpec.wheel_radii``; one radius
    for both sides on a spec without per-side fields)."""
    radii = getattr(spec, "wheel_radii", None)
    if radii and all(radii):
        return float(radii[0]), float(radii[1])
    return float(spec.wheel_radius), float(spec.wheel_radius)


def _drive_track(spec: RobotSpec) -> float:
    """The track the drive converts turns with (``effective_track_m``, else the geometric one)."""
    eff = getattr(spec, "effective_track_m", None)
    return float(eff) if eff else float(spec.track)


def _file_figures(spec: RobotSpec, v: float, dt: float) -> dict[str, Any]:
    rl, rr = _side_radii(spec)
    return {"radius_m": 0.5 * (rl + rr), "radius_left_m": rl, "radius_right_m": rr,
            "track_m": _drive_track(spec), "geometric_track_m": float(spec.track),
            "effective_track_m": _drive_track(spec),
            "max_turn_per_period_deg": math.degrees(spec.max_turn_per_period(v, dt)),
            "max_wheel_speed": float(spec.max_wheel_speed), "max_speed": float(spec.max_speed)}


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
    key = hashlib.sha256(json.dumps(_plain(key_data), sort_keys=True).encode()).hexdigest()
    entry = folder / f"{key}.json"
    if cache and entry.is_file():
        try:
            data = json.loads(entry.read_text())
            if data.get("key") == key and isinstance(data.get("measured"), dict):
                return data["measured"], True, key
        except (OSError, ValueError):
            log.warning("calibration cache entry %s unreadable: measuring again", entry)
    measured = _measure(spec, physics, v, dt, dur)
    if cache:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=folder)
            with os.fdopen(fd, "w") as fh:
                json.dump({"key": key, "inputs": _plain(key_data), "measured": measured}, fh)
            os.replace(tmp, entry)
        except OSError as exc:  # a read-only cache must not stop a calibration
            log.warning("calibration cache %s not written: %s", folder, exc)
    return measured, False, key


# -- the drive --------------------------------------------------------------------------------
def _segments(spec: RobotSpec, v: float, dt: float, dur: dict[str, float]) -> list[dict[str, Any]]:
    """(name, speed, turn per period) of each segment, in order."""
    b = _drive_track(spec)
    spin = 2.0 * v / b * dt  # wheel rims at +/- v
    tmax = spec.max_turn_per_period(v, dt)
    segs = [{"name": "straight", "kind": "straight", "v": v, "turn": 0.0, "seconds": dur["straight_s"]},
            {"name": "spin_left", "kind": "spin", "v": 0.0, "turn": spin, "seconds": dur["spin_s"]},
            {"name": "spin_right", "kind": "spin", "v": 0.0, "turn": -spin, "seconds": dur["spin_s"]}]
    for f in ARC_FRACTIONS:
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            segs.append({"name": f"arc_{int(round(f * 100))}_{side}", "kind": "arc", "fraction": f, "v": v,
                         "turn": sgn * f * tmax, "seconds": dur["arc_s"]})
    return segs


def _measure(spec: RobotSpec, physics: PhysicsConfig, v: float, dt: float, dur: dict[str, float]) -> dict[str, Any]:
    from ._pb import pb
    from .world import PyBulletWorld, robot_scenario

    n = HEADINGS
    sc = robot_scenario(spec, n, v=v, dt=dt, steps=10 ** 7, R0=5 * _SEPARATION, min_separation=0.75 * _SEPARATION,
                        target=(10 * _SEPARATION, 0.0))
    world = PyBulletWorld(sc, spec, physics, monitors=())
    try:
        world.reset(0)
        cid = world.client
        if np.shape(world.speed_command) != (n,):
            raise RobotError("robots.world.PyBulletWorld has no per-robot speed command: cannot spin in place")
        # the robots on a circle _SEPARATION apart or more, at evenly spaced headings (offset so
        # that none is axis-aligned: the drift depends on the heading)
        ring = _SEPARATION / (2 * math.sin(math.pi / n)) + 1.0
        angles = [2 * math.pi * k / n for k in range(n)]
        world.place_robots([(ring * math.cos(a), ring * math.sin(a)) for a in angles],
                           [a + math.pi / (2 * n) for a in angles])
        world.apply_turns(np.zeros(n))
        world.command = None
        left, right = world.wheel_joints
        signs = world.wheel_signs
        nl = len(left)
        joints = left + right
        ground = world.ground_id
        wheel_names = list(spec.left_joints) + list(spec.right_joints)

        def sample():
            """(n, 2) axle midpoints, (n,) headings, (n,) mean left / right wheel angles."""
            mids, heads, phl, phr = np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(n)
            obs = world.observe()
            for i, body in enumerate(world.body_ids):
                ls = pb.getLinkStates(body, joints, physicsClientId=cid)
                pts = np.array([s[4][:2] for s in ls])
                mids[i] = 0.5 * (pts[:nl].mean(axis=0) + pts[nl:].mean(axis=0))
                q = np.array([s[0] for s in pb.getJointStates(body, joints, physicsClientId=cid)]) * signs
                phl[i], phr[i] = q[:nl].mean(), q[nl:].mean()
                heads[i] = math.atan2(obs.headings[i, 1], obs.headings[i, 0])
            return mids, heads, phl, phr

        wheel_col = {j: w for w, j in enumerate(joints)}

        def loads():
            """(n, wheels) normal force of each wheel on the ground and (n,) that of every link
            (Bullet reports the last sub-step's impulse over the engine's step: only the
            shares are used)."""
            out, tot = np.zeros((n, len(joints))), np.zeros(n)
            for i, body in enumerate(world.body_ids):
                for c in pb.getContactPoints(bodyA=body, bodyB=ground, physicsClientId=cid):
                    tot[i] += c[9]
                    w = wheel_col.get(c[3])
                    if w is not None:
                        out[i, w] += c[9]
            return out, tot

        settle = max(0, round(dur["settle_s"] / dt))
        segs = []
        for seg in _segments(spec, v, dt, dur):
            world.set_speed_command(seg["v"])
            world.apply_turns(np.full(n, seg["turn"]))
            planned_per_period = float(world.command.planned_turn_rad[0])
            cmd = world.wheel_commands  # (n, joints) forward wheel speed commanded, rad/s
            cmd_l, cmd_r = cmd[:, :nl].mean(axis=1), cmd[:, nl:].mean(axis=1)
            for _ in range(settle):
                world.step()
            m0, h0, l0, r0 = sample()
            head_unwrapped = h0.copy()
            prev_m, prev_h = m0, h0
            ds = np.zeros(n)
            load_sum, load_tot = np.zeros((n, len(joints))), np.zeros(n)
            up_min = world.up_z.copy()
            periods = max(1, round(seg["seconds"] / dt))
            for _ in range(periods):
                world.step()
                m, h, _, _ = sample()
                wl_, tot_ = loads()
                load_sum += wl_
                load_tot += tot_
                up_min = np.minimum(up_min, world.up_z)
                dh = np.angle(np.exp(1j * (h - prev_h)))
                mid_h = prev_h + 0.5 * dh
                d = m - prev_m
                ds += d[:, 0] * np.cos(mid_h) + d[:, 1] * np.sin(mid_h)
                head_unwrapped += dh
                prev_m, prev_h = m, h
            m1, _, l1, r1 = sample()
            dtheta = head_unwrapped - h0
            disp = m1 - m0
            lateral = -disp[:, 0] * np.sin(h0) + disp[:, 1] * np.cos(h0)
            seconds = periods * dt
            segs.append({**{k: seg[k] for k in ("name", "kind", "v", "turn")}, "fraction": seg.get("fraction"),
                         "seconds": seconds, "planned_turn_per_period": planned_per_period,
                         "planned_turn": planned_per_period * periods,
                         "phi_left": (l1 - l0).tolist(), "phi_right": (r1 - r0).tolist(),
                         "cmd_left": (cmd_l * seconds).tolist(), "cmd_right": (cmd_r * seconds).tolist(),
                         "wheel_load_share": (load_sum / np.maximum(load_tot, 1e-300)[:, None]).tolist(),
                         "up_min": up_min.tolist(),
                         "dtheta": dtheta.tolist(), "ds": ds.tolist(), "lateral": lateral.tolist()})
        contacts = world.contacts
    finally:
        world.close()
    out = _derive(segs, spec.skid_steer, v, dt)
    out["contacts"] = _plain(contacts)
    out["wheels"] = wheel_names
    return out


def _derive(segs: list[dict[str, Any]], skid: bool, v: float, dt: float) -> dict[str, Any]:
    """Radii, track, drift, speed ratio and turn gains from the segments, per robot then mean."""
    with np.errstate(all="ignore"):  # a robot that does not drive gives zeros: inf / nan, reported as None
        return _derive_figures(segs, skid, v, dt)


def _derive_figures(segs, skid, v, dt):
    n = len(segs[0]["ds"])
    per = []
    for i in range(n):
        L = np.array([s["phi_left"][i] for s in segs])
        R = np.array([s["phi_right"][i] for s in segs])
        ds = np.array([s["ds"][i] for s in segs])
        th = np.array([s["dtheta"][i] for s in segs])
        st = segs[0]
        Ls, Rs, dss, ths = (np.float64(st[k][i]) for k in ("phi_left", "phi_right", "ds", "dtheta"))
        r_straight = dss / (0.5 * (Ls + Rs))
        turning = np.array([s["kind"] != "straight" for s in segs])
        rl = rr = r_straight
        for _ in range(4):  # track from the turns given the radii, radii from the straight run given the track
            # dtheta = (rr R - rl L) / b: one unknown (1/b), least squares over the turning segments
            x = rr * R[turning] - rl * L[turning]
            inv_b = np.float64(np.dot(x, th[turning])) / np.float64(np.dot(x, x))
            if skid:
                break  # one radius for both sides (the side split is not observable through scrubbing wheels)
            # straight: rl L + rr R = 2 ds and rr R - rl L = b dtheta
            rr = (dss + 0.5 * ths / inv_b) / Rs
            rl = (dss - 0.5 * ths / inv_b) / Ls
        spins = [s for s in segs if s["kind"] == "spin"]
        # the axle midpoint's travel per radian of spin: where the turns are centred (0 = on the axle midpoint)
        centre = float(np.mean([s["ds"][i] / s["dtheta"][i] for s in spins if s["dtheta"][i]])) if spins else 0.0
        straight_min = st["seconds"] / 60.0
        gains = {s["name"]: s["dtheta"][i] / s["planned_turn"] for s in segs
                 if s["kind"] != "straight" and abs(s["planned_turn"]) > 0}
        arcs = [s for s in segs if s["kind"] == "arc"]
        arc_gain = np.float64(sum(abs(s["dtheta"][i]) for s in arcs)) / np.float64(sum(abs(s["planned_turn"])
                                                                                      for s in arcs))
        full = [s for s in arcs if s["fraction"] == max(a["fraction"] for a in arcs)]
        max_turn = np.mean([abs(s["dtheta"][i]) / (s["seconds"] / dt) for s in full])
        per.append({"radius_left_m": float(rl), "radius_right_m": float(rr), "radius_m": float(0.5 * (rl + rr)),
                    "radius_straight_m": float(r_straight), "track_m": 1.0 / inv_b,
                    "spin_centre_offset_m": float(centre),
                    "drift_deg_per_min": math.degrees(st["dtheta"][i]) / straight_min,
                    "lateral_drift_m": float(st["lateral"][i]), "straight_distance_m": float(st["ds"][i]),
                    "speed_ratio": st["ds"][i] / (v * st["seconds"]), "turn_gain": arc_gain,
                    "turn_gain_by_segment": gains, "max_turn_per_period_deg": math.degrees(max_turn)})
    keys = [k for k in per[0] if k != "turn_gain_by_segment"]
    # means over the robots, but the drifts of the worse one (signed drifts of two robots may cancel)
    out: dict[str, Any] = {k: float(np.mean([p[k] for p in per])) for k in keys}
    for k in ("drift_deg_per_min", "lateral_drift_m"):
        out[k] = float(max((p[k] for p in per), key=abs))
    out["turn_gain_by_segment"] = {name: float(np.mean([p["turn_gain_by_segment"][name] for p in per]))
                                   for name in per[0]["turn_gain_by_segment"]}
    out["spread"] = {k: float(max(p[k] for p in per) - min(p[k] for p in per)) for k in keys}
    out["per_robot"] = per
    out["segments"] = segs
    return _plain(out)


# -- health -----------------------------------------------------------------------------------
def _health_checks(m: dict[str, Any], spec: RobotSpec, physics: PhysicsConfig, tol: dict[str, float],
                   missing: list[dict[str, Any]], allow_missing: bool) -> list[dict[str, Any]]:
    """Whether the measurement means anything: collision geometry present, every wheel on the
    ground, the body upright, the wheels turning through their commanded angle, the robot moving.
    Each line has a ``cause`` (a plain sentence)."""
    out = []
    if missing:
        parts = "; ".join(f"link {x['link']!r} ({x['filename']}" + (", which now has no collision at all: other "
                                                                      "robots drive through it)" if x["left"] == 0
                                                                      else ")") for x in missing)
        if allow_missing:
            line = f"ALLOWED by --allow-missing-collision: collision mesh not found, dropped: {parts}"
            st = "WARN"
        else:
            line = (f"collision mesh not found, dropped: {parts}; fix the path (ROS_PACKAGE_PATH, the package "
                    "folder above the file) or pass --allow-missing-collision")
            st = "FAIL"
        c = _check("collision_geometry", st, None, len(missing), None, None, line)
        c["cause"] = "collision geometry missing"
        out.append(c)
    segs = m["segments"]
    names = m.get("wheels") or [f"wheel {k}" for k in range(len(segs[0]["wheel_load_share"][0]))]
    # wheels on the ground: mean normal force on the straight run, as a share of the weight
    st_seg = segs[0]
    shares = np.array(st_seg["wheel_load_share"])  # (robots, wheels)
    even = 1.0 / shares.shape[1]
    worst_w = int(np.argmin(shares.min(axis=0)))
    lo = float(shares.min())
    total = float(shares.sum(axis=1).min())
    if lo < tol["wheel_load_fail_share"] * even:
        status, cause = "FAIL", (f"wheels not on the ground: wheel {names[worst_w]!r} carries {lo * 100:.1f}% of the "
                                 f"weight (an even share is {even * 100:.0f}%): casters or the body hold it off "
                                 "the ground")
    elif total < tol["wheel_load_warn_total"]:
        status, cause = "WARN", (f"the wheels carry only {total * 100:.0f}% of the weight: casters or the body "
                                 "take the rest and steal traction")
    else:
        status, cause = "PASS", f"every wheel carries {lo * 100:.0f}% of the weight or more, together {total * 100:.0f}%"
    out.append(dict(_check("wheels_on_ground", status, even, lo, None, tol["wheel_load_fail_share"], cause),
                    cause=cause))
    # upright: the largest tilt of the body z axis over every segment
    up = min(min(sg["up_min"]) for sg in segs)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, up))))
    if tilt > physics.tip_angle_deg:
        status, cause = "FAIL", f"tipped: the body leaned {tilt:.0f} deg from upright (limit {physics.tip_angle_deg:g})"
    elif tilt > tol["tilt_warn_deg"]:
        status, cause = "WARN", f"the body leaned {tilt:.1f} deg from upright (WARN above {tol['tilt_warn_deg']:g})"
    else:
        status, cause = "PASS", f"upright: the body leaned at most {tilt:.1f} deg"
    out.append(dict(_check("upright", status, 0.0, tilt, None, physics.tip_angle_deg, cause), cause=cause))
    # wheels follow their commands: turned angle / commanded angle, per side and segment
    # (the error over the faster side's commanded angle: an inner wheel commanded almost nothing
    # on a tight arc gives no meaningful ratio of its own)
    worst, where = 0.0, ""
    ratio_at = 1.0
    for sg in segs:
        for k in range(len(sg["phi_left"])):
            scale = max(abs(sg["cmd_left"][k]), abs(sg["cmd_right"][k]))
            if scale < 1e-9:
                continue
            for side in ("left", "right"):
                phi, cmd = sg[f"phi_{side}"][k], sg[f"cmd_{side}"][k]
                err = (phi - cmd) / scale
                if abs(err) > worst:
                    worst, where, ratio_at = abs(err), f"{side} wheels on {sg['name']}", 1 + err
    skid = " (skid steer: too little torque to skid the wheels sideways; raise it, e.g. --motor-force)" \
        if spec.skid_steer and "spin" in where else ""
    if worst > tol["follow_warn_rel"]:
        status, cause = "FAIL", (f"stalled: the wheels do not follow their commands: the {where} turned "
                                 f"{(ratio_at - 1) * 100:+.0f}% off the commanded angle (of the faster wheel's "
                                 f"command){skid}")
    elif worst > tol["follow_pass_rel"]:
        status, cause = "WARN", (f"the {where} turned {(ratio_at - 1) * 100:+.1f}% off the commanded angle (of the "
                                 f"faster wheel's command){skid}")
    else:
        status, cause = "PASS", f"the wheels turned within {worst * 100:.1f}% of their commanded angle on every segment"
    out.append(dict(_check("wheels_follow_commands", status, 1.0, ratio_at, ratio_at - 1, tol["follow_pass_rel"],
                           cause), cause=cause))
    # moving at all: distance on the straight run, heading change on the spins
    dist = min(st_seg["ds"]) / (st_seg["v"] * st_seg["seconds"])
    spins = [sg for sg in segs if sg["kind"] == "spin" and abs(sg["planned_turn"]) > 0]
    spin = min((min(d / sg["planned_turn"] for d in sg["dtheta"]) for sg in spins), default=1.0)
    if dist < tol["moving_min_ratio"]:
        status, cause = "FAIL", (f"the robot does not drive: it covered {dist * 100:.0f}% of the commanded distance "
                                 "on the straight run")
    elif spin < tol["moving_min_ratio"]:
        status, cause = "FAIL", (f"the robot does not turn: it spun through {spin * 100:.0f}% of the planned angle"
                                 + (" (skid steer: too little torque to skid)" if spec.skid_steer else ""))
    else:
        status, cause = "PASS", (f"it drives ({dist * 100:.0f}% of the commanded distance) and turns "
                                 f"({spin * 100:.0f}% of the planned spin)")
    out.append(dict(_check("moving", status, 1.0, min(dist, spin), None, tol["moving_min_ratio"], cause),
                    cause=cause))
    m["health"] = {"wheel_load_share_min": lo, "wheel_load_total_min": total, "tilt_max_deg": tilt,
                   "follow_worst": ratio_at, "distance_ratio_min": dist, "spin_ratio_min": spin}
    return out


def _diagnosis(health: list[dict[str, Any]], m: dict[str, Any], spec: RobotSpec, ok: bool) -> str:
    """One sentence: the first failed health check's cause, or for skid steer what the measured
    track is (an effective track when the wheels follow their commands, else too little torque)."""
    if not ok:
        return next(c["cause"] for c in health if c["status"] == "FAIL" and c["check"] != "collision_geometry")
    if not spec.skid_steer:
        return ""
    follow = next(c for c in health if c["check"] == "wheels_follow_commands")
    per = [p["track_m"] for p in m.get("per_robot", []) if p.get("track_m")]
    spread = (max(per) - min(per)) if per else 0.0
    if follow["status"] != "PASS":
        return (f"skid steer: too little torque to skid: {follow['cause']}; the measured track "
                f"{m['track_m'] * 1000:.0f} mm is the torque limit's, not an effective track: raise the torque")
    return (f"skid steer: the wheels follow their commands, so the measured {m['track_m'] * 1000:.0f} mm is an "
            f"effective track (the {len(per)} calibration robots agree within {spread * 1000:.0f} mm)")


# -- verdicts ---------------------------------------------------------------------------------
def _status(err: float, pass_tol: float, warn_tol: float) -> str:
    return "PASS" if err <= pass_tol else "WARN" if err <= warn_tol else "FAIL"


def _check(name, status, file, measured, error, tolerance, line) -> dict[str, Any]:
    return {"check": name, "status": status, "file": file, "measured": measured, "error": error,
            "tolerance": tolerance, "line": f"{status} {name}: {line}"}


def _judge(f: dict[str, Any], m: dict[str, Any], tol: dict[str, float], skid: bool,
           diagnosis: str = "") -> list[dict[str, Any]]:
    out = []
    for key, label, ptol, wtol in (("radius_left_m", "wheel radius left", "radius_pass_rel", "radius_warn_rel"),
                                   ("radius_right_m", "wheel radius right", "radius_pass_rel", "radius_warn_rel"),
                                   ("track_m", "effective track" if skid else "track", "track_pass_rel",
                                    "track_warn_rel")):
        err = m[key] / f[key] - 1.0
        st = _status(abs(err), tol[ptol], tol[wtol])
        hint = ""
        if key == "track_m" and st != "PASS":
            if skid and "too little torque" in diagnosis:
                hint = f"; not an effective track: {diagnosis}"
            else:
                hint = f"; the drive turns with {f[key] * 1000:.1f} mm: pass track {m[key]:.4f} m as the " + \
                       ("effective track override" if skid else "track override, or fix the file")
        out.append(_check(key.removesuffix("_m"), st, f[key], m[key], err, tol[ptol],
                          f"{label} file {f[key] * 1000:.2f} mm, measured {m[key] * 1000:.2f} mm "
                          f"({err * 100:+.2f}%, PASS within {tol[ptol] * 100:g}%, WARN within "
                          f"{tol[wtol] * 100:g}%){hint}"))
    per = m.get("per_robot") or []
    for key, label in (("track_m", "tracks"), ("radius_m", "wheel radii")):
        vals = [p[key] for p in per if p.get(key) is not None]
        if len(vals) >= 2 and m.get(key):
            spread = max(vals) - min(vals)
            rel = spread / abs(m[key])
            st = "PASS" if rel <= tol["spread_warn_rel"] else "WARN"
            out.append(_check(f"spread_{key.removesuffix('_m')}", st, None, spread, rel, tol["spread_warn_rel"],
                              f"the {len(vals)} calibration robots' {label} differ by {spread * 1000:.1f} mm "
                              f"({rel * 100:.1f}%, {min(vals) * 1000:.1f} to {max(vals) * 1000:.1f} mm; WARN above "
                              f"{tol['spread_warn_rel'] * 100:g}%)"
                              + ("" if st == "PASS" else ": the figure depends on the start heading")))
    d = m["drift_deg_per_min"]
    st = _status(abs(d), tol["drift_pass_deg_per_min"], tol["drift_warn_deg_per_min"])
    out.append(_check("drift", st, 0.0, d, d, tol["drift_pass_deg_per_min"],
                      f"straight-line yaw drift {d:+.3f} deg/min, the worst of {len(per) or 1} start headings (PASS below {tol['drift_pass_deg_per_min']:g}, "
                      f"WARN below {tol['drift_warn_deg_per_min']:g})"))
    lat, dist = m["lateral_drift_m"], max(abs(m["straight_distance_m"]), 1e-9)
    st = _status(abs(lat) / dist, tol["lateral_pass_rel"], tol["lateral_warn_rel"])
    out.append(_check("lateral_drift", st, 0.0, lat, lat / dist, tol["lateral_pass_rel"],
                      f"lateral drift {lat * 1000:+.1f} mm over {dist:.2f} m ({abs(lat) / dist * 100:.2f}% of the "
                      f"distance, PASS within {tol['lateral_pass_rel'] * 100:g}%)"))
    s = m["speed_ratio"]
    st = _status(abs(s - 1), tol["speed_pass_rel"], tol["speed_warn_rel"])
    out.append(_check("speed_ratio", st, 1.0, s, s - 1, tol["speed_pass_rel"],
                      f"achieved / commanded speed {s:.3f} (PASS within {tol['speed_pass_rel'] * 100:g}%)"))
    gains = {k: g for k, g in m["turn_gain_by_segment"].items() if k.startswith("arc_")}
    worst = max(gains, key=lambda k: abs(gains[k] - 1))
    st = _status(abs(gains[worst] - 1), tol["turn_pass_rel"], tol["turn_warn_rel"])
    out.append(_check("turn_gain", st, 1.0, m["turn_gain"], gains[worst] - 1, tol["turn_pass_rel"],
                      f"achieved / planned turn on the arcs {m['turn_gain']:.3f}, worst {gains[worst]:.3f} "
                      f"({worst}; PASS within {tol['turn_pass_rel'] * 100:g}%)"))
    ft, mt = f["max_turn_per_period_deg"], m["max_turn_per_period_deg"]
    err = mt / ft - 1 if ft > 0 else -1.0
    st = _status(abs(err), tol["turn_pass_rel"], tol["turn_warn_rel"])
    out.append(_check("max_turn_per_period", st, ft, mt, err, tol["turn_pass_rel"],
                      f"largest feasible turn per period file {ft:.2f} deg, measured {mt:.2f} deg ({err * 100:+.2f}%)"))
    return out


def _compare_checks(m1, m2, it1, it2, tol) -> list[dict[str, Any]]:
    out = []
    for key, label in (("radius_m", "radius"), ("track_m", "track")):
        rel = m2[key] / m1[key] - 1
        st = "PASS" if abs(rel) <= tol["compare_rel"] else "WARN"
        out.append(_check(f"iterations_{label}", st, m1[key], m2[key], rel, tol["compare_rel"],
                          f"{label} at {it1} solver iterations {m1[key] * 1000:.2f} mm, at {it2} "
                          f"{m2[key] * 1000:.2f} mm ({rel * 100:+.2f}%, PASS within {tol['compare_rel'] * 100:g}%)"))
    dd = m2["drift_deg_per_min"] - m1["drift_deg_per_min"]
    st = "PASS" if abs(dd) <= tol["compare_drift_deg_per_min"] else "WARN"
    out.append(_check("iterations_drift", st, m1["drift_deg_per_min"], m2["drift_deg_per_min"], dd,
                      tol["compare_drift_deg_per_min"],
                      f"drift at {it1} solver iterations {m1['drift_deg_per_min']:+.3f} deg/min, at {it2} "
                      f"{m2['drift_deg_per_min']:+.3f} (moved {dd:+.3f}, PASS within "
                      f"{tol['compare_drift_deg_per_min']:g})"))
    return out


def _plain(x):
    """JSON-safe plain data (numpy scalars and tuples converted; non-finite floats become None)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x
