"""The per-step primitives of the fast path, shared by training and frozen rollouts.

Each is the compiled form of one equation of :mod:`pssim.model` (docs/model.md):

- :func:`percept_all` - the 9-state percept (section 2): trig-free without noise (C), the noisy
  signed angles with it (:func:`noisy_state`); :func:`bin_states` the same binning of perceived
  vectors (the perception models');
- :func:`row_cumsums`, :func:`pick_all` - action sampling (section 4);
- :func:`act_all_raw` - one step's percept, draw, counts, turn and move (sections 2-4; the turn
  and move of section 3);
- :func:`reward_all` - the composite reward (section 7);
- :func:`glow_mark` - the glow (section 5), dense or lazily scaled;
- :func:`h_update` - the H update from every agent's glow (section 6).

The per-agent passes are compiled C (``pssim/fast/_cknn.c``, called by name; the one
implementation of each), reached through thin wrappers: the public ones check their arrays
(C-contiguous, long enough) and raise ValueError; the ``_raw`` ones used inside the fused loops
do not (the loops check their arrays once per call: a check's branch in the loop kept numba from
pruning the atomic reference counting of every array passed, 7% of a step at N = 20,
docs/speed.md). Scalar helpers are ``inline="always"`` (a non-inlined call passing arrays costs
atomic reference counting, more than the work in a per-agent loop). Everything is float64
without ``fastmath``, or float32 when the state is (the agent config's ``precision``,
docs/speed.md): numba compiles each kernel once per dtype, and every float constant is written
:func:`fl` (the state's float type), so a float32 kernel has no float64 arithmetic in it; the
C entries come in a float64 and a float32 form.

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
from numba.core.errors import TypingError

from .cknn import act_all_c, act_all_c_f32, bin_states_c, bin_states_c_f32, h_update_c, h_update_c_f32
from .cknn import c_entry
from .cknn import knn_ws_c
from .cknn import percept_all_c, percept_all_c_f32, pick_all_c, pick_all_c_f32, ptr, reward_all_c, reward_all_c_f32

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
def noisy_state(h0, h1, ux, uy, wx, wy, theta_th, noise_n, noise_t):
    """The state 3 s_n + s_t of one agent with heading (h0, h1), neighbour vector u and target
    vector w under sensory noise (docs/model.md section 2): the noisy signed angles binned by
    theta_th. Without noise the trig-free binning of :func:`bin_states` (compiled C)."""
    return 3 * bin_noisy(h0, h1, ux, uy, noise_n, theta_th) + bin_noisy(h0, h1, wx, wy, noise_t, theta_th)


@njit(cache=True)
def percept_all(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) into out from the neighbour sets nbrs (N, k), ascending index.

    noise: (N, 2) radians (column 0 neighbours, 1 target), read only if use_noise. Without noise
    the trig-free exact percept, compiled C (``pssim_percept_all``, float32 state
    ``pssim_percept_all_f32``, in ``pssim/fast/_cknn.c``: the one implementation; u the sum of the
    neighbours' headings in set order, aligned iff h.r >= cos_th |r| or r = 0, else left iff
    h x r > 0; its square roots vectorised across agents, docs/speed.md).
    """
    n = px.shape[0]
    k = nbrs.shape[1]
    if not use_noise:
        if not (px.flags.c_contiguous and py.flags.c_contiguous and hx.flags.c_contiguous and hy.flags.c_contiguous
                and nbrs.flags.c_contiguous and out.flags.c_contiguous):
            raise ValueError("percept_all: px, py, hx, hy, nbrs and out must be C-contiguous")
        if py.shape[0] < n or hx.shape[0] < n or hy.shape[0] < n or nbrs.shape[0] < n or out.shape[0] < n:
            raise ValueError("percept_all: an array is shorter than px")
        percept_all_raw(nbrs, px, py, hx, hy, tx, ty, cos_th, out)
        return
    for i in range(n):
        ux = fl(0.0, hx)
        uy = fl(0.0, hx)
        for s in range(k):
            j = np.uint64(nbrs[i, s])  # unsigned: no negative-index wraparound per element
            ux += hx[j]
            uy += hy[j]
        out[i] = noisy_state(hx[i], hy[i], ux, uy, tx - px[i], ty - py[i], theta_th, noise[i, 0], noise[i, 1])


