"""The robot's calibration as a validation uses it: the cached run, the solver settings it chose,
the track it measured (:mod:`robots.calibrate`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from robots.physics import PhysicsConfig
from robots.spec import RobotSpec, load_robot


def robot_calibration(robot: str | Path | RobotSpec, overrides: dict, physics: PhysicsConfig, v: float, dt: float,
                      allow_missing_collision: bool = False) -> dict | None:
    """The robot's calibration (cached by robots.calibrate), as {verdict, lines, result}; None when
    this tree has no robots.calibrate."""
    try:
        from robots.calibrate import calibrate  # noqa: PLC0415
    except ImportError:
        return None
    robot = load_robot(robot, **overrides) if overrides else robot
    res = calibrate(robot, physics=physics, v=v, dt=dt, cache=True, allow_missing_collision=allow_missing_collision)
    d = res.to_dict() if hasattr(res, "to_dict") else dict(res)
    verdict = str(d.get("verdict", getattr(res, "verdict", "")) or "").upper()
    lines = getattr(res, "lines", None)
    lines = lines() if callable(lines) else lines
    if not lines:
        lines = [x.get("line") if isinstance(x, dict) else str(x) for x in d.get("verdicts", d.get("lines", []))]
    return {"verdict": verdict, "lines": [str(x) for x in lines if x], "result": d}


def calibrated_physics(calib: dict | None, physics: PhysicsConfig, notes: dict) -> PhysicsConfig:
    """The physics the runs use: the calibration's solver settings when it raised them (said in ``notes``)."""
    solver = ((calib or {}).get("result") or {}).get("solver") or {}
    chosen = solver.get("chosen") or {}
    if not solver.get("raised") or not chosen:
        return physics
    new = dataclasses.replace(physics, solver_iterations=int(chosen["solver_iterations"]),
                              solver_residual_threshold=float(chosen["solver_residual_threshold"]))
    if new != physics:
        notes["solver"] = (f"the runs use the solver settings calibration chose: {solver.get('line') or chosen}")
    return new


def measured_track(calib: dict | None) -> float | None:
    """The track a calibration measured (the effective one for skid steer), metres, or None."""
    res = (calib or {}).get("result") or {}
    for key in ("effective_track_m", "track_m"):
        val = res.get(key)
        if isinstance(val, dict) and isinstance(val.get("measured"), (int, float)) and val["measured"] > 0:
            return float(val["measured"])
    return None


__all__ = ["robot_calibration", "calibrated_physics", "measured_track"]
