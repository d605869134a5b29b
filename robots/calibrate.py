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
from .spec import RobotSpec, load_robot, resolve_robot, shipped_robots

log = logging.getLogger(__name__)

__all__ = ["CalibrationResult", "DEFAULT_TOLERANCES", "DEFAULT_DURATIONS", "calibrate", "cache_dir"]

#: bump when the measurement changes, so that old cache entries are not reused
CALIBRATION_VERSION = 1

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
}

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
        }
        return _plain(out)


# ---------------------------------------------------------------------------------------------
def calibrate(robot: str | Path | RobotSpec, physics: PhysicsConfig | None = None, v: float | None = None,
              dt: float = 0.1, tolerances: dict[str, float] | None = None, cache: bool = True, *,
              robot_overrides: dict[str, Any] | None = None, compare_iterations: bool = False,
              cache_path: str | Path | None = None, durations: dict[str, float] | None = None
              ) -> CalibrationResult:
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

    measured, cached, key = _measure_cached(spec, source, physics, float(v), float(dt), dur, cache, folder)
    checks = _judge(file_fig, measured, tol, spec.skid_steer)
    compare = None
    if compare_iterations:
        ph2 = dataclasses.replace(physics, solver_iterations=min(1000, 2 * physics.solver_iterations))
        m2, _, _ = _measure_cached(spec, source, ph2, float(v), float(dt), dur, cache, folder)
        compare = {"solver_iterations": ph2.solver_iterations,
                   **{k: m2[k] for k in ("radius_m", "track_m", "drift_deg_per_min", "speed_ratio", "turn_gain")}}
        checks += _compare_checks(measured, m2, physics.solver_iterations, ph2.solver_iterations, tol)
    order = {"PASS": 0, "WARN": 1, "FAIL": 2}
    verdict = max((c["status"] for c in checks), key=order.__getitem__, default="PASS")
    settings = {"v": float(v), "dt": float(dt), "physics": physics.to_dict(), "durations": dur,
                "arc_fractions": list(ARC_FRACTIONS), "skid_steer": spec.skid_steer,
                "overrides": list(spec.overrides)}
    return CalibrationResult(robot=spec.name, urdf=str(source), settings=settings, file=file_fig,
                             measured=measured, tolerances=tol, checks=checks, verdict=verdict, cached=cached,
                             cache_key=key, compare=compare)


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

    sc = robot_scenario(spec, 2, v=v, dt=dt, steps=10 ** 7, R0=1.5 * _SEPARATION, min_separation=_SEPARATION,
                        target=(10 * _SEPARATION, 0.0))
    world = PyBulletWorld(sc, spec, physics, monitors=())
    try:
        world.reset(0)
        cid, n = world.client, 2
        if not hasattr(world, "_v") or np.shape(world._v) != (n,):
            raise RobotError("robots.world.PyBulletWorld has no per-robot speed command (_v): cannot spin in place")
        left, right = list(world._left), list(world._right)
        signs = np.asarray(world._signs, dtype=float)
        nl = len(left)
        joints = left + right

        def sample():
            """(n, 2) axle midpoints, (n,) headings, (n,) mean left / right wheel angles."""
            mids, heads, phl, phr = np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(n)
            obs = world._obs
            for i, body in enumerate(world.body_ids):
                ls = pb.getLinkStates(body, joints, physicsClientId=cid)
                pts = np.array([s[4][:2] for s in ls])
                mids[i] = 0.5 * (pts[:nl].mean(axis=0) + pts[nl:].mean(axis=0))
                q = np.array([s[0] for s in pb.getJointStates(body, joints, physicsClientId=cid)]) * signs
                phl[i], phr[i] = q[:nl].mean(), q[nl:].mean()
                heads[i] = math.atan2(obs.headings[i, 1], obs.headings[i, 0])
            return mids, heads, phl, phr

        settle = max(0, round(dur["settle_s"] / dt))
        segs = []
        for seg in _segments(spec, v, dt, dur):
            world._v[:] = seg["v"]
            world.apply_turns(np.full(n, seg["turn"]))
            planned_per_period = float(world.command.planned_turn_rad[0])
            for _ in range(settle):
                world.step()
            m0, h0, l0, r0 = sample()
            head_unwrapped = h0.copy()
            prev_m, prev_h = m0, h0
            ds = np.zeros(n)
            periods = max(1, round(seg["seconds"] / dt))
            for _ in range(periods):
                world.step()
                m, h, _, _ = sample()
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
                         "dtheta": dtheta.tolist(), "ds": ds.tolist(), "lateral": lateral.tolist()})
    finally:
        world.close()
    return _derive(segs, spec.skid_steer, v, dt)


