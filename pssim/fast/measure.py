"""The rollout's per-step group metrics in one pass (numba): docs/model.md sections 8, 9 and 11.

:func:`measure_step` is the compiled form of :func:`pssim.model.polarization`,
:func:`pssim.model.elongation` (the box along the centroid's displacement since the last
step, or the mean heading when there is none or it is zero) and the arrival and path
bookkeeping of :func:`pssim.rollout.rollout`; tested against the model in
``tests/test_fast_equivalence.py``.

:func:`order_step` is the compiled :func:`pssim.model.longitudinal_order` (section 15) with the
mean distance of the agents from the target beside it (the arithmetic is
:func:`order_from_nearest`); its nearest neighbours come from a brute-force scan (O(N^2),
about 2,500 pair distances per step at N = 50) up to :data:`pssim.fast.knn.GRID_THRESHOLD`
agents and from the grid kNN (:func:`pssim.fast.knn.knn_grid`, k = 1, the same neighbour)
above; tested against the model in ``tests/test_queue_measures.py``. The fused frozen rollout
(:mod:`pssim.fast.rollout`) takes the nearest from the k-nearest sets it already has (the
nearest is among them) and calls :func:`order_from_nearest`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .knn import knn_grid

@njit(cache=True, inline="always")
def norm2(x, y):
    """The length sqrt(x*x + y*y) of a 2-vector: the per-agent lengths of the metrics (path
    steps, distances to the target and to the nearest neighbour, heading norms).

    Within about an ulp of ``math.hypot`` (the model's ``np.hypot``; agreement to 1e-12 is tested)
    and without its range scaling, which no position or heading of a rollout needs. libm's
    hypot decides its scaling and argument order by data-dependent branches that the
    rollout's vectors mispredict: on the development machine four hypots per agent cost about
    40 ns per agent-step, as much as the kNN, percept and move of a step together.
    """
    return math.sqrt(x * x + y * y)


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
            path[j] += norm2(p[j, 0] - prev_p[j, 0], p[j, 1] - prev_p[j, 1])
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


@njit(cache=True)
def order_step(p, h, tx, ty, use_grid, nn, out):
    """out = [longitudinal order, mean |p_i - target|] of one step (docs/model.md section 15).

    Longitudinal order: the mean over agents of |cos| between the heading and the direction to
    the nearest other agent (ties to the lower index), agents with a zero heading or a neighbour
    at their own position left out; NaN when none is left (N < 2). ``nn`` (N, 1) int64 receives
    the nearest neighbours: by brute force, or by :func:`pssim.fast.knn.knn_grid` with ``use_grid``.
    The order itself is :func:`order_from_nearest`.
    """
    n = p.shape[0]
    if n >= 2:
        if use_grid:
            knn_grid(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), 1, nn, np.empty((1, 1)), False)
        else:
            for i in range(n):
                xi = p[i, 0]
                yi = p[i, 1]
                best = math.inf
                bj = 0
                for j in range(n):
                    if j == i:
                        continue
                    dx = p[j, 0] - xi
                    dy = p[j, 1] - yi
                    d2 = dx * dx + dy * dy
                    if d2 < best:  # strict: ties keep the lower index
                        best = d2
                        bj = j
                nn[i, 0] = bj
    order_from_nearest(p, h, tx, ty, nn, out)


@njit(cache=True)
def order_from_nearest(p, h, tx, ty, nn, out):
    """:func:`order_step` given each agent's nearest other agent ``nn`` (N, 1) (read if N >= 2):
    out = [longitudinal order, mean |p_i - target|]. The fused frozen rollout
    (:mod:`pssim.fast.rollout`) calls it with the nearest taken from its kNN sets."""
    n = p.shape[0]
    dsum = 0.0
    for i in range(n):
        dsum += norm2(p[i, 0] - tx, p[i, 1] - ty)
    out[1] = dsum / n if n > 0 else math.nan
    if n < 2:
        out[0] = math.nan
        return
    s = 0.0
    cnt = 0
    for i in range(n):
        j = nn[i, 0]
        rx = p[j, 0] - p[i, 0]
        ry = p[j, 1] - p[i, 1]
        rn = norm2(rx, ry)
        hn = norm2(h[i, 0], h[i, 1])
        if rn > 0 and hn > 0:
            s += abs(h[i, 0] * rx + h[i, 1] * ry) / (hn * rn)
            cnt += 1
    out[0] = s / cnt if cnt > 0 else math.nan
