"""Steering to wheels: one heading change per control period as left/right wheel speeds.

A command is a heading change ``turn_rad`` (radians, + = left / counter-clockwise) over the
control period ``T`` at forward speed ``v``: ``omega = turn_rad / T`` and the wheel angular
speeds are ``w_left = (v - omega * b / 2) / r_left`` and ``w_right = (v + omega * b / 2) / r_right``
(track b, each side's own wheel radius: a robot whose wheels differ by 0.5 mm still drives
straight when told to). A left turn speeds up the right wheel.

Saturation at the wheel speed limit ``w_max`` is honest (the robot's real limit is kept) and
comes in two documented modes:

- ``"curvature"`` (default): both wheels are scaled by the same factor so that the faster one
  sits at the limit. The path keeps the commanded curvature omega / v; the robot slows down
  and turns less per period.
- ``"clip"``: each wheel is clipped to [-w_max, w_max] on its own. The slower wheel keeps its
  speed, so the turn is smaller and the curvature changes.

Either way the achieved (planned) turn is returned, so that a caller can report how often
and by how much commands were infeasible.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SATURATION_MODES = ("curvature", "clip")


@njit(cache=True)
def wheel_speeds_into(v, turn_rad, T, r_left, r_right, track, max_wheel_speed, clip, wl, wr, saturated, planned):
    """:func:`wheel_speeds` into preallocated (N,) arrays (v: (N,) speeds; r_left, r_right: the
    sides' wheel radii). The world calls it every control period; a numba loop costs a few
    microseconds where a dozen numpy calls on (N,) arrays cost about 15."""
    n = turn_rad.shape[0]
    limit = max_wheel_speed * (1 + 1e-12)
    for i in range(n):
        omega = turn_rad[i] / T
        half = 0.5 * omega * track
        a = (v[i] - half) / r_left
        b = (v[i] + half) / r_right
        peak = max(abs(a), abs(b))
        s = peak > limit
        saturated[i] = s
        if clip:
            a = min(max(a, -max_wheel_speed), max_wheel_speed)
            b = min(max(b, -max_wheel_speed), max_wheel_speed)
        elif s:
            scale = max_wheel_speed / (peak if peak > 0 else 1.0)
            a = a * scale
            b = b * scale
        wl[i] = a
        wr[i] = b
        planned[i] = (b * r_right - a * r_left) / track * T


def _radii(wheel_radius) -> tuple[float, float]:
    """(left, right) from one radius or a (left, right) pair."""
    if np.ndim(wheel_radius) == 0:
        return float(wheel_radius), float(wheel_radius)
    left, right = wheel_radius
    return float(left), float(right)


def wheel_speeds(v: float | np.ndarray, turn_rad: np.ndarray, T: float, wheel_radius, track: float,
                 max_wheel_speed: float = np.inf, mode: str = "curvature"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wheel angular speeds for a heading change per period, saturated at the wheel limit.

    Args:
        v: forward speed (m/s), scalar or one per command.
        turn_rad: heading changes over the period, radians, + = left (any shape).
        T: control period, s.
        wheel_radius: metres, one for both sides or a (left, right) pair (``spec.wheel_radii``).
        track: metres (``spec.effective_track_m``).
        max_wheel_speed: rad/s (inf = no limit).
        mode: ``"curvature"`` or ``"clip"`` (see the module docstring).

    Returns:
        (w_left, w_right, saturated, planned_turn_rad), each shaped like ``turn_rad``: wheel
        speeds in rad/s (positive = forward), a boolean mask of the commands that hit the
        limit, and the heading change (radians) the saturated wheel speeds give over T (ideal
        kinematics).
    """
    if mode not in SATURATION_MODES:
        raise ValueError(f"saturation mode must be one of {SATURATION_MODES}, got {mode!r}")
    turn_rad = np.asarray(turn_rad, dtype=np.float64)
    shape = turn_rad.shape
    flat = np.ascontiguousarray(turn_rad.reshape(-1))
    speed = np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), shape).reshape(-1))
    n = flat.shape[0]
    wl, wr, planned = np.empty(n), np.empty(n), np.empty(n)
    saturated = np.empty(n, dtype=np.bool_)
    r_left, r_right = _radii(wheel_radius)
    wheel_speeds_into(speed, flat, float(T), r_left, r_right, float(track), float(max_wheel_speed),
                      mode == "clip", wl, wr, saturated, planned)
    return wl.reshape(shape), wr.reshape(shape), saturated.reshape(shape), planned.reshape(shape)


def body_motion(w_left: np.ndarray, w_right: np.ndarray, wheel_radius, track: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and yaw rate (rad/s) of ideal wheels: the inverse of the conversion
    (``wheel_radius``: one radius or a (left, right) pair)."""
    r_left, r_right = _radii(wheel_radius)
    v = 0.5 * (w_left * r_left + w_right * r_right)
    omega = (w_right * r_right - w_left * r_left) / track
    return v, omega
