"""The rollout's per-step group metrics in one pass (numba): docs/model.md sections 8, 9 and 11.

:func:`measure_step` is the compiled form of :func:`pssim.model.polarization`,
:func:`pssim.model.elongation` (the box along the centroid's displacement since the last
step, or the mean heading when there is none or it is zero) and the arrival and path
bookkeeping of :func:`pssim.rollout.rollout`; tested against the model in
``tests/test_fast_equivalence.py``.
"""

from __future__ import annotations

import math

from numba import njit

_SIG = ("void(float64[:, ::1], float64[:, ::1], float64, float64, float64, float64, boolean, "
        "float64[:, ::1], boolean, int64[::1], float64[::1], float64[::1], int64, float64, float64, float64[::1])")


@njit(_SIG, cache=True)
def measure_step(p, h, tx, ty, prev_cx, prev_cy, has_prev, prev_p, has_prev_p, arrival, path, path_at_arrival,
                 i, arrival_r2, eps, out):
    """Metrics of step i of a rollout: out = [centroid x, y, polarization, elongation, |target - centroid|].

    Adds |p - prev_p| to each agent's path (if has_prev_p) and marks agents within the
    arrival radius that had not arrived (arrival step i, path so far).
    """
    n = p.shape[0]
    sx = 0.0
    sy = 0.0
    hx = 0.0
    hy = 0.0
    ux = 0.0
    uy = 0.0
    for j in range(n):
        if has_prev_p:
            path[j] += math.hypot(p[j, 0] - prev_p[j, 0], p[j, 1] - prev_p[j, 1])
        sx += p[j, 0]
        sy += p[j, 1]
        a = h[j, 0]
        b = h[j, 1]
        hx += a
        hy += b
        norm = math.sqrt(a * a + b * b)
        if norm == 0:
            norm = 1.0
        ux += a / norm
        uy += b / norm
        wx = p[j, 0] - tx
        wy = p[j, 1] - ty
        if wx * wx + wy * wy <= arrival_r2 and arrival[j] < 0:
            arrival[j] = i
            path_at_arrival[j] = path[j]
    cx = sx / n
    cy = sy / n
    # direction of motion: the centroid's step, else the mean heading
    dx = cx - prev_cx if has_prev else hx / n
    dy = cy - prev_cy if has_prev else hy / n
    if dx == 0.0 and dy == 0.0:
        dx = hx / n
        dy = hy / n
    nd = math.hypot(dx, dy)
    if nd == 0.0 or nd != nd:
        dx, dy = 1.0, 0.0
    else:
        dx /= nd
        dy /= nd
    amin = math.inf
    amax = -math.inf
    bmin = math.inf
    bmax = -math.inf
    bad = False
    for j in range(n):
        a = p[j, 0] * dx + p[j, 1] * dy
        b = -p[j, 0] * dy + p[j, 1] * dx
        bad |= (a != a) | (b != b)
        amin = min(amin, a)
        amax = max(amax, a)
        bmin = min(bmin, b)
        bmax = max(bmax, b)
    width = bmax - bmin
    out[0] = cx
    out[1] = cy
    out[2] = math.sqrt((ux / n) ** 2 + (uy / n) ** 2)
    out[3] = math.nan if bad else (amax - amin) / (width if width > eps else eps)
    out[4] = math.hypot(tx - cx, ty - cy)
