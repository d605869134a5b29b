"""Calibration figures: what the file says and what the driven segments make of it.

:func:`file_figures` gives the spec's radii, track and largest turn per control period;
:func:`derive` turns the segments :mod:`robots.calibration_drive` recorded (wheel rotation,
heading change, axle-midpoint travel, per robot) into the measured figures of
:func:`robots.calibrate.calibrate`: effective radii and track by least squares, the straight
run's yaw drift (deg/min) and lateral drift, the speed ratio, the turn gains and the largest
turn per period achieved. The robots' figures are averaged, except the drifts, which are the
worst robot's (signed drifts of two robots may cancel). :func:`plain` makes any of it JSON-safe.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .spec import RobotSpec

__all__ = ["derive", "drive_track", "file_figures", "plain", "side_radii"]


def side_radii(spec: RobotSpec) -> tuple[float, float]:
    """Left and right wheel radii the drive converts with (``RobotSpec.wheel_radii``; one radius
    for both sides on a spec without per-side fields)."""
    radii = getattr(spec, "wheel_radii", None)
    if radii and all(radii):
        return float(radii[0]), float(radii[1])
    return float(spec.wheel_radius), float(spec.wheel_radius)


def drive_track(spec: RobotSpec) -> float:
    """The track the drive converts turns with (``effective_track_m``, else the geometric one)."""
    eff = getattr(spec, "effective_track_m", None)
    return float(eff) if eff else float(spec.track)


def file_figures(spec: RobotSpec, v: float, dt: float) -> dict[str, Any]:
    """The figures the file (and its overrides) give the drive: radii, track, largest turn per period."""
    rl, rr = side_radii(spec)
    return {"radius_m": 0.5 * (rl + rr), "radius_left_m": rl, "radius_right_m": rr,
            "track_m": drive_track(spec), "geometric_track_m": float(spec.track),
            "effective_track_m": drive_track(spec),
            "max_turn_per_period_deg": math.degrees(spec.max_turn_per_period(v, dt)),
            "max_wheel_speed": float(spec.max_wheel_speed), "max_speed": float(spec.max_speed)}



def derive(segs: list[dict[str, Any]], skid: bool, v: float, dt: float) -> dict[str, Any]:
    """Radii, track, drift, speed ratio and turn gains from the segments, per robot then mean.

    ``segs`` are :func:`robots.calibration_drive.measure_segments`' records, the straight run
    first; ``skid``: one radius for both sides (taken from the straight run). Returns the
    measured figures (JSON-safe), with ``per_robot``, ``spread`` and the ``segments``."""
    with np.errstate(all="ignore"):  # a robot that does not drive gives zeros: inf / nan, reported as None
        per = [_robot_figures(segs, i, skid, v, dt) for i in range(len(segs[0]["ds"]))]
        return plain(_combine(per, segs))


def _radii_and_track(segs: list[dict[str, Any]], i: int, skid: bool):
    """(left radius, right radius, straight-run radius, 1 / track) of robot ``i``: the track from
    the turns given the radii, the radii from the straight run given the track, four times."""
    L = np.array([s["phi_left"][i] for s in segs])
    R = np.array([s["phi_right"][i] for s in segs])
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
    return rl, rr, r_straight, inv_b


def _robot_figures(segs: list[dict[str, Any]], i: int, skid: bool, v: float, dt: float) -> dict[str, Any]:
    """The measured figures of robot ``i`` alone."""
    rl, rr, r_straight, inv_b = _radii_and_track(segs, i, skid)
    st = segs[0]
    spins = [s for s in segs if s["kind"] == "spin"]
    # the axle midpoint's travel per radian of spin: where the turns are centred (0 = on the axle midpoint)
    # (NaN when no spin turned at all: a robot that does not move has no centre, and NumPy would warn)
    per_spin = [s["ds"][i] / s["dtheta"][i] for s in spins if s["dtheta"][i]]
    centre = float(np.mean(per_spin)) if per_spin else (float("nan") if spins else 0.0)
    straight_min = st["seconds"] / 60.0
    gains = {s["name"]: s["dtheta"][i] / s["planned_turn"] for s in segs
             if s["kind"] != "straight" and abs(s["planned_turn"]) > 0}
    arcs = [s for s in segs if s["kind"] == "arc"]
    arc_gain = np.float64(sum(abs(s["dtheta"][i]) for s in arcs)) / np.float64(sum(abs(s["planned_turn"])
                                                                                  for s in arcs))
    full = [s for s in arcs if s["fraction"] == max(a["fraction"] for a in arcs)]
    max_turn = np.mean([abs(s["dtheta"][i]) / (s["seconds"] / dt) for s in full])
    return {"radius_left_m": float(rl), "radius_right_m": float(rr), "radius_m": float(0.5 * (rl + rr)),
            "radius_straight_m": float(r_straight), "track_m": 1.0 / inv_b,
            "spin_centre_offset_m": float(centre),
            "drift_deg_per_min": math.degrees(st["dtheta"][i]) / straight_min,
            "lateral_drift_m": float(st["lateral"][i]), "straight_distance_m": float(st["ds"][i]),
            "speed_ratio": st["ds"][i] / (v * st["seconds"]), "turn_gain": arc_gain,
            "turn_gain_by_segment": gains, "max_turn_per_period_deg": math.degrees(max_turn)}


def _combine(per: list[dict[str, Any]], segs: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over the robots, but the drifts of the worse one (signed drifts of two robots may
    cancel), each figure's spread over the robots, the robots' own figures and the segments."""
    keys = [k for k in per[0] if k != "turn_gain_by_segment"]
    out: dict[str, Any] = {k: float(np.mean([p[k] for p in per])) for k in keys}
    for k in ("drift_deg_per_min", "lateral_drift_m"):
        out[k] = float(max((p[k] for p in per), key=abs))
    out["turn_gain_by_segment"] = {name: float(np.mean([p["turn_gain_by_segment"][name] for p in per]))
                                   for name in per[0]["turn_gain_by_segment"]}
    out["spread"] = {k: float(max(p[k] for p in per) - min(p[k] for p in per)) for k in keys}
    out["per_robot"] = per
    out["segments"] = segs
    return out


def plain(x):
    """JSON-safe plain data (numpy scalars and tuples converted; non-finite floats become None)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x
