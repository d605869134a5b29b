"""Steering to wheels: one heading change per control period as left/right wheel speeds.

A command is a heading change ``dtheta`` (radians, + = left / counter-clockwise) over the
control period ``T`` at forward speed ``v``: ``omega = dtheta / T`` and the wheel angular
speeds are ``w_left = (v - omega * b / 2) / r`` and ``w_right = (v + omega * b / 2) / r``
(track b, wheel radius r). A left turn speeds up the right wheel.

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
def _wheel_speeds_into(v, dtheta, T, wheel_radius, track, max_wheel_speed, clip, wl, wr, saturated, planned):
    """The numpy formulas of :func:`wheel_speeds` element by element (same operations in the
    same order, so bit-identical), written into preallocated (N,) arrays; scalar ``v``."""
    n = dtheta.shape[0]
    limit = max_wheel_speed * (1 + 1e-12)
    any_sat = False
    for i in range(n):
        omega = dtheta[i] / T
        half = 0.5 * omega * track
        a = (v - half) / wheel_radius
        b = (v + half) / wheel_radius
        aa = abs(a)
        ab = abs(b)
        peak = aa if (aa > ab or aa != aa) else ab  # np.maximum: NaN propagates
        s = peak > limit
        saturated[i] = s
        any_sat |= s
        wl[i] = a
        wr[i] = b
        if s and not clip:
            scale = max_wheel_speed / (peak if peak > 0 else 1.0)
            wl[i] = a * scale
            wr[i] = b * scale
    if any_sat and clip:  # np.clip applies to every wheel once any is saturated
        lo = -max_wheel_speed
        for i in range(n):
            a = wl[i]
            b = wr[i]
            wl[i] = lo if a < lo else (max_wheel_speed if a > max_wheel_speed else a)
            wr[i] = lo if b < lo else (max_wheel_speed if b > max_wheel_speed else b)
    for i in range(n):
        planned[i] = (wr[i] - wl[i]) * wheel_radius / track * T
    return any_sat


def wheel_speeds(v: float | np.ndarray, dtheta: np.ndarray, T: float, wheel_radius: float, track: float,
                 max_wheel_speed: float = np.inf, mode: str = "curvature"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wheel angular speeds for a heading change per period, saturated at the wheel limit.

    Args:
        v: forward speed (m/s), scalar or per robot.
        dtheta: (N,) heading changes over the period, radians, + = left.
        T: control period, s.
        wheel_radius, track: metres.
        max_wheel_speed: rad/s (inf = no limit).
        mode: ``"curvature"`` or ``"clip"`` (see the module docstring).

    Returns:
        (w_left, w_right, saturated, planned_dtheta): wheel speeds in rad/s (positive = forward),
        a boolean mask of the commands that hit the limit, and the heading change the
        saturated wheel speeds give over T (ideal kinematics).
    """
    if mode not in SATURATION_MODES:
        raise ValueError(f"saturation mode must be one of {SATURATION_MODES}, got {mode!r}")
    dtheta = np.asarray(dtheta, dtype=np.float64)
    if dtheta.ndim == 1 and np.ndim(v) == 0:
        n = dtheta.shape[0]
        wl, wr, planned = np.empty(n), np.empty(n), np.empty(n)
        saturated = np.empty(n, dtype=np.bool_)
        _wheel_speeds_into(float(v), dtheta, float(T), float(wheel_radius), float(track), float(max_wheel_speed),
                           mode == "clip", wl, wr, saturated, planned)
        return wl, wr, saturated, planned
    omega = dtheta / T
    half = 0.5 * omega * track
    wl = (v - half) / wheel_radius
    wr = (v + half) / wheel_radius
    peak = np.maximum(np.abs(wl), np.abs(wr))
    saturated = peak > max_wheel_speed * (1 + 1e-12)
    if np.any(saturated):
        if mode == "curvature":
            scale = np.where(saturated, max_wheel_speed / np.where(peak > 0, peak, 1.0), 1.0)
            wl = wl * scale
            wr = wr * scale
        else:
            wl = np.clip(wl, -max_wheel_speed, max_wheel_speed)
            wr = np.clip(wr, -max_wheel_speed, max_wheel_speed)
    planned = (wr - wl) * wheel_radius / track * T
    return wl, wr, saturated, planned


def body_motion(w_left: np.ndarray, w_right: np.ndarray, wheel_radius: float, track: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and yaw rate (rad/s) of ideal wheels: the inverse of the conversion."""
    v = 0.5 * (w_left + w_right) * wheel_radius
    omega = (w_right - w_left) * wheel_radius / track
    return v, omega