@njit(cache=True, inline="always")
def percept_all_raw(nbrs, px, py, hx, hy, tx, ty, cos_th, out):
    """:func:`percept_all` without noise and without its checks (C-contiguous arrays of at least
    px's length: the fused loops check theirs once per call; the checks' branches kept numba from
    pruning the reference counting of every array passed, docs/speed.md)."""
    _c_percept(px.shape[0], nbrs.shape[1], nbrs, px, py, hx, hy, tx, ty, cos_th, out)


def _c_percept(n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, out):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (percept_all)")


@overload(_c_percept, inline="always")
def _c_percept_impl(n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, out):
    fn, T = c_entry(px, percept_all_c, percept_all_c_f32)
    return lambda n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, out: fn(
        n, k, ptr(nbrs), ptr(px), ptr(py), ptr(hx), ptr(hy), T(tx), T(ty), T(cos_th), ptr(out))


@njit(cache=True)
def bin_states(h0, h1, ux, uy, wx, wy, cos_th, out):
    """Percept states (N,) into out from perceived vectors without noise: heading (h0, h1),
    neighbour vector (ux, uy), target vector (wx, wy), each (N,) with one common stride (columns
    of a latency ring's (N, 6) slot, or separate arrays). :func:`percept_all`'s binning, compiled C
    (``pssim_bin_states``: the one implementation)."""
    n = h0.shape[0]
    sz = h0.itemsize
    st = h0.strides[0]
    if (h1.strides[0] != st or ux.strides[0] != st or uy.strides[0] != st or wx.strides[0] != st
            or wy.strides[0] != st or st <= 0 or st % sz != 0 or not out.flags.c_contiguous):
        raise ValueError("bin_states: the six vectors need one positive stride and out must be C-contiguous")
    if (h1.shape[0] < n or ux.shape[0] < n or uy.shape[0] < n or wx.shape[0] < n or wy.shape[0] < n
            or out.shape[0] < n):
        raise ValueError("bin_states: an array is shorter than h0")
    _c_bins(n, st // sz, h0, h1, ux, uy, wx, wy, cos_th, out)


def _c_bins(n, st, h0, h1, ux, uy, wx, wy, cos_th, out):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (bin_states)")


@overload(_c_bins, inline="always")
def _c_bins_impl(n, st, h0, h1, ux, uy, wx, wy, cos_th, out):
    fn, T = c_entry(h0, bin_states_c, bin_states_c_f32)
    return lambda n, st, h0, h1, ux, uy, wx, wy, cos_th, out: fn(
        n, st, ptr(h0), ptr(h1), ptr(ux), ptr(uy), ptr(wx), ptr(wy), T(cos_th), ptr(out))


@njit(cache=True)
def vector_states(h0, h1, ux, uy, wx, wy, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) into out from perceived vectors (heading, neighbour and target vectors,
    each (N,) with one common stride), binned as :func:`percept_all` bins: :func:`bin_states`
    without noise, :func:`noisy_state` with the sensory noise (N, 2) radians (read if use_noise).
    The latency ring's states (:func:`pssim.fast.sense.ring_states`) and the World path's
    (:func:`pssim.perception.decide_from_percept`) both come from here."""
    if not use_noise:
        bin_states(h0, h1, ux, uy, wx, wy, cos_th, out)
        return
    for i in range(h0.shape[0]):
        out[i] = noisy_state(h0[i], h1[i], ux[i], uy[i], wx[i], wy[i], theta_th, noise[i, 0], noise[i, 1])


@njit(cache=True)
def row_cumsums(Hf, cum, ns, m):
    """cum[s*m + a] = h[s,0] + ... + h[s,a], added left to right (Hf, cum: flat (ns*m,))."""
    for s in range(ns):
        run = fl(0.0, Hf)
        for a in range(m):
            run += Hf[s * m + a]
            cum[s * m + a] = run


@njit(cache=True)
def pick_all(cum, states, u, m, acts):
    """Every agent's action into acts (docs/model.md section 4): the smallest a with
    cum[s m + a] > u[i] cum[s m + m - 1] for its state s (the row's running sums,
    :func:`row_cumsums`), else m - 1. Compiled C (``pssim_pick_all``: the one implementation, a
    count of the row's entries at most u[i] times its total)."""
    n = states.shape[0]
    if not (cum.flags.c_contiguous and states.flags.c_contiguous and u.flags.c_contiguous
            and acts.flags.c_contiguous):
        raise ValueError("pick_all: cum, states, u and acts must be C-contiguous")
    if u.shape[0] < n or acts.shape[0] < n or cum.shape[0] < 9 * m or m < 1:
        raise ValueError("pick_all: an array is shorter than states or 9 m")
    for i in range(n):
        if states[i] < 0 or states[i] > 8:
            raise ValueError("pick_all: a state outside 0..8")
    _c_pick(n, m, cum, states, u, acts)


def _c_pick(n, m, cum, states, u, acts):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (pick_all)")


@overload(_c_pick, inline="always")
def _c_pick_impl(n, m, cum, states, u, acts):
    fn, _ = c_entry(cum, pick_all_c, pick_all_c_f32)
    return lambda n, m, cum, states, u, acts: fn(n, m, ptr(cum), ptr(states), ptr(u), ptr(acts))


@njit(cache=True, inline="always")
def check_loop_arrays(px, py, hx, hy, nbrs, U, nsteps, cos_a, sin_a, scount, acount, ns, row, nd2, want_d2, use_grid):
    """The preconditions of the ``_raw`` passes, checked once per call of a fused loop
    (:func:`pssim.fast.episode.episode_loop`, :func:`pssim.fast.rollout.rollout_loop`): C-contiguous
    positions, headings, neighbour sets, uniforms U (at least ``nsteps`` rows of N), turn tables of m
    (= len(acount)) and the kNN's workspace of at least pssim_knn_ws_size(N, k) doubles (brute force);
    9 states; with ``want_d2`` nd2 (N, k). ValueError otherwise."""
    n, k = nbrs.shape
    m = acount.shape[0]
    if not (px.flags.c_contiguous and py.flags.c_contiguous and hx.flags.c_contiguous and hy.flags.c_contiguous
            and nbrs.flags.c_contiguous and U.flags.c_contiguous and cos_a.flags.c_contiguous
            and sin_a.flags.c_contiguous and row.flags.c_contiguous and nd2.flags.c_contiguous):
        raise ValueError("fused loop: its arrays must be C-contiguous")
    if (px.shape[0] != n or py.shape[0] != n or hx.shape[0] != n or hy.shape[0] != n or U.shape[0] < nsteps
            or U.shape[1] != n or cos_a.shape[0] != m or sin_a.shape[0] != m or scount.shape[0] != 9 or ns != 9
            or (not use_grid and row.shape[0] < knn_ws_c(n, k)) or (want_d2 and nd2.shape[0] != n)):
        raise ValueError("fused loop: an array's shape does not match N, k, m or the steps")


@njit(cache=True, inline="always")
def act_all_raw(nbrs, px, py, hx, hy, tx0, ty0, cos_th, do_percept, states, cum, u, cos_a, sin_a, live, acts, scount,
                acount, dotb, step, cos_before):
    """One step's per-agent passes before the reward, in place (docs/model.md sections 2-4): with
    ``do_percept`` every agent's exact percept state into ``states`` (:func:`percept_all` without
    noise), else ``states`` is read; every agent's action into acts (:func:`pick_all` with its
    uniform u[i]); the state and action counted for live[i] != 0 (the others' action 0); with
    ``cos_before`` dotb[i] = h . (tx0 - px, ty0 - py) before the move; the heading turned by the
    action's (cos_a, sin_a) (not renormalised) and a move of ``step`` for live agents. Compiled C
    (``pssim_act_all``, float32 state ``pssim_act_all_f32``: the one implementation of the turn
    and move, pssim.model.move). No checks: the fused loops check their arrays once per call
    (C-contiguous; px's length for the per-agent arrays, N >= 1 rows of nbrs, 9 m of cum, m of
    cos_a and sin_a)."""
    _c_act(px.shape[0], nbrs.shape[1], cos_a.shape[0], nbrs, px, py, hx, hy, tx0, ty0, cos_th,
           1 if do_percept else 0, states, cum, u, cos_a, sin_a, live, acts, scount, acount, dotb, step,
           1 if cos_before else 0)


def _c_act(n, k, m, nbrs, px, py, hx, hy, tx0, ty0, cos_th, dp, states, cum, u, cos_a, sin_a, live, acts, scount,
           acount, dotb, step, cb):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (act_all_raw)")


@overload(_c_act, inline="always")
def _c_act_impl(n, k, m, nbrs, px, py, hx, hy, tx0, ty0, cos_th, dp, states, cum, u, cos_a, sin_a, live, acts, scount,
                acount, dotb, step, cb):
    fn, T = c_entry(px, act_all_c, act_all_c_f32)

    def impl(n, k, m, nbrs, px, py, hx, hy, tx0, ty0, cos_th, dp, states, cum, u, cos_a, sin_a, live, acts, scount,
             acount, dotb, step, cb):
        fn(n, k, m, ptr(nbrs), ptr(px), ptr(py), ptr(hx), ptr(hy), T(tx0), T(ty0), T(cos_th), dp, ptr(states),
           ptr(cum), ptr(u), ptr(cos_a), ptr(sin_a), ptr(live), ptr(acts), ptr(scount), ptr(acount), ptr(dotb),
           T(step), cb)
    return impl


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
    reward_all_raw(px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before, sign_dist, cone)


@njit(cache=True, inline="always")
def reward_all_raw(px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before, sign_dist, cone):
    """:func:`reward_all` without its checks (the fused loops check their arrays once per call)."""
    _reward_by_dtype(px.shape[0], px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th,
                     1 if cos_before else 0, 1 if sign_dist else 0, 1 if cone else 0)


def _reward_by_dtype(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd,
                     cone):  # pragma: no cover - compiled only
    raise NotImplementedError("compiled code only (reward_all)")


@overload(_reward_by_dtype, inline="always")
def _reward_by_dtype_impl(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd, cone):
    fn, T = c_entry(px, reward_all_c, reward_all_c_f32)
    return lambda n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cb, sd, cone: fn(
        n, ptr(px), ptr(py), ptr(hx), ptr(hy), ptr(dprev), ptr(dotb), ptr(R), ptr(live), T(tx), T(ty), T(w_d), T(w_o),
        T(step), T(cos_th), cb, sd, cone)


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
    in ``pssim/fast/_cknn.c``, the one implementation; float32 glow: ``pssim_h_update_f32``, the
    sum over agents, inv_c and div_n in float32, R, upd and cum float32, H float64 in both, with
    gamma, h_min and the row sums' totals): on AVX2 the sum keeps its accumulators in registers
    across the agents (docs/speed.md).
    """
    if not (Hf.flags.c_contiguous and G.flags.c_contiguous and R.flags.c_contiguous and upd.flags.c_contiguous
            and cum.flags.c_contiguous):
        raise ValueError("h_update: H, G, R, upd and cum must be C-contiguous")
    if R.shape[0] < G.shape[0] or upd.shape[0] < G.shape[1] or Hf.shape[0] < ns * m or cum.shape[0] < ns * m:
        raise ValueError("h_update: an array is shorter than G's rows, its entries or ns * m")
    h_update_raw(Hf, G, R, upd, cum, ns, m, gamma, h_min, div_n, inv_c)


@njit(cache=True, inline="always")
def h_update_raw(Hf, G, R, upd, cum, ns, m, gamma, h_min, div_n, inv_c):
    """:func:`h_update` without its checks (the fused loops check their arrays once per call)."""
    _h_update_by_dtype(G.shape[0], G.shape[1], ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c)


def _h_update_by_dtype(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):  # pragma: no cover
    raise NotImplementedError("compiled code only (h_update)")


@overload(_h_update_by_dtype, inline="always")
def _h_update_by_dtype_impl(n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c):
    if Hf.dtype != types.float64:
        raise TypingError("h_update: H is float64 (with float32 glow too)")
    fn, T = c_entry(G, h_update_c, h_update_c_f32)
    return lambda n, P, ns, m, Hf, G, R, upd, cum, gamma, h_min, div_n, inv_c: fn(
        n, P, ns, m, ptr(Hf), ptr(G), ptr(R), ptr(upd), ptr(cum), np.float64(gamma), np.float64(h_min), T(div_n),
        T(inv_c))


@njit(cache=True)
def renormalise_glow(G, inv_c):
    """Lazily scaled glow back to scale 1; entries below 2**FLUSH_EXP (float32: 2**FLUSH_EXP32)
    become 0."""
    lim = flush_limit(G)
    for i in range(G.shape[0]):
        for e in range(G.shape[1]):
            g = G[i, e] * inv_c
            G[i, e] = g if g >= lim else fl(0.0, G)
