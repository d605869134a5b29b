"""Numba kernels: every hot loop of the point-agent PS model, and the fused episode loops.

The arithmetic follows the contract in ``/work/shared/spec/model.md`` and the reference
interface path (:mod:`pssim.percept`, :mod:`pssim.learning`, :mod:`pssim.kinematic`) operation
for operation, so that a fused training episode and the same episode driven step by step
through the World interface give bitwise identical trajectories and H. Everything is
float64 and compiled without ``fastmath`` (no reassociation, no fused multiply-add).

Primitives (all ``njit``):

- :func:`knn_brute` / :func:`knn_grid`: the k nearest *other* agents by squared distance
  ``dx*dx + dy*dy``, ties to the lower index, returned sorted by ascending index. The grid
  (uniform cells over the bounding box, about two agents per cell) gives the same sets and
  scales as O(N) per step for a fixed density.
- :func:`percept_from_neighbours`: the 9-state percept (trig-free without noise).
- :func:`sample_actions_kernel`, :func:`rotate_move`, :func:`rewards_kernel`,
  :func:`glow_h_update`: action sampling, turn + move, the composite reward, dense glow and
  the damped, floored H update.

Fused loops (called by the Python wrappers :func:`train_episode` and
:func:`evaluate_episode`, which draw the initial state and the random numbers with numpy
exactly as the interface path does, a chunk of steps at a time):

- neighbour search reuses the previous step's neighbour set: the largest current distance
  to last step's k neighbours bounds the k-th distance from above, so only agents within that
  radius are candidates (an exact method, not an approximation); when exactly k agents are
  within it the set is unchanged, otherwise the candidates are rank-selected with
  vectorised counts (no data-dependent branches);
- headings are unit vectors rotated by per-action cos/sin computed once with numpy;
- glow is stored lazily scaled (``G_i / (1-eta)^n``) when ``1 - eta`` is a power of two
  (eta = 0.5 in the paper), which makes the H update one pass per agent instead of two and
  bitwise identical to the dense update; any other eta uses the dense update. Lazily
  scaled glow that falls below 2**FLUSH_EXP is set to 0 at a renormalisation (subnormal
  arithmetic is ~100x slower; H is unaffected, see FLUSH_EXP);
- sum_i R_i G_i is formed after the agent loop, four agents per pass over glow rows padded
  to a multiple of 8, in agent order as in the reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2 * np.pi  # the same constant as numpy's ``2 * np.pi`` in pssim.percept.wrap_angle
PI = np.pi
#: renormalise the lazily scaled glow when its scale exceeds 2**RENORM_EXP
RENORM_EXP = 512
#: at a renormalisation, lazily scaled glow below 2**FLUSH_EXP becomes 0. Such an entry has not
#: been used by its agent for ~960 steps; otherwise it would go subnormal at the next
#: renormalisations, and every multiply or add touching a subnormal costs a ~100-cycle microcode
#: assist (a few such entries per step made the H update 3x slower). Its contribution to H,
#: R_i * G_i < 2**-950, is absorbed when it is added to any partial sum above ~2**-900 and is
#: far below the half-ulp of h >= h_min (~2**-63) at which H could change: H stays bitwise the
#: same, by the same argument that makes the lazy glow equal to the dense one (whose own
#: subnormal glow values are rounded differently). The dense path is untouched.
FLUSH_EXP = -960
#: grid kNN above this many agents in "auto" mode
GRID_THRESHOLD = 400
#: steps of random numbers drawn per numpy call in the wrappers
CHUNK_STEPS = 512


# ----------------------------------------------------------------------------------------
# k nearest neighbours
#
# Numba passes arrays to a non-inlined call with reference counting (atomic increments),
# which costs more than the work in these loops: every per-agent loop below is written out
# in one function body, with helpers taking scalars only.
# ----------------------------------------------------------------------------------------
#: rank-select among at most this many candidates (O(cnt^2) vectorised compares); above it,
#: insertion selection (O(cnt * k), branchy); only the first step or a forced brute force at
#: large N has more
RANK_MAX = 48


@njit(cache=True)
def _knn_brute_all(px, py, k, nbrs, have_prev, row, cd, ci, bd, bi):
    """Brute-force kNN of every agent into nbrs (N, k), ascending index; in place.

    With ``have_prev`` the rows of nbrs hold last step's sets: the largest current squared
    distance to them bounds the k-th smallest distance from above, so only agents within it
    are candidates (exact). Ties go to the lower index. Workspace: row (N,), cd (N + 1,; with
    N + 16 no scratch is allocated), ci (N + 1,), bd (k,), bi (k,).
    """
    n = px.shape[0]
    cdp = cd if cd.shape[0] >= n + 16 else np.empty(n + 16)
    for i in range(n):
        xi = px[i]
        yi = py[i]
        for j in range(n):
            dx = px[j] - xi
            dy = py[j] - yi
            row[j] = dx * dx + dy * dy
        row[i] = np.inf
        if have_prev:
            thr = row[nbrs[i, 0]]
            for s in range(1, k):
                v = row[nbrs[i, s]]
                thr = v if v > thr else thr
            # last step's k neighbours are all within thr: if nothing else is, the set is
            # unchanged (most agents while the group navigates). A vectorised count.
            cnt = 0
            for j in range(n):
                cnt += row[j] <= thr
            if cnt == k:
                continue
        else:
            thr = np.inf
        # candidates (distance <= thr, not i) compacted in ascending index, branch-free
        cnt = 0
        for j in range(n):
            v = row[j]
            ci[cnt] = j
            cdp[cnt] = v
            cnt += (v <= thr) & (j != i)
        if cnt <= RANK_MAX:
            # rank select: keep the candidates with fewer than k strictly closer ones
            # (compacted in place, nk <= c). The count runs over the candidates padded with
            # +inf to a multiple of 16, which keeps LLVM's vectorised loop (it leaves short
            # or ragged trip counts to a scalar one). Exactly k kept means no tie straddles
            # the k-th distance, so the index tie-break cannot matter.
            cntp = (cnt + 15) & ~15
            for c in range(cnt, cntp):
                cdp[c] = np.inf
            nk = 0
            for c in range(cnt):
                d = cdp[c]
                r = 0
                for c2 in range(cntp):
                    r += cdp[c2] < d
                ci[nk] = ci[c]
                nk += r < k
            if nk != k:
                # a tie at the k-th distance (rare): candidates again, ranked by (distance,
                # index), lower index first
                cnt = 0
                for j in range(n):
                    v = row[j]
                    ci[cnt] = j
                    cdp[cnt] = v
                    cnt += (v <= thr) & (j != i)
                nk = 0
                for c in range(cnt):
                    d = cdp[c]
                    r = 0
                    for c2 in range(cnt):
                        v = cdp[c2]
                        r += (v < d) | ((v == d) & (c2 < c))
                    ci[nk] = ci[c]
                    nk += r < k
            for s in range(k):
                nbrs[i, s] = ci[s]
            continue
        # insertion selection over candidates in ascending index order
        for s in range(k):
            bd[s] = np.inf
            bi[s] = n
        for c in range(cnt):
            d = cdp[c]
            if d < bd[k - 1]:
                s = k - 1
                while s > 0 and d < bd[s - 1]:
                    bd[s] = bd[s - 1]
                    bi[s] = bi[s - 1]
                    s -= 1
                bd[s] = d
                bi[s] = ci[c]
        for s in range(1, k):
            v = bi[s]
            t = s
            while t > 0 and bi[t - 1] > v:
                bi[t] = bi[t - 1]
                t -= 1
            bi[t] = v
        for s in range(k):
            nbrs[i, s] = bi[s]


@njit(cache=True)
def knn_brute(px, py, k, out):
    """k nearest other agents of every agent by brute force; out (N, k) int64, ascending index."""
    n = px.shape[0]
    _knn_brute_all(px, py, k, out, False, np.empty(n), np.empty(n + 16), np.empty(n + 1, dtype=np.int64),
                   np.empty(k), np.empty(k, dtype=np.int64))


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


@njit(cache=True)
def _knn_grid_all(px, py, k, nbrs, have_prev, cd, ci, bd, bi, cell_of, items, start_buf, xs, ys):
    """Grid kNN of every agent (the same sets as :func:`_knn_brute_all`); nbrs in place.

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
                j = nbrs[i, s]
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
        for s in range(k):
            bd[s] = np.inf
            bi[s] = n
        for cy in range(cy0, cy1 + 1):
            for q in range(start[cy * nx + cx0], start[cy * nx + cx1 + 1]):
                j = items[q]
                dx = xs[q] - xi
                dy = ys[q] - yi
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
            nbrs[i, s] = bi[s]


