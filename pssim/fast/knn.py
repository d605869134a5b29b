"""k nearest neighbours for the fast path: the same sets as :func:`pssim.model.knn_indices`.

The k nearest *other* agents by squared distance ``dx*dx + dy*dy``, ties to the lower index,
each set sorted by ascending index. Two methods give identical sets: brute force
(:func:`knn_brute_all`, O(N^2) per step, fastest for the paper's N = 50; compiled C,
``pssim/fast/_cknn.c``, called from numba by name) and a uniform grid (:func:`knn_grid_all`,
numba, about two agents per cell, O(N) per step at a fixed density) used above
``GRID_THRESHOLD`` agents.

Inside an episode both reuse the previous step's neighbour sets: the largest current
distance to last step's k neighbours bounds the k-th distance from above, so only agents
within it are candidates (exact, not an approximation). When exactly k agents are within
it the set is unchanged; otherwise the candidates are ranked (brute force) or selected by
insertion (grid). On AVX2 the brute force runs 4 agents per register (``_cknn.c``'s "avx2"
path: the bound checked per group of 4, a branch-free insertion across agents where sets
changed; docs/speed.md).

float32 positions (the agent config's ``precision``): the brute force runs the compiled kernel's
float32 entry (``pssim_knn_brute_f32``: squared distances in float32, each operation rounded to
float32, ties to the lower index; on AVX2 8 agents per register), so its sets are those of the
float32 distances, which may differ from the model's float64 ones where two distances are
within float32 rounding. The grid copies the positions into float64 scratch (exactly) and runs
its float64 kernel: above ``GRID_THRESHOLD`` float32 runs use the float64 sets of the float32
positions. A float32 kNN in numba was measured and not kept (docs/speed.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .cknn import c_entry, knn_brute_c, knn_brute_c_f32, knn_ws_c, ptr, ws_size

#: grid kNN above this many agents in "auto" mode
GRID_THRESHOLD = 400

# ----------------------------------------------------------------------------------------
# k nearest neighbours
#
# Numba passes arrays to a non-inlined call with reference counting (atomic increments),
# which costs more than the work in these loops: every per-agent loop below is written out
# in one function body, with helpers taking scalars only.
# ----------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def knn_brute_all(px, py, k, nbrs, have_prev, ws, nd2, want_d2):
    """Brute-force kNN of every agent into nbrs (N, k), ascending index; in place. With
    ``want_d2`` also each neighbour's squared distance into nd2 (N, k) (the range test of a
    range-and-bearing percept, :mod:`pssim.fast.sense`; the kNN computes them anyway).

    The compiled kernel ``pssim_knn_brute`` (``pssim/fast/_cknn.c``, the one implementation):
    with ``have_prev`` the rows of nbrs hold last step's sets, whose largest current squared
    distance bounds the k-th smallest from above, so only agents within it are candidates
    (exact). Ties go to the lower index. ``ws`` is its workspace (at least
    ``pssim_knn_ws_size(n, k)`` doubles, the ``row`` of :func:`knn_workspace`; a smaller one is
    replaced by a new one). float32 positions run the kernel's float32 entry
    (``pssim_knn_brute_f32``: float32 squared distances), chosen when numba compiles the caller;
    ws and nd2 are float64 either way (nd2 then holds the float32 distances, exactly).
    """
    ws = _brute_checked(px, py, nbrs, nd2, want_d2, k, ws)
    knn_brute_raw(px, py, k, nbrs, have_prev, ws, nd2, want_d2)


@njit(cache=True, inline="always")
def knn_brute_raw(px, py, k, nbrs, have_prev, ws, nd2, want_d2):
    """:func:`knn_brute_all` without its checks, for the fused loops, which check their arrays
    once per call: C-contiguous px, py, nbrs (and nd2 with ``want_d2``), ws of at least
    ``pssim_knn_ws_size(n, k)`` doubles (a check's branch inside the loop kept numba from pruning
    the reference counting of every array passed, docs/speed.md)."""
    # the kernel writes nd2 only with want_d2 (so a (1, 1) placeholder is fine without it)
    _brute_c(px.shape[0], k, px, py, nbrs, 1 if have_prev else 0, ws, nd2, 1 if want_d2 else 0)


def _brute_c(n, k, px, py, nbrs, hp, ws, nd2, wd):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (knn_brute_raw)")


@overload(_brute_c, inline="always")
def _brute_c_impl(n, k, px, py, nbrs, hp, ws, nd2, wd):
    fn, _ = c_entry(px, knn_brute_c, knn_brute_c_f32)
    return lambda n, k, px, py, nbrs, hp, ws, nd2, wd: fn(n, k, ptr(px), ptr(py), ptr(nbrs), hp, ptr(ws), ptr(nd2), wd)


@njit(cache=True, inline="always")
def _brute_checked(px, py, nbrs, nd2, want_d2, k, ws):
    """The kernel's preconditions: C-contiguous arrays and a workspace of pssim_knn_ws_size
    doubles (a smaller one is replaced by a new one, returned)."""
    if not (px.flags.c_contiguous and py.flags.c_contiguous and nbrs.flags.c_contiguous
            and (nd2.flags.c_contiguous or not want_d2)):
        raise ValueError("knn_brute_all: px, py, nbrs and nd2 must be C-contiguous")
    need = knn_ws_c(px.shape[0], k)
    return ws if ws.shape[0] >= need else np.empty(need)


@njit(cache=True)
def knn_brute(px, py, k, out, nd2, want_d2):
    """k nearest other agents of every agent by brute force; out (N, k) int64, ascending index
    (and their squared distances into nd2 (N, k) with ``want_d2``)."""
    n = px.shape[0]
    knn_brute_all(px, py, k, out, False, np.empty(knn_ws_c(n, k)), nd2, want_d2)


@njit(cache=True)
def replay_brute(xs, ys, k, nbrs, ws, nd2, want_d2):
    """The brute-force kNN along a recorded trajectory xs, ys (steps, N), each step warm from the
    last (as an episode calls it); nbrs (N, k) ends with the last step's sets. For timing the kNN
    alone (:func:`pssim.bench.knn_path_rates`)."""
    for t in range(xs.shape[0]):
        knn_brute_all(xs[t], ys[t], k, nbrs, t > 0, ws, nd2, want_d2)


@njit(cache=True)
def _build_grid(px, py, per_cell, cell_of, items, start_buf, xs, ys):
    """Uniform grid over the bounding box with about ``per_cell`` agents per cell.

    Returns (xmin, ymin, inv_cs, cs, nx, ny, start); ``start`` (nx*ny+1) indexes ``items``
    (N), whose entries per cell are in ascending agent index, and xs/ys (N), the coordinates
    in the same order. ``start_buf`` is reused when large enough.
    """
    n = px.shape[0]
    xmin = px[0]
    xmax = px[0]
    ymin = py[0]
    ymax = py[0]
    for i in range(1, n):
        x = px[i]
        y = py[i]
        xmin = x if x < xmin else xmin
        xmax = x if x > xmax else xmax
        ymin = y if y < ymin else ymin
        ymax = y if y > ymax else ymax
    wx = xmax - xmin
    wy = ymax - ymin
    big = wx if wx > wy else wy
    if big <= 0.0:
        big = 1.0
    area = max(wx, big * 1e-3) * max(wy, big * 1e-3)
    cs = math.sqrt(area * per_cell / n)
    max_cells = 4 * n + 16
    while True:
        nx = int(wx / cs) + 1
        ny = int(wy / cs) + 1
        if nx * ny <= max_cells:
            break
        cs *= 1.25
    inv = 1.0 / cs
    ncell = nx * ny
    start = start_buf if start_buf.shape[0] >= ncell + 1 else np.empty(ncell + 1, dtype=np.int64)
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        cx = int((px[i] - xmin) * inv)
        cy = int((py[i] - ymin) * inv)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
        c = cy * nx + cx
        cell_of[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    # fill (uses start[c] as cursor, then shifts back)
    for i in range(n):
        c = cell_of[i]
        q = start[c]
        items[q] = i
        xs[q] = px[i]
        ys[q] = py[i]
        start[c] = q + 1
    for c in range(ncell, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    return xmin, ymin, inv, cs, nx, ny, start


@njit(cache=True, inline="always")
def knn_grid_all(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2):
    """Grid kNN of every agent (see :func:`knn_grid_f64`). float32 positions are first copied
    into the last 2N doubles of ``bd`` (:func:`knn_workspace` with ``np.float32``)."""
    _grid_by_dtype(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2)


def _grid_by_dtype(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2,
                   want_d2):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (knn_grid_all)")


@overload(_grid_by_dtype, inline="always")
def _grid_by_dtype_impl(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2):
    if px.dtype == types.float32:
        def impl(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2):
            n = px.shape[0]
            base = bd.shape[0] - 2 * n
            for i in range(n):
                bd[base + i] = px[i]
                bd[base + n + i] = py[i]
            knn_grid_f64(bd[base:base + n], bd[base + n:], k, nbrs, have_prev, bd, bi, cell_of, items, start_buf,
                         xs, ys, nd2, want_d2)
        return impl

    def impl64(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2):
        knn_grid_f64(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2)
    return impl64


@njit(cache=True)
def knn_grid_f64(px, py, k, nbrs, have_prev, bd, bi, cell_of, items, start_buf, xs, ys, nd2, want_d2):
    """Grid kNN of every agent (the same sets as :func:`knn_brute_all`); nbrs in place, and with
    ``want_d2`` the squared distances into nd2 (N, k), computed as the brute force computes them.

    Bound on the k-th distance: last step's set (``have_prev``) or the k nearest inside the
    smallest block of cells around the agent holding k others. Then every agent within the
    bound (cells covering the disc, with a margin for rounding) is a candidate, and the
    (distance, index)-smallest k are kept.
    """
    n = px.shape[0]
    xmin, ymin, inv, cs, nx, ny, start = _build_grid(px, py, 2.0, cell_of, items, start_buf, xs, ys)
    for qi in range(n):  # agents in cell order: neighbouring queries share cells in cache
        i = items[qi]
        xi = px[i]
        yi = py[i]
        if have_prev:
            thr = 0.0
            for s in range(k):
                j = np.uint64(nbrs[i, s])  # unsigned indices: no negative-index wraparound code
                dx = px[j] - xi
                dy = py[j] - yi
                v = dx * dx + dy * dy
                thr = v if v > thr else thr
        else:
            cx = min(max(int((xi - xmin) * inv), 0), nx - 1)
            cy = min(max(int((yi - ymin) * inv), 0), ny - 1)
            rad = 0
            while True:
                x0 = max(cx - rad, 0)
                x1 = min(cx + rad, nx - 1)
                y0 = max(cy - rad, 0)
                y1 = min(cy + rad, ny - 1)
                tot = 0
                for yy in range(y0, y1 + 1):
                    tot += start[yy * nx + x1 + 1] - start[yy * nx + x0]
                if tot - 1 >= k or (x0 == 0 and y0 == 0 and x1 == nx - 1 and y1 == ny - 1):
                    break
                rad += 1
            for s in range(k):
                bd[s] = np.inf
            for yy in range(y0, y1 + 1):
                for q in range(start[yy * nx + x0], start[yy * nx + x1 + 1]):
                    if items[q] == i:
                        continue
                    dx = xs[q] - xi
                    dy = ys[q] - yi
                    d = dx * dx + dy * dy
                    if d < bd[k - 1]:
                        s = k - 1
                        while s > 0 and d < bd[s - 1]:
                            bd[s] = bd[s - 1]
                            s -= 1
                        bd[s] = d
            thr = bd[k - 1]
        # all candidates within the bound
        r = math.sqrt(thr) * (1.0 + 1e-9) + 1e-9 * (abs(xi) + abs(yi) + cs)
        cx0 = min(max(int(math.floor((xi - r - xmin) * inv)), 0), nx - 1)
        cx1 = min(max(int(math.floor((xi + r - xmin) * inv)), 0), nx - 1)
        cy0 = min(max(int(math.floor((yi - r - ymin) * inv)), 0), ny - 1)
        cy1 = min(max(int(math.floor((yi + r - ymin) * inv)), 0), ny - 1)
        if have_prev:
            # last step's k neighbours are all within thr: if nothing else is (the agent itself
            # counts once, at distance 0), the set is unchanged. Each row of cells is one
            # contiguous run of xs, ys: a vectorised count, no insertion.
            cnt = 0
            for cy in range(cy0, cy1 + 1):
                for q in range(start[cy * nx + cx0], start[cy * nx + cx1 + 1]):
                    uq = np.uint64(q)  # unsigned: contiguous (vectorised) loads
                    dx = xs[uq] - xi
                    dy = ys[uq] - yi
                    cnt += dx * dx + dy * dy <= thr
            keep = cnt == k + 1
        else:
            keep = False
        if keep:  # the same set: the output loop below reads it back from bi
            for s in range(k):
                bi[s] = nbrs[i, s]
        else:
            for s in range(k):
                bd[s] = np.inf
                bi[s] = n
            for cy in range(cy0, cy1 + 1):
                for q in range(start[cy * nx + cx0], start[cy * nx + cx1 + 1]):
                    uq = np.uint64(q)
                    j = items[uq]
                    dx = xs[uq] - xi
                    dy = ys[uq] - yi
                    d = dx * dx + dy * dy
                    # lexicographic (distance, index) insertion: cells are not in index order
                    if (d < bd[k - 1] or (d == bd[k - 1] and j < bi[k - 1])) and j != i:
                        s = k - 1
                        while s > 0 and (d < bd[s - 1] or (d == bd[s - 1] and j < bi[s - 1])):
                            bd[s] = bd[s - 1]
                            bi[s] = bi[s - 1]
                            s -= 1
                        bd[s] = d
                        bi[s] = j
            for s in range(1, k):
                v = bi[s]
                t = s
                while t > 0 and bi[t - 1] > v:
                    bi[t] = bi[t - 1]
                    t -= 1
                bi[t] = v
        for s in range(k):
            j = bi[s]
            nbrs[i, s] = j
            if want_d2:
                dx = px[j] - xi
                dy = py[j] - yi
                nd2[i, s] = dx * dx + dy * dy


@njit(cache=True)
def knn_grid(px, py, k, out, nd2, want_d2):
    """k nearest other agents via a uniform grid; out (N, k) int64, ascending index (== knn_brute)."""
    n = px.shape[0]
    knn_grid_all(px, py, k, out, False, np.empty(k), np.empty(k, dtype=np.int64), np.empty(n, dtype=np.int64),
                  np.empty(n, dtype=np.int64), np.empty(4 * n + 17, dtype=np.int64), np.empty(n), np.empty(n), nd2,
                  want_d2)


def knn(positions: np.ndarray, k: int, method: str = "auto", d2: bool = False):
    """(N, k) int64 indices of each agent's k nearest other agents, ascending index; with
    ``d2`` the pair (indices, (N, k) squared distances ``dx*dx + dy*dy``).

    Args:
        positions: (N, 2) float64 (float32 positions are the same numbers in float64).
        k: neighbours, 1 <= k < N.
        method: "brute", "grid" or "auto" (grid above ``GRID_THRESHOLD`` agents).
    """
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[0]
    if not 1 <= k < n:
        raise ValueError(f"k must be in [1, N-1], got k={k} with N={n}")
    px = np.ascontiguousarray(p[:, 0])
    py = np.ascontiguousarray(p[:, 1])
    out = np.empty((n, k), dtype=np.int64)
    nd2 = np.empty((n, k)) if d2 else np.empty((1, 1))
    if method == "auto":
        method = "grid" if n > GRID_THRESHOLD else "brute"
    if method == "brute":
        knn_brute(px, py, k, out, nd2, d2)
    elif method == "grid":
        knn_grid(px, py, k, out, nd2, d2)
    else:
        raise ValueError(f"unknown kNN method {method!r}")
    return (out, nd2) if d2 else out



def knn_workspace(n: int, k: int, dtype=np.float64) -> tuple[np.ndarray, ...]:
    """Scratch arrays at N agents and k neighbours, allocated once per episode: (row, bd, bi,
    cell_of, items, start_buf, xs, ys); row is :func:`knn_brute_all`'s workspace (the compiled
    kernel's), the rest :func:`knn_grid_all`'s. For float32 positions (``dtype``) bd has 2N more
    doubles at its end: the positions' float64 copies for the grid. All float64."""
    extra = 2 * n if np.dtype(dtype) == np.dtype(np.float32) else 0
    return (np.empty(ws_size(n, k)), np.empty(k + extra), np.empty(k, dtype=np.int64),
            np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(4 * n + 17, dtype=np.int64),
            np.empty(n), np.empty(n))
