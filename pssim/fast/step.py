"""The per-step primitives of the fast path (numba), shared by training and frozen rollouts.

Each is the compiled form of one equation of :mod:`pssim.model` (docs/model.md):

- :func:`percept_all` - the 9-state percept (section 2), trig-free without noise;
- :func:`row_cumsums`, :func:`pick_action` - action sampling (section 4);
- :func:`turn_move` - the action turn and the move (section 3);
- :func:`reward_all` - the composite reward (section 7);
- :func:`glow_mark` - the glow (section 5), dense or lazily scaled;
- :func:`h_update` - the H update from every agent's glow (section 6).

Scalar helpers are ``inline="always"`` (a non-inlined call passing arrays costs atomic
reference counting, more than the work in a per-agent loop); per-step helpers take arrays
and are plain calls once per step (inlining :func:`h_update` measured about 10% slower at
N = 20). Everything is float64 without ``fastmath``, or float32 when the state is (the
agent config's ``precision``, docs/speed.md): numba compiles each kernel once per dtype, and
every float constant is written :func:`fl` (the state's float type), so a float32 kernel has
no float64 arithmetic in it; the float64 kernels are unchanged.

Lazily scaled glow (used when 1 - eta is a power of two, as at the paper's eta = 0.5): each
agent's glow is stored as G_i * c with c = (1-eta)^-t, so the per-step damping of all N*9*m
entries becomes one division of c; marking adds c instead of 1 and the H update multiplies
the reward-weighted sum by 1/c. Because c is a power of two these scalings are exact. When c
exceeds 2**RENORM_EXP the glow is renormalised, and entries below 2**FLUSH_EXP (unused for
about 960 steps, contributing under 2**-950 to an H entry near h_min = 1e-3) become 0:
subnormal arithmetic costs a ~100-cycle microcode assist per operation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .cknn import h_update_c, h_update_c_f32, reward_all_c, reward_all_c_f32

TWO_PI = 2 * np.pi
PI = np.pi
#: renormalise the lazily scaled glow when its scale exceeds 2**RENORM_EXP
RENORM_EXP = 512
#: at a renormalisation, lazily scaled glow below 2**FLUSH_EXP becomes 0
FLUSH_EXP = -960
#: the same two for float32 glow (largest finite 2**128, smallest normal 2**-126): an entry
#: below 2**-100 adds under 2**-97 to an H entry of at least h_min, far below its half-ulp
RENORM_EXP32 = 32
FLUSH_EXP32 = -90


def _float_of(like):
    """The numba float type of ``like`` (an array's dtype or a scalar's type); float64 otherwise."""
    t = like.dtype if isinstance(like, types.Array) else like
    return types.float32 if t == types.float32 else types.float64


def fl(x, like):
    """``x`` as the float type of ``like`` (an array or a scalar): float32 with float32 data,
    else float64. In compiled code a typing-time choice (no run-time cost); every float constant
    of the kernels that take float32 state is written this way (a bare ``0.0`` is float64 and
    would promote the arithmetic it meets)."""
    return np.float32(x) if np.asarray(like).dtype == np.float32 else np.float64(x)


@overload(fl, inline="always")
def _fl(x, like):
    if _float_of(like) == types.float32:
        return lambda x, like: np.float32(x)
    return lambda x, like: np.float64(x)


def renorm_limit(G):
    """The lazy glow's renormalisation threshold 2**RENORM_EXP (2**RENORM_EXP32 for float32 G)."""
    return 2.0 ** (RENORM_EXP32 if np.asarray(G).dtype == np.float32 else RENORM_EXP)


@overload(renorm_limit, inline="always")
def _renorm_limit(G):
    if _float_of(G) == types.float32:
        return lambda G: np.float32(2.0 ** RENORM_EXP32)
    return lambda G: 2.0 ** RENORM_EXP


def flush_limit(G):
    """Renormalised glow below this becomes 0: 2**FLUSH_EXP (2**FLUSH_EXP32 for float32 G)."""
    return 2.0 ** (FLUSH_EXP32 if np.asarray(G).dtype == np.float32 else FLUSH_EXP)