def _derive(segs: list[dict[str, Any]], skid: bool, v: float, dt: float) -> dict[str, Any]:
    """Radii, track, drift, speed ratio and turn gains from the segments, per robot then mean."""
    n = len(segs[0]["ds"])
    per = []
    for i in range(n):
        L = np.array([s["phi_left"][i] for s in segs])
        R = np.array([s["phi_right"][i] for s in segs])
        ds = np.array([s["ds"][i] for s in segs])
        th = np.array([s["dtheta"][i] for s in segs])
        st = segs[0]
        Ls, Rs, dss, ths = st["phi_left"][i], st["phi_right"][i], st["ds"][i], st["dtheta"][i]
        r_straight = dss / (0.5 * (Ls + Rs))
        turning = np.array([s["kind"] != "straight" for s in segs])
        rl = rr = r_straight
        for _ in range(4):  # track from the turns given the radii, radii from the straight run given the track
            # dtheta = (rr R - rl L) / b: one unknown (1/b), least squares over the turning segments
            x = rr * R[turning] - rl * L[turning]
            inv_b = float(np.dot(x, th[turning]) / np.dot(x, x))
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
        arc_gain = sum(abs(s["dtheta"][i]) for s in arcs) / sum(abs(s["planned_turn"]) for s in arcs)
        full = [s for s in arcs if s["fraction"] == max(a["fraction"] for a in arcs)]
        max_turn = np.mean([abs(s["dtheta"][i]) / (s["seconds"] / dt) for s in full])
        per.append({"radius_left_m": float(rl), "radius_right_m": float(rr), "radius_m": float(0.5 * (rl + rr)),
                    "radius_straight_m": float(r_straight), "track_m": 1.0 / inv_b,
                    "spin_centre_offset_m": float(centre),
                    "drift_deg_per_min": math.degrees(st["dtheta"][i]) / straight_min,
                    "lateral_drift_m": float(st["lateral"][i]), "straight_distance_m": float(st["ds"][i]),
                    "speed_ratio": st["ds"][i] / (v * st["seconds"]), "turn_gain": float(arc_gain),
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


# -- verdicts ---------------------------------------------------------------------------------
def _status(err: float, pass_tol: float, warn_tol: float) -> str:
    return "PASS" if err <= pass_tol else "WARN" if err <= warn_tol else "FAIL"


def _check(name, status, file, measured, error, tolerance, line) -> dict[str, Any]:
    return {"check": name, "status": status, "file": file, "measured": measured, "error": error,
            "tolerance": tolerance, "line": f"{status} {name}: {line}"}


def _judge(f: dict[str, Any], m: dict[str, Any], tol: dict[str, float], skid: bool) -> list[dict[str, Any]]:
    out = []
    for key, label, ptol, wtol in (("radius_left_m", "wheel radius left", "radius_pass_rel", "radius_warn_rel"),
                                   ("radius_right_m", "wheel radius right", "radius_pass_rel", "radius_warn_rel"),
                                   ("track_m", "effective track" if skid else "track", "track_pass_rel",
                                    "track_warn_rel")):
        err = m[key] / f[key] - 1.0
        st = _status(abs(err), tol[ptol], tol[wtol])
        hint = ""
        if key == "track_m" and st != "PASS":
            hint = f"; the drive turns with {f[key] * 1000:.1f} mm: pass track {m[key]:.4f} m as the " + \
                   ("effective track override" if skid else "track override, or fix the file")
        out.append(_check(key.removesuffix("_m"), st, f[key], m[key], err, tol[ptol],
                          f"{label} file {f[key] * 1000:.2f} mm, measured {m[key] * 1000:.2f} mm "
                          f"({err * 100:+.2f}%, PASS within {tol[ptol] * 100:g}%, WARN within "
                          f"{tol[wtol] * 100:g}%){hint}"))
    d = m["drift_deg_per_min"]
    st = _status(abs(d), tol["drift_pass_deg_per_min"], tol["drift_warn_deg_per_min"])
    out.append(_check("drift", st, 0.0, d, d, tol["drift_pass_deg_per_min"],
                      f"straight-line yaw drift {d:+.3f} deg/min (PASS below {tol['drift_pass_deg_per_min']:g}, "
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


def shipped_names() -> list[str]:
    """The shipped robots' names (for the CLI's help)."""
    return list(shipped_robots())