@njit(cache=True)
def knn_grid(px, py, k, out):
    """k nearest other agents via a uniform grid; out (N, k) int64, ascending index (== knn_brute)."""
    n = px.shape[0]
    _knn_grid_all(px, py, k, out, False, np.empty(n + 1), np.empty(n + 1, dtype=np.int64), np.empty(k),
                  np.empty(k, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
                  np.empty(4 * n + 17, dtype=np.int64), np.empty(n), np.empty(n))


def knn(positions: np.ndarray, k: int, method: str = "auto") -> np.ndarray:
    """(N, k) int64 indices of each agent's k nearest other agents, ascending index.

    Args:
        positions: (N, 2) float64.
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
    if method == "auto":
        method = "grid" if n > GRID_THRESHOLD else "brute"
    if method == "brute":
        knn_brute(px, py, k, out)
    elif method == "grid":
        knn_grid(px, py, k, out)
    else:
        raise ValueError(f"unknown kNN method {method!r}")
    return out


# ----------------------------------------------------------------------------------------
# percept
# ----------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def bin_vector(hx, hy, rx, ry, cos_th):
    """Trig-free bin of reference vector r against heading h: 0 right, 1 aligned, 2 left."""
    c = hx * ry - hy * rx
    d = hx * rx + hy * ry
    norm = math.sqrt(rx * rx + ry * ry)
    if d >= cos_th * norm or norm == 0.0:
        return 1
    return 2 if c > 0 else 0


@njit(cache=True, inline="always")
def wrap_angle_scalar(theta):
    """Into (-pi, pi], exactly as numpy's ``np.mod(theta + pi, 2*pi) - pi`` with -pi -> pi."""
    x = theta + PI
    mod = np.fmod(x, TWO_PI)
    if mod != 0.0:
        if mod < 0.0:
            mod += TWO_PI
    else:
        mod = 0.0
    out = mod - PI
    if out == -PI:
        out = PI
    return out


@njit(cache=True, inline="always")
def bin_noisy(hx, hy, rx, ry, noise, theta_th):
    """Bin of the noisy signed angle atan2(h x r, h . r) + noise, wrapped into (-pi, pi]."""
    c = hx * ry - hy * rx
    d = hx * rx + hy * ry
    th = wrap_angle_scalar(math.atan2(c, d) + noise)
    if th > theta_th:
        return 2
    if th < -theta_th:
        return 0
    return 1


@njit(cache=True)
def percept_from_neighbours(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) into out, from neighbour sets nbrs (N, k) in ascending index order.

    noise: (N, 2) radians (column 0 neighbours, 1 target), read only if use_noise.
    """
    n = px.shape[0]
    k = nbrs.shape[1]
    for i in range(n):
        ux = 0.0
        uy = 0.0
        for s in range(k):
            j = nbrs[i, s]
            ux += hx[j]
            uy += hy[j]
        wx = tx - px[i]
        wy = ty - py[i]
        if use_noise:
            bn = bin_noisy(hx[i], hy[i], ux, uy, noise[i, 0], theta_th)
            bt = bin_noisy(hx[i], hy[i], wx, wy, noise[i, 1], theta_th)
        else:
            # bin_vector written out branch-free (the bins are unpredictable)
            h0 = hx[i]
            h1 = hy[i]
            cn = h0 * uy - h1 * ux
            dn = h0 * ux + h1 * uy
            nn = math.sqrt(ux * ux + uy * uy)
            ct = h0 * wy - h1 * wx
            dtt = h0 * wx + h1 * wy
            nt = math.sqrt(wx * wx + wy * wy)
            aln = np.int64((dn >= cos_th * nn) | (nn == 0.0))
            alt = np.int64((dtt >= cos_th * nt) | (nt == 0.0))
            bn = aln + (1 - aln) * 2 * np.int64(cn > 0)
            bt = alt + (1 - alt) * 2 * np.int64(ct > 0)
        out[i] = 3 * bn + bt


def percept_states(positions, headings, target, k, theta_th_rad, noise=None, method="auto"):
    """Percept state 0..8 of every agent (the kernel behind :func:`pssim.percept.percept_states`)."""
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    nbrs = knn(p, k, method)
    n = p.shape[0]
    out = np.empty(n, dtype=np.int64)
    use_noise = noise is not None
    nz = np.ascontiguousarray(noise, dtype=np.float64) if use_noise else np.zeros((1, 2))
    tgt = np.asarray(target, dtype=np.float64)
    percept_from_neighbours(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                            np.ascontiguousarray(h[:, 0]), np.ascontiguousarray(h[:, 1]), nbrs,
                            float(tgt[0]), float(tgt[1]), math.cos(theta_th_rad), float(theta_th_rad),
                            nz, use_noise, out)
    return out


# ----------------------------------------------------------------------------------------
# actions, motion, reward, learning
# ----------------------------------------------------------------------------------------
@njit(cache=True)
def cumulative_rows(H, cum):
    """cum[s, a] = H[s, 0] + ... + H[s, a], added left to right."""
    ns, m = H.shape
    for s in range(ns):
        acc = 0.0
        for a in range(m):
            acc += H[s, a]
            cum[s, a] = acc


@njit(cache=True, inline="always")
def _pick(cum, s, x, m):
    """Smallest a with cum[s, a] > x, else m-1 (branch-free count)."""
    cntle = 0
    for a in range(m):
        cntle += cum[s, a] <= x
    return cntle if cntle < m else m - 1


@njit(cache=True)
def sample_actions_kernel(H, states, u, out):
    """For each agent the smallest a with cum[s, a] > u * cum[s, m-1] (cum: sequential row sums)."""
    ns, m = H.shape
    cum = np.empty((ns, m))
    cumulative_rows(H, cum)
    for i in range(states.shape[0]):
        s = states[i]
        out[i] = _pick(cum, s, u[i] * cum[s, m - 1], m)


@njit(cache=True)
def rotate_move(px, py, hx, hy, actions, cos_a, sin_a, step):
    """h' = R(turn_a) h (not renormalised); p' = p + step * h'. In place."""
    for i in range(px.shape[0]):
        a = actions[i]
        c = cos_a[a]
        s = sin_a[a]
        x = hx[i]
        y = hy[i]
        nx_ = c * x - s * y
        ny_ = s * x + c * y
        hx[i] = nx_
        hy[i] = ny_
        px[i] = px[i] + step * nx_
        py[i] = py[i] + step * ny_


@njit(cache=True, inline="always")
def _reward(d_prev, d_now, dot, w_d, w_o, step):
    o = dot / d_now if d_now != 0.0 else 0.0
    return w_d * (d_prev - d_now) / step + w_o * o


@njit(cache=True)
def rewards_kernel(px0, py0, tx0, ty0, px1, py1, hx1, hy1, tx1, ty1, w_d, w_o, step, out):
    """R_i = w_d (d_prev - d_now) / step + w_o cos(h', target(t+1) - p')."""
    for i in range(px0.shape[0]):
        ax = tx0 - px0[i]
        ay = ty0 - py0[i]
        d_prev = math.sqrt(ax * ax + ay * ay)
        wx = tx1 - px1[i]
        wy = ty1 - py1[i]
        d_now = math.sqrt(wx * wx + wy * wy)
        out[i] = _reward(d_prev, d_now, hx1[i] * wx + hy1[i] * wy, w_d, w_o, step)


@njit(cache=True)
def glow_h_update(H, G, states, actions, R, q, gamma, h_min, mean):
    """Dense glow and H update, in place.

    G (N, 9, m): G_i <- q G_i, G_i[s_i, a_i] += 1; upd = sum_i R_i G_i (in agent order),
    / N for mean; H <- (H - gamma (H - 1)) + upd, then H <- max(H, h_min).
    """
    n = G.shape[0]
    ns, m = H.shape
    upd = np.zeros((ns, m))
    for i in range(n):
        for s in range(ns):
            for a in range(m):
                G[i, s, a] = q * G[i, s, a]
        G[i, states[i], actions[i]] += 1.0
        r = R[i]
        for s in range(ns):
            for a in range(m):
                upd[s, a] += r * G[i, s, a]
    for s in range(ns):
        for a in range(m):
            u = upd[s, a] / n if mean else upd[s, a]
            h = (H[s, a] - gamma * (H[s, a] - 1.0)) + u
            H[s, a] = h if h > h_min else h_min


# ----------------------------------------------------------------------------------------
# fused loops
# ----------------------------------------------------------------------------------------
@njit(cache=True)
def _episode_loop(H, px, py, hx, hy, G, nbrs, state_i, U, NZ, use_noise, cos_a, sin_a,
                  tx, ty, vx, vy, dt, step, t0, nsteps, cos_th, theta_th, learn,
                  q, lazy, gamma, h_min, mean, w_d, w_o, use_grid, scale,
                  trace_p, trace_h, do_trace, acc, dprev, scount, acount, ws_f, ws_i):
    """``nsteps`` steps from step t0, everything in place (the state persists across calls).

    state_i: int64[1] = [last step's neighbour sets valid]; scale: float64[2] = [c, 1/c] of
    the lazy glow (G holds G_true * c); acc: float64[1] = [sum of rewards]; dprev (N,):
    distance to target(t) at the current positions (computed here when t0 == 0).
    U: (nsteps, N) uniforms; NZ: (nsteps, N, 2) noise (read only if use_noise).
    ws_f: float64 workspace (2N + 16 + k); ws_i: int64 workspace (3N + 1 + k).
    """
    n = px.shape[0]
    k = nbrs.shape[1]
    ns, m = H.shape
    nsm = ns * m
    nsmp = G.shape[1]  # glow rows padded to a multiple of 8 (>= nsm; the padding stays 0)
    row = ws_f[:n]
    cd = ws_f[n:2 * n + 16]
    bd = ws_f[2 * n + 16:2 * n + 16 + k]
    upd = np.empty(nsmp)
    Rb = np.empty(n)
    ci = ws_i[:n + 1]
    bi = ws_i[n + 1:n + 1 + k]
    cell_of = ws_i[n + 1 + k:2 * n + 1 + k]
    items = ws_i[2 * n + 1 + k:3 * n + 1 + k]
    start_buf = np.empty(4 * n + 17, dtype=np.int64)
    xs = np.empty(n)
    ys = np.empty(n)
    states = np.empty(n, dtype=np.int64)
    cum = np.empty(nsm)
    Hf = H.reshape(nsm)
    # cum[s, a] = H[s, 0] + ... + H[s, a] left to right
    for s in range(ns):
        run = 0.0
        for a in range(m):
            run += Hf[s * m + a]
            cum[s * m + a] = run
    c = scale[0]
    ic = scale[1]
    racc = acc[0]
    if t0 == 0:
        for i in range(n):
            ax = tx - px[i]
            ay = ty - py[i]
            dprev[i] = math.sqrt(ax * ax + ay * ay)
    for ls in range(nsteps):
        t = t0 + ls
        tx0 = tx + vx * dt * t
        ty0 = ty + vy * dt * t
        tx1 = tx + vx * dt * (t + 1)
        ty1 = ty + vy * dt * (t + 1)
        # 1. percept from the current state
        if use_grid:
            _knn_grid_all(px, py, k, nbrs, state_i[0] != 0, cd, ci, bd, bi, cell_of, items, start_buf, xs, ys)
        else:
            _knn_brute_all(px, py, k, nbrs, state_i[0] != 0, row, cd, ci, bd, bi)
        state_i[0] = 1
        percept_from_neighbours(px, py, hx, hy, nbrs, tx0, ty0, cos_th, theta_th, NZ[ls], use_noise, states)
        if learn:
            if lazy:
                c = c / q
                ic = ic * q
        # 2.-6. per agent: action, turn, move, reward, glow
        for i in range(n):
            s = states[i]
            base = s * m
            x = U[ls, i] * cum[base + m - 1]
            cntle = 0
            for a in range(m):
                cntle += cum[base + a] <= x
            a = cntle if cntle < m else m - 1
            scount[s] += 1
            acount[a] += 1
            cc = cos_a[a]
            sn = sin_a[a]
            hxi = hx[i]
            hyi = hy[i]
            nhx = cc * hxi - sn * hyi
            nhy = sn * hxi + cc * hyi
            hx[i] = nhx
            hy[i] = nhy
            npx = px[i] + step * nhx
            npy = py[i] + step * nhy
            px[i] = npx
            py[i] = npy
            wx = tx1 - npx
            wy = ty1 - npy
            d_now = math.sqrt(wx * wx + wy * wy)
            if learn:
                r = _reward(dprev[i], d_now, nhx * wx + nhy * wy, w_d, w_o, step)
                racc += r
                Rb[i] = r
                idx = base + a
                if lazy:
                    G[i, idx] += c
                else:
                    for e in range(nsmp):
                        G[i, e] = q * G[i, e]
                    G[i, idx] += 1.0
            dprev[i] = d_now
        if learn:
            # 7. upd = sum_i R_i G_i, added in agent order i = 0, 1, ... from 0.0 as in the
            # reference. Done after the agent loop (agent i's glow is final once it has
            # moved) and four agents per pass over the entries: the running sum of each
            # entry stays in a register for four of its additions, which is the same
            # sequence of roundings and a third of the loads/stores of one pass per agent.
            # Rows are padded to nsmp (a multiple of 8) so the entry loop has no scalar tail.
            for e in range(nsmp):
                upd[e] = 0.0
            i = 0
            while i + 4 <= n:
                r0 = Rb[i]
                r1 = Rb[i + 1]
                r2 = Rb[i + 2]
                r3 = Rb[i + 3]
                for e in range(nsmp):
                    upd[e] = (((upd[e] + r0 * G[i, e]) + r1 * G[i + 1, e]) + r2 * G[i + 2, e]) + r3 * G[i + 3, e]
                i += 4
            while i < n:
                r0 = Rb[i]
                for e in range(nsmp):
                    upd[e] += r0 * G[i, e]
                i += 1
            # H update, then the running row sums for the next step's sampling; one loop per
            # case so that each is a branch-free, vectorisable pass
            if lazy:
                for e in range(nsm):
                    upd[e] = upd[e] * ic
            if mean:
                for e in range(nsm):
                    upd[e] = upd[e] / n
            # H and the running row sums in one pass; the sum of a row is a register chain
            # (a running sum through memory cost a store-to-load round trip per addition)
            for s in range(ns):
                run = 0.0
                for a in range(m):
                    e = s * m + a
                    h = (Hf[e] - gamma * (Hf[e] - 1.0)) + upd[e]
                    h = h if h > h_min else h_min
                    Hf[e] = h
                    run += h
                    cum[e] = run
            if lazy and c > 2.0 ** RENORM_EXP:
                # renormalise; glow left below 2**FLUSH_EXP (unused for ~1000 steps) is set to
                # 0: see FLUSH_EXP for why this leaves H unchanged and why it matters for speed
                for i in range(n):
                    for e in range(nsmp):
                        g = G[i, e] * ic
                        G[i, e] = g if g >= 2.0 ** FLUSH_EXP else 0.0
                c = 1.0
                ic = 1.0
        if do_trace:
            for i in range(n):
                trace_p[ls, i, 0] = px[i]
                trace_p[ls, i, 1] = py[i]
                trace_h[ls, i, 0] = hx[i]
                trace_h[ls, i, 1] = hy[i]
    scale[0] = c
    scale[1] = ic
    acc[0] = racc


def _is_power_of_two(q: float) -> bool:
    if not (q > 0.0) or not math.isfinite(q):
        return False
    mant, _ = math.frexp(q)
    return mant == 0.5


def action_cos_sin(m: int, dtheta_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of each action's turn, computed with numpy on the (m,) turn array.

    The turn array is :attr:`pssim.policy.Policy.turns_rad`; numpy's cos/sin of an element
    does not depend on the array it sits in (checked by the equivalence tests), so these equal
    the values :class:`pssim.kinematic.KinematicWorld` computes from ``turns[actions]``.
    """
    from .policy import action_turns_deg

    turns = np.radians(action_turns_deg(m, dtheta_deg))
    return np.cos(turns), np.sin(turns)


def _split_seeds(seed_seq):
    if isinstance(seed_seq, np.random.SeedSequence):
        return tuple(seed_seq.spawn(3))
    if isinstance(seed_seq, (tuple, list)) and len(seed_seq) == 3:
        return tuple(seed_seq)
    if isinstance(seed_seq, (int, np.integer)):
        return tuple(np.random.SeedSequence(int(seed_seq)).spawn(3))
    raise TypeError("seed_seq must be a SeedSequence (spawned into 3), a tuple of 3 seeds, or an int")


def _run_episode(H, agent, scenario, seed_seq, steps, learn, knn_method, trace, glow, init_state):
    from .world import initial_state

    n = scenario.N
    k = agent.k
    if not 1 <= k < n:
        raise ValueError(f"agent.k = {k} must be in [1, N-1] with N = {n}")
    m = agent.m
    if H.shape != (9, m):
        raise ValueError(f"H has shape {H.shape}, expected (9, {m})")
    steps = scenario.steps if steps is None else int(steps)
    init_ss, act_ss, noise_ss = _split_seeds(seed_seq)
    if init_state is None:
        pos, head = initial_state(scenario, np.random.default_rng(init_ss))
    else:
        pos, head = (np.array(a, dtype=np.float64) for a in init_state)
    act_rng = np.random.default_rng(act_ss)
    noise_rng = np.random.default_rng(noise_ss)
    sigma = agent.sigma_rad
    use_noise = sigma > 0
    cos_a, sin_a = action_cos_sin(m, agent.dtheta_deg)
    q = 1.0 - agent.eta
    if glow == "auto":
        lazy = _is_power_of_two(q)
    elif glow == "lazy":
        if not _is_power_of_two(q):
            raise ValueError(f"lazy glow is exact only when 1 - eta is a power of two (eta = {agent.eta})")
        lazy = True
    elif glow == "dense":
        lazy = False
    else:
        raise ValueError(f"unknown glow mode {glow!r}")
    if knn_method == "auto":
        use_grid = n > GRID_THRESHOLD
    elif knn_method in ("brute", "grid"):
        use_grid = knn_method == "grid"
    else:
        raise ValueError(f"unknown kNN method {knn_method!r}")

    Hw = H if (H.dtype == np.float64 and H.flags.c_contiguous) else np.ascontiguousarray(H, dtype=np.float64)
    px = np.ascontiguousarray(pos[:, 0])
    py = np.ascontiguousarray(pos[:, 1])
    hx = np.ascontiguousarray(head[:, 0])
    hy = np.ascontiguousarray(head[:, 1])
    G = np.zeros((n, (9 * m + 7) // 8 * 8)) if learn else np.zeros((1, 1))
    nbrs = np.zeros((n, k), dtype=np.int64)
    state_i = np.zeros(1, dtype=np.int64)
    ws_f = np.empty(2 * n + 16 + k)
    ws_i = np.empty(3 * n + 1 + k, dtype=np.int64)
    scale = np.ones(2)
    acc = np.zeros(1)
    dprev = np.empty(n)
    scount = np.zeros(9, dtype=np.int64)
    acount = np.zeros(m, dtype=np.int64)
    tx, ty = scenario.target
    vx, vy = scenario.target_velocity
    step_len = scenario.v * scenario.dt
    chunk = max(1, min(CHUNK_STEPS, steps, max(1, (1 << 21) // max(n, 1))))
    if trace:
        tp_all = np.empty((steps, n, 2))
        th_all = np.empty((steps, n, 2))
    dummy_nz = np.zeros((chunk, 1, 2))
    dummy_tr = np.zeros((1, 1, 2))
    t = 0
    while t < steps:
        c = min(chunk, steps - t)
        nz = noise_rng.normal(0.0, sigma, size=(c, n, 2)) if use_noise else dummy_nz
        U = act_rng.random((c, n))
        tp = tp_all[t:t + c] if trace else dummy_tr
        th = th_all[t:t + c] if trace else dummy_tr
        _episode_loop(Hw, px, py, hx, hy, G, nbrs, state_i, U, nz, use_noise, cos_a, sin_a,
                      float(tx), float(ty), float(vx), float(vy), float(scenario.dt), float(step_len),
                      t, c, math.cos(agent.theta_th_rad), float(agent.theta_th_rad), learn,
                      q, lazy, float(agent.gamma), float(agent.h_min), agent.reward_aggregation == "mean",
                      float(agent.w_d), float(agent.w_o), use_grid, scale, tp, th, trace, acc, dprev,
                      scount, acount, ws_f, ws_i)
        t += c
    if Hw is not H:
        H[...] = Hw
    from .metrics import polarization
    from .world import target_at

    pos = np.column_stack([px, py])
    head = np.column_stack([hx, hy])
    tgt = target_at(scenario, steps)
    dist = np.linalg.norm(tgt[None, :] - pos, axis=1)
    out = {
        "steps": steps,
        "final_polarization": polarization(head),
        "final_mean_distance": float(dist.mean()),
        "state_counts": scount,
        "action_counts": acount,
        "positions": pos,
        "headings": head,
    }
    if learn:
        out["mean_reward"] = float(acc[0]) / (n * steps)
        out["glow"] = "lazy" if lazy else "dense"
    if trace:
        out["trace_positions"] = tp_all
        out["trace_headings"] = th_all
    return out


def train_episode(H: np.ndarray, agent, scenario, seed_seq, *, steps: int | None = None,
                  knn_method: str = "auto", trace: bool = False, glow: str = "auto",
                  init_state=None) -> dict:
    """One learning episode in one compiled loop; ``H`` (9, m) float64 is updated in place.

    Args:
        H: the shared H-matrix (modified in place).
        agent: :class:`pssim.config.AgentConfig`.
        scenario: :class:`pssim.config.ScenarioConfig`.
        seed_seq: ``SeedSequence([seed, run, episode])`` (spawned here into init, actions,
            noise; note that spawning advances a SeedSequence, pass a fresh one), or the
            tuple of three from :func:`pssim.learning.episode_seeds`.
        steps: episode length (default ``scenario.steps``).
        knn_method: "auto" (grid above ``GRID_THRESHOLD`` agents), "brute" or "grid".
        trace: also return positions and headings after every step, (steps, N, 2) each.
        glow: "auto" (lazy when 1 - eta is a power of two), "lazy" or "dense".
        init_state: optional (positions, headings) instead of drawing them from the seed.

    Returns:
        dict with mean_reward (over agents and steps; summed sequentially, so it can differ
        from the interface path in the last bits), final_polarization, final_mean_distance,
        steps, state_counts (9,), action_counts (m,), positions, headings (final, (N, 2)),
        glow ("lazy" | "dense") and, with trace, trace_positions / trace_headings.
    """
    return _run_episode(H, agent, scenario, seed_seq, steps, True, knn_method, trace, glow, init_state)


def evaluate_episode(H: np.ndarray, agent, scenario, seed_seq, *, steps: int | None = None,
                     knn_method: str = "auto", trace: bool = False, init_state=None) -> dict:
    """One frozen-H episode (no learning) in one compiled loop; same random-number use as
    :func:`pssim.rollout.rollout` (pass ``SeedSequence(seed)``) and the same trajectory.

    Returns the dict of :func:`train_episode` without mean_reward / glow.
    """
    Hc = np.array(H, dtype=np.float64, copy=True)
    return _run_episode(Hc, agent, scenario, seed_seq, steps, False, knn_method, trace, "dense", init_state)


def warmup() -> None:
    """Compile (or load from cache) every kernel with a tiny run."""
    from .config import AgentConfig, ScenarioConfig

    ag = AgentConfig(k=3, m=5)
    sc = ScenarioConfig(N=8, steps=3)
    H = np.ones((9, 5))
    train_episode(H, ag, sc, np.random.SeedSequence(0))
    train_episode(H, AgentConfig(k=3, m=5, eta=0.3, sigma_deg=2.0, reward_aggregation="mean"), sc,
                  np.random.SeedSequence(0))
    evaluate_episode(H, ag, sc, np.random.SeedSequence(0), knn_method="grid")
    knn(np.random.default_rng(0).random((10, 2)), 3, "grid")
    knn(np.random.default_rng(0).random((10, 2)), 3, "brute")
