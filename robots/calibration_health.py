"""Calibration health checks: whether the measured figures mean anything at all.

Read from the segments :mod:`robots.calibration_drive` recorded: the collision geometry is all
there (:mod:`robots.prepare` found every mesh), every wheel is on the ground (its share of the
weight on the straight run), the body stays upright, the wheels turn through their commanded
angle and the robot moves (distance on the straight run, heading change on the spins). Each
line (:func:`robots.calibration_judge.check`) carries a ``cause``, a plain sentence;
:func:`diagnosis` picks the sentence the calibration reports.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .calibration_judge import check
from .physics import PhysicsConfig
from .spec import RobotSpec

__all__ = ["diagnosis", "health_checks"]


def health_checks(m: dict[str, Any], spec: RobotSpec, physics: PhysicsConfig, tol: dict[str, float],
                  missing: list[dict[str, Any]], allow_missing: bool) -> list[dict[str, Any]]:
    """Whether the measurement means anything: collision geometry present, every wheel on the
    ground, the body upright, the wheels turning through their commanded angle, the robot moving.
    Each line has a ``cause`` (a plain sentence). Sets ``m["health"]`` (the figures judged)."""
    out = [_collision_line(missing, allow_missing)] if missing else []
    segs = m["segments"]
    names = m.get("wheels") or [f"wheel {k}" for k in range(len(segs[0]["wheel_load_share"][0]))]
    line, lo, total = _wheels_on_ground(segs[0], names, tol)
    out.append(line)
    line, tilt = _upright(segs, physics, tol)
    out.append(line)
    line, ratio_at = _follow(segs, spec, tol)
    out.append(line)
    line, dist, spin = _moving(segs, spec, tol)
    out.append(line)
    m["health"] = {"wheel_load_share_min": lo, "wheel_load_total_min": total, "tilt_max_deg": tilt,
                   "follow_worst": ratio_at, "distance_ratio_min": dist, "spin_ratio_min": spin}
    return out


def _collision_line(missing: list[dict[str, Any]], allow_missing: bool) -> dict[str, Any]:
    """FAIL (WARN with ``allow_missing``): the collision meshes that were not found."""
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
    c = check("collision_geometry", st, None, len(missing), None, None, line)
    c["cause"] = "collision geometry missing"
    return c


def _wheels_on_ground(st_seg: dict[str, Any], names: list[str], tol: dict[str, float]):
    """Wheels on the ground: mean normal force on the straight run, as a share of the weight.
    Returns (line, the smallest wheel's share, the smallest total share)."""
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
    line = dict(check("wheels_on_ground", status, even, lo, None, tol["wheel_load_fail_share"], cause), cause=cause)
    return line, lo, total


def _upright(segs: list[dict[str, Any]], physics: PhysicsConfig, tol: dict[str, float]):
    """Upright: the largest tilt of the body z axis over every segment. Returns (line, tilt in deg)."""
    up = min(min(sg["up_min"]) for sg in segs)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, up))))
    if tilt > physics.tip_angle_deg:
        status, cause = "FAIL", f"tipped: the body leaned {tilt:.0f} deg from upright (limit {physics.tip_angle_deg:g})"
    elif tilt > tol["tilt_warn_deg"]:
        status, cause = "WARN", f"the body leaned {tilt:.1f} deg from upright (WARN above {tol['tilt_warn_deg']:g})"
    else:
        status, cause = "PASS", f"upright: the body leaned at most {tilt:.1f} deg"
    return dict(check("upright", status, 0.0, tilt, None, physics.tip_angle_deg, cause), cause=cause), tilt


def _follow(segs: list[dict[str, Any]], spec: RobotSpec, tol: dict[str, float]):
    """Wheels follow their commands: turned angle / commanded angle, per side and segment (the
    error over the faster side's commanded angle: an inner wheel commanded almost nothing on a
    tight arc gives no meaningful ratio of its own). Returns (line, the worst ratio)."""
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
    skid = " (skid steer: too little torque to skid the wheels sideways; raise it with --max-effort)" \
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
    line = dict(check("wheels_follow_commands", status, 1.0, ratio_at, ratio_at - 1, tol["follow_pass_rel"], cause),
                cause=cause)
    return line, ratio_at


def _moving(segs: list[dict[str, Any]], spec: RobotSpec, tol: dict[str, float]):
    """Moving at all: distance on the straight run, heading change on the spins. Returns (line,
    the smallest distance ratio, the smallest spin ratio)."""
    st_seg = segs[0]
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
    line = dict(check("moving", status, 1.0, min(dist, spin), None, tol["moving_min_ratio"], cause), cause=cause)
    return line, dist, spin


def diagnosis(health: list[dict[str, Any]], m: dict[str, Any], spec: RobotSpec, ok: bool) -> str:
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