@overload(flush_limit, inline="always")
def _flush_limit(G):
    if _float_of(G) == types.float32:
        return lambda G: np.float32(2.0 ** FLUSH_EXP32)
    return lambda G: 2.0 ** FLUSH_EXP


@njit(cache=True, inline="always")
def wrap_angle(theta):
    """Into (-pi, pi], as :func:`pssim.model.wrap_angle` (np.mod(theta + pi, 2 pi) - pi, -pi -> pi)."""
    pi = fl(PI, theta)
    two_pi = fl(TWO_PI, theta)
    x = theta + pi
    mod = np.fmod(x, two_pi)
    if mod != 0.0:
        if mod < 0.0:
            mod += two_pi
    else:
        mod = fl(0.0, theta)
    out = mod - pi
    if out == -pi:
        out = pi
    return out


@njit(cache=True, inline="always")
def bin_noisy(hx, hy, rx, ry, noise, theta_th):
    """Bin of the noisy signed angle atan2(h x r, h . r) + noise: 0 right, 1 aligned, 2 left."""
    th = wrap_angle(math.atan2(hx * ry - hy * rx, hx * rx + hy * ry) + noise)
    if th > theta_th:
        return 2
    if th < -theta_th:
        return 0
    return 1


@njit(cache=True, inline="always")
def percept_state(h0, h1, ux, uy, wx, wy, cos_th, theta_th, noise_n, noise_t, use_noise):
    """The state 3 s_n + s_t of one agent with heading (h0, h1), neighbour vector u and target
    vector w (docs/model.md section 2): with noise the noisy signed angles, else trig-free."""
    if use_noise:
        bn = bin_noisy(h0, h1, ux, uy, noise_n, theta_th)
        bt = bin_noisy(h0, h1, wx, wy, noise_t, theta_th)
    else:
        # aligned iff h.r >= cos(theta_th)|r| or r = 0, else left iff h x r > 0 (branch-free:
        # the bins are unpredictable)
        nn = math.sqrt(ux * ux + uy * uy)
        nt = math.sqrt(wx * wx + wy * wy)
        aln = np.int64((h0 * ux + h1 * uy >= cos_th * nn) | (nn == 0.0))
        alt = np.int64((h0 * wx + h1 * wy >= cos_th * nt) | (nt == 0.0))
        bn = aln + (1 - aln) * 2 * np.int64(h0 * uy - h1 * ux > 0)
        bt = alt + (1 - alt) * 2 * np.int64(h0 * wy - h1 * wx > 0)
    return 3 * bn + bt


@njit(cache=True)
def percept_all(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) into out from the neighbour sets nbrs (N, k), ascending index.

    noise: (N, 2) radians (column 0 neighbours, 1 target), read only if use_noise.
    """
    n = px.shape[0]
    k = nbrs.shape[1]
    for i in range(n):
        ux = fl(0.0, hx)
        uy = fl(0.0, hx)
        for s in range(k):
            j = np.uint64(nbrs[i, s])  # unsigned: no negative-index wraparound (see pick_action)
            ux += hx[j]
            uy += hy[j]
        if use_noise:
            out[i] = percept_state(hx[i], hy[i], ux, uy, tx - px[i], ty - py[i], cos_th, theta_th,
                                   noise[i, 0], noise[i, 1], True)
        else:
            out[i] = percept_state(hx[i], hy[i], ux, uy, tx - px[i], ty - py[i], cos_th, theta_th, fl(0.0, hx),
                                   fl(0.0, hx), False)


@njit(cache=True)
def row_cumsums(Hf, cum, ns, m):
    """cum[s*m + a] = h[s,0] + ... + h[s,a], added left to right (Hf, cum: flat (ns*m,))."""
    for s in range(ns):
        run = fl(0.0, Hf)
        for a in range(m):
            run += Hf[s * m + a]
            cum[s * m + a] = run


@njit(cache=True, inline="always")
def pick_action(cum, base, m, u):
    """The smallest a with cum[base + a] > u * (row total), else m - 1 (a branch-free count)."""
    b = np.uint64(base)  # unsigned indices: no negative-index wraparound per element (contiguous loads)
    x = u * cum[b + np.uint64(m - 1)]
    cnt = 0
    for a in range(m):
        cnt += cum[b + np.uint64(a)] <= x
    return cnt if cnt < m else m - 1


@njit(cache=True, inline="always")
def pick_all(cum, states, u, m, cos_a, sin_a, acts, ca, sa):
    """Every agent's action (:func:`pick_action` with its uniform u[i]) into acts, and the cos and
    sin of its turn into ca, sa: the first of the step's passes over the agents (docs/speed.md,
    "The step in passes": the arithmetic passes after it vectorise across agents)."""
    for i in range(states.shape[0]):
        a = pick_action(cum, states[i] * m, m, u[i])
        acts[i] = a
        ua = np.uint64(a)
        ca[i] = cos_a[ua]
        sa[i] = sin_a[ua]


@njit(cache=True, inline="always")
def count_all(states, acts, live, scount, acount):
    """The state and action counts of the agents with live[i] != 0; the others' action becomes 0."""
    for i in range(states.shape[0]):
        if live[i] != 0:
            scount[np.uint64(states[i])] += 1
            acount[np.uint64(acts[i])] += 1
        else:
            acts[i] = 0


@njit(cache=True, inline="always")
def move_all(px, py, hx, hy, ca, sa, step, live):
    """:func:`turn_move` of every agent with live[i] != 0 (a branch-free pass: it vectorises)."""
    for i in range(px.shape[0]):
        npx, npy, nhx, nhy = turn_move(px[i], py[i], hx[i], hy[i], ca[i], sa[i], step)
        keep = live[i] == 0
        px[i] = px[i] if keep else npx
        py[i] = py[i] if keep else npy
        hx[i] = hx[i] if keep else nhx
        hy[i] = hy[i] if keep else nhy


@njit(cache=True, inline="always")
def turn_move(px, py, hx, hy, c, s, step):
    """Heading rotated by the turn (cos c, sin s; not renormalised), then a move of ``step``."""
    nhx = c * hx - s * hy
    nhy = s * hx + c * hy
    return px + step * nhx, py + step * nhy, nhx, nhy


@njit(cache=True, inline="always")
def reward_all(px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before, sign_dist, cone):
    """Every agent's reward after its move into R (docs/model.md section 7, pssim.model.rewards), and
    its distance to the target (tx, ty) into dprev where live[i] != 0.

    R[i] = w_d D + w_o cos: D = (d_prev - d_now) / step, or its sign with ``sign_dist``; cos =
    dot / d_cos (0 when d_cos = 0, on the target) with the heading after the turn and the new
    position's direction to the target (dot, d_now), or with ``cos_before`` the heading before the
    turn and the old position's (dotb[i], dprev[i]); with ``cone`` 0 when the target is outside the
    aligned cone after the move. dprev holds the distances before the move. Compiled C
    (``pssim_reward_all``, float32 arrays ``pssim_reward_all_f32``, in ``pssim/fast/_cknn.c``, the
    one implementation): there it vectorises across agents, inside the fused loop numba's code for
    it stayed scalar (docs/speed.md).
    """
    if not (px.flags.c_contiguous and py.flags.c_contiguous and hx.flags.c_contiguous and hy.flags.c_contiguous
            and dprev.flags.c_contiguous and dotb.flags.c_contiguous and R.flags.c_contiguous
            and live.flags.c_contiguous):
        raise ValueError("reward_all: every array must be C-contiguous")
    n = px.shape[0]
    if (py.shape[0] < n or hx.shape[0] < n or hy.shape[0] < n or dprev.shape[0] < n or dotb.shape[0] < n
            or R.shape[0] < n or live.shape[0] < n):
        raise ValueError("reward_all: an array is shorter than px")
    _reward_by_dtype(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th,
                     1 if cos_before else 0, 1 if sign_dist else 0, 1 if cone else 0)


def _reward_by_dtype(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd,
                     cone):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (reward_all)")


@overload(_reward_by_dtype, inline="always")
def _reward_by_dtype_impl(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd, cone):
    if px.dtype == types.float32:
        def f32(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd, cone):
            reward_all_c_f32(n, px.ctypes, py.ctypes, hx.ctypes, hy.ctypes, dprev.ctypes, dotb.ctypes, R.ctypes,
                             live.ctypes, np.float32(tx), np.float32(ty), np.float32(w_d), np.float32(w_o),
                             np.float32(step), np.float32(cos_th), cb, sd, cone)
        return f32

    def f64(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd, cone):
        reward_all_c(n, px.ctypes, py.ctypes, hx.ctypes, hy.ctypes, dprev.ctypes, dotb.ctypes, R.ctypes, live.ctypes,
                     np.float64(tx), np.float64(ty), np.float64(w_d), np.float64(w_o), np.float64(step),
                     np.float64(cos_th), cb, sd, cone)
    return f64


@njit(cache=True, inline="always")
def glow_mark(G, i, idx, q, c, lazy):
    """Agent i's glow after one step: damped by q = 1 - eta and its pair idx = s*m + a marked.

    Lazy: G holds G_true * c, damping is in c (the caller divides c by q each step), the mark
    adds c. Dense: every entry times q, then + 1.
    """
    if lazy:
        G[i, idx] += c
    else:
        for e in range(G.shape[1]):
            G[i, e] = q * G[i, e]
        G[i, idx] += fl(1.0, G)


@njit(cache=True)
def h_update(Hf, G, R, upd, cum, ns, m, gamma, h_min, div_n, inv_c):
    """H <- max(H - gamma (H - 1) + (inv_c * sum_i R_i G_i) / div_n, h_min), then the row sums.

    G (N, P) holds each agent's glow (rows padded to P, a multiple of 8, with zeros); the
    sum is added in agent order i = 0, 1, ... from 0.0. inv_c = 1/c for lazily scaled glow (a
    power of two: exact), else 1; div_n = N for "mean" aggregation, else 1. ``cum`` receives the
    new row sums for the next draw (:func:`row_cumsums`' order). Compiled C (``pssim_h_update``
    in ``pssim/fast/_cknn.c``, the one implementation; float32 arrays: ``pssim_h_update_f32``):
    on AVX2 the sum keeps its accumulators in registers across the agents (docs/speed.md).
    """
    if not (Hf.flags.c_contiguous and G.flags.c_contiguous and R.flags.c_contiguous and upd.flags.c_contiguous
            and cum.flags.c_contiguous):
        raise ValueError("h_update: H, G, R, upd and cum must be C-contiguous")
    if R.shape[0] < G.shape[0] or upd.shape[0] < G.shape[1] or Hf.shape[0] < ns * m or cum.shape[0] < ns * m:
        raise ValueError("h_update: an array is shorter than G's rows, its entries or ns * m")
    _h_update_by_dtype(G.shape[0], G.shape[1], ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c)


def _h_update_by_dtype(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):  # pragma: no cover
    raise NotImplementedError("compiled code only (h_update)")


@overload(_h_update_by_dtype, inline="always")
def _h_update_by_dtype_impl(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):
    if Hf.dtype == types.float32:
        def f32(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):
            h_update_c_f32(n, P, ns, m, Hf.ctypes, G.ctypes, R.ctypes, upd.ctypes, cum.ctypes, np.float32(gamma),
                           np.float32(h_min), np.float32(div_n), np.float32(inv_c))
        return f32

    def f64(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):
        h_update_c(n, P, ns, m, Hf.ctypes, G.ctypes, R.ctypes, upd.ctypes, cum.ctypes, np.float64(gamma),
                   np.float64(h_min), np.float64(div_n), np.float64(inv_c))
    return f64


@njit(cache=True)
def renormalise_glow(G, inv_c):
    """Lazily scaled glow back to scale 1; entries below 2**FLUSH_EXP (float32: 2**FLUSH_EXP32)
    become 0."""
    lim = flush_limit(G)
    for i in range(G.shape[0]):
        for e in range(G.shape[1]):
            g = G[i, e] * inv_c
            G[i, e] = g if g >= lim else fl(0.0, G)
