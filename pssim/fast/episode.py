"""The fused episode loop (numba): training and frozen evaluation of the point-agent model.

:func:`episode_loop` runs ``nsteps`` steps of docs/model.md sections 1-7 in one compiled
call, built from the primitives of :mod:`pssim.fast.knn` and :mod:`pssim.fast.step` (the
same ones the frozen World-interface rollout uses through :mod:`pssim.fast.decide`). Seeding,
drawing the random numbers and the result record are the caller's (:mod:`pssim.episode`).

Per step: neighbour sets, percept states, then per agent: action, turn and move, reward and
glow; then the H update (learning only). Headings are rotated by per-action cos/sin
computed once with numpy from :func:`pssim.model.action_turns_rad`.

Precision: the loop compiles once per dtype of the state. With float32 positions, headings,
glow, rewards and the float scalars (step, cos_th, theta_th, q, div_n, w_d, w_o, scale; the
caller's :func:`pssim.episode.run_fast_episode` casts them) every per-agent operation is float32
(constants by :func:`pssim.fast.step.fl`), and so is the H update's sum over agents. Deliberately
float64 in either: H itself, gamma and h_min (the H update's additions and the row sums' totals,
stored as float32 for the draw: float32 H swallowed the increments late in a paper run,
docs/results/protocol_float32), the target's position (tx + vx dt t, cast to the state's type once
per step), the reward sum ``acc`` (reported, not learned from), the running-mean baseline's
scalars ``rstate`` and the arrival test's radius.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .knn import knn_brute_raw, knn_grid_all
from .sense import draw_step, ring_states, sense_ring
from .step import act_all_raw, check_loop_arrays, fl, glow_mark, h_update_raw, percept_all, renorm_limit
from .step import renormalise_glow
from .step import reward_all_raw, row_cumsums

#: where a removed agent is parked (after_arrival "remove"): far beyond any scenario's extent
PARK = 1e12


@njit(cache=True)
def episode_loop(H, sw, mo, ln, tr, U, NZ, use_noise, t0, nsteps, use_grid, kws, status, sn):
    """``nsteps`` steps from step t0; every array is updated in place (state persists across calls).

    Args:
        H: (9, m) shared edge weights (updated when ``ln.learn``).
        sw: the agents, a :class:`pssim.fast.records.Swarm`: px, py, hx, hy (N,) positions and
            heading vectors; nbrs (N, k) neighbour sets; have_nbrs int64[1], 1 once nbrs holds
            last step's sets; scount, acount (9,), (m,) state and action counts.
        mo: a :class:`pssim.fast.records.Motion`: cos_a, sin_a (m,) cos and sin of each
            action's turn; tx, ty, vx, vy, dt the target at t = 0, its velocity and the control
            period; step the step length v * dt; cos_th, theta_th the percept threshold.
        ln: a :class:`pssim.fast.records.Learning` with the fields below, learn to rstate.
        tr: a :class:`pssim.fast.records.Trace`: do_trace, trace_p, trace_h, trace_sa below.
        U: (nsteps, N) uniforms; NZ: (nsteps, N, 2) angle noise, radians (read if use_noise).
        G: (N, P) glow, rows padded to P >= 9m (a multiple of 8) with zeros; (1, 1) if not learning.
        q: 1 - eta; lazy: lazily scaled glow (q a power of two); div_n: N for "mean", else 1.
        gamma: the per-step damping (0 when the damping is per episode: the caller's).
        sign_dist: the distance reward is the sign of the distance change (distance_reward "sign").
        cos_before: the cosine uses the heading before the turn and the direction from the old
            position to the target at t (cosine_heading "before").
        scale: [c, 1/c] of the lazy glow (the state's float type).  acc: float64[1], the sum of rewards.
        dprev: (N,) distance to the target at the current positions (set here when t0 == 0).
        scount, acount: (9,), (m,) state and action counts.
        arrived: (N,) int64, 1 once an agent has arrived (persists across calls).
        rules: int64[4], the training readings of docs/model.md 6.1 (read when ``learn``):
            after_arrival (0 learn, 1 stop, 2 remove), episode_end (0 steps, 1 first arrival,
            2 last arrival), reward_baseline (0 none, 1 running mean, 2 cone), glow (0 per
            agent, 1 shared: G is then (1, P)).
        rstate: float64[4] = [arrival radius squared, baseline rate, baseline b, 1 once b is set].
        status: int64[2] receives [steps run in this call, 1 if the episode ended early].
            A removed agent is parked at (PARK + 1e6 i, PARK), out of every other agent's
            neighbour set while more than k agents remain, and skipped.
        trace_p, trace_h: (nsteps, N, 2) positions/headings after each step; trace_sa:
            (nsteps, N, 2) int64 states and actions (written if do_trace).
        kws: the tuple from :func:`pssim.fast.knn.knn_workspace`.
        sn: the perception model, a :class:`pssim.fast.records.Sensing` record (docs/model.md
            16.1; ``sn.perceive`` False: the exact percept); ``sn.nd2`` (N, k) receives the
            kNN's squared distances when the range is in use.
    """
    px, py, hx, hy, nbrs, have_nbrs, scount, acount = sw
    cos_a, sin_a = mo.cos_a, mo.sin_a
    tx, ty, vx, vy, dt, step, cos_th, theta_th = mo.tx, mo.ty, mo.vx, mo.vy, mo.dt, mo.step, mo.cos_th, mo.theta_th
    learn, q, lazy, gamma, h_min, div_n, w_d, w_o = ln.learn, ln.q, ln.lazy, ln.gamma, ln.h_min, ln.div_n, ln.w_d, ln.w_o
    sign_dist, cos_before, G, scale, acc, dprev = ln.sign_dist, ln.cos_before, ln.G, ln.scale, ln.acc, ln.dprev
    arrived, rules, rstate = ln.arrived, ln.rules, ln.rstate
    do_trace, trace_p, trace_h, trace_sa = tr
    n = px.shape[0]
    k = nbrs.shape[1]
    ns, m = H.shape
    nsm = ns * m
    perceive, use_range, r2, lat, ring, nd2 = sn.perceive, sn.use_range, sn.r2, sn.lat, sn.ring, sn.nd2
    use_loss, loss_thr, use_berr, btab, use_terr, ttab = sn.use_loss, sn.loss_thr, sn.use_berr, sn.btab, sn.use_terr, sn.ttab
    pst, lost, bc, bs, tc, ts = sn.pst, sn.lost, sn.bc, sn.bs, sn.tc, sn.ts
    want_d2 = perceive and use_range  # the range test reads the kNN's squared distances
    row, bd, bi, cell_of, items, start_buf, xs, ys = kws
    # the compiled passes' preconditions, checked once per call (their _raw wrappers do not check)
    check_loop_arrays(px, py, hx, hy, nbrs, U, nsteps, cos_a, sin_a, scount, acount, ns, row, nd2, want_d2, use_grid)
    if not (H.flags.c_contiguous and G.flags.c_contiguous and dprev.flags.c_contiguous):
        raise ValueError("episode_loop: H, G and dprev must be C-contiguous")
    if dprev.shape[0] != n or acount.shape[0] != m or (learn and G.shape[1] < nsm):
        raise ValueError("episode_loop: dprev, the action counts or the glow do not match N, m or 9 m")
    upd = np.empty(G.shape[1], G.dtype)
    R = np.empty(n, px.dtype)
    states = np.empty(n, dtype=np.int64)
    acts = np.empty(n, dtype=np.int64)
    live = np.ones(n, dtype=np.int64)
    dotb = np.zeros(n, px.dtype)  # the cosine_heading "before" dots (zeros: the reward pass loads it either way)
    cum = np.empty(nsm, px.dtype)  # the draw's row sums in the state's type (H is float64 in either)
    zero = fl(0.0, px)
    one = fl(1.0, scale)
    renorm = renorm_limit(G)
    Hf = H.reshape(nsm)
    row_cumsums(Hf, cum, ns, m)
    c = scale[0]
    ic = scale[1]
    racc = acc[0]
    if t0 == 0:
        for i in range(n):
            ax = fl(tx, px) - px[i]
            ay = fl(ty, px) - py[i]
            dprev[i] = math.sqrt(ax * ax + ay * ay)
    after = rules[0] if learn else 0
    end = rules[1] if learn else 0
    base_mode = rules[2] if learn else 0
    shared = learn and rules[3] == 1
    track = after != 0 or end != 0
    ar2 = rstate[0]
    rate = rstate[1]
    status[0] = 0
    status[1] = 0
    for ls in range(nsteps):
        t = t0 + ls
        tx0 = fl(tx + vx * dt * t, px)
        ty0 = fl(ty + vy * dt * t, px)
        tx1 = fl(tx + vx * dt * (t + 1), px)
        ty1 = fl(ty + vy * dt * (t + 1), px)
        # neighbour sets (a direct call per method: a dispatching helper in between, inlined or
        # not, measured 3-10% slower at N = 20)
        if use_grid:
            knn_grid_all(px, py, k, nbrs, have_nbrs[0] != 0, bd, bi, cell_of, items, start_buf, xs, ys,
                          nd2, want_d2)
        else:
            knn_brute_raw(px, py, k, nbrs, have_nbrs[0] != 0, row, nd2, want_d2)
        have_nbrs[0] = 1
        # the percept states (written out here and in the other loop: through a helper taking the
        # Sensing record, inlined or not, training ran 3-7% slower, docs/speed.md)
        if perceive:
            size = lat + 1
            draw_step(pst, n, k, use_loss, loss_thr, use_berr, btab, use_terr, ttab, lost, bc, bs, tc, ts)
            sense_ring(px, py, hx, hy, nbrs, nd2, tx0, ty0, use_range, r2, use_loss, lost, use_berr, bc, bs,
                       use_terr, tc, ts, ring, t % size)
            ring_states(ring, max(0, t - lat) % size, cos_th, theta_th, NZ[ls], use_noise, states)
        elif use_noise:
            percept_all(px, py, hx, hy, nbrs, tx0, ty0, cos_th, theta_th, NZ[ls], True, states)
        if learn and lazy:
            c = c / q
            ic = ic * q
        if shared and not lazy:
            for e in range(G.shape[1]):
                G[0, e] = q * G[0, e]
        # the agents' actions, moves and rewards in passes over the agents: the arithmetic ones
        # vectorise across agents (one loop per agent with the draw, counts and glow in it ran
        # about twice as long; docs/speed.md, "The step in passes")
        if after == 2:
            for i in range(n):
                live[i] = 1 - arrived[i]  # a removed agent is out of the world: no draw counted, no move
        # (without a perception model or noise the exact percept is the first of these passes)
        act_all_raw(nbrs, px, py, hx, hy, tx0, ty0, cos_th, not (perceive or use_noise), states, cum, U[ls], cos_a,
                    sin_a, live, acts, scount, acount, dotb, step, cos_before)
        if learn:
            reward_all_raw(px, py, hx, hy, dprev, dotb, R, live, tx1, ty1, w_d, w_o, step, cos_th, cos_before,
                           sign_dist, base_mode == 2)
        else:
            for i in range(n):
                wx = tx1 - px[i]
                wy = ty1 - py[i]
                d_now = math.sqrt(wx * wx + wy * wy)
                dprev[i] = d_now if live[i] != 0 else dprev[i]
        if learn:
            for i in range(n):  # in agent order: the reward sum and the glow
                if live[i] == 0:
                    R[i] = zero
                    continue
                racc += R[i]
                learner = after == 0 or arrived[i] == 0
                if not learner:
                    R[i] = zero
                idx = states[i] * m + acts[i]
                if shared:
                    if learner:
                        G[0, idx] += c if lazy else one
                else:
                    glow_mark(G, i, idx, q, c, lazy)
        if learn and base_mode == 1:
            tot = 0.0
            cnt = 0
            for i in range(n):
                if after == 0 or arrived[i] == 0:
                    tot += R[i]
                    cnt += 1
            if cnt > 0:
                mean = tot / cnt
                if rstate[3] == 0.0:
                    rstate[2] = mean
                    rstate[3] = 1.0
                b = rstate[2]
                for i in range(n):
                    if after == 0 or arrived[i] == 0:
                        R[i] = R[i] - b
                rstate[2] = b + rate * (mean - b)
        if shared:  # one glow row: the H update reads R[0], the group's summed reward
            tot = zero
            for i in range(n):
                tot += R[i]
            R[0] = tot
        if learn:  # one call site (a call in each branch kept numba's reference counting in the loop)
            h_update_raw(Hf, G, R, upd, cum, ns, m, gamma, h_min, div_n, ic if lazy else one)
        if learn and lazy and c > renorm:  # the shared glow too (before: its scale overflowed after ~1024 steps)
            renormalise_glow(G, ic)
            c = one
            ic = one
        if do_trace:
            for i in range(n):
                trace_sa[ls, i, 0] = states[i]
                trace_sa[ls, i, 1] = acts[i]
                trace_p[ls, i, 0] = px[i]
                trace_p[ls, i, 1] = py[i]
                trace_h[ls, i, 0] = hx[i]
                trace_h[ls, i, 1] = hy[i]
        status[0] = ls + 1
        if track:
            n_arr = 0
            for i in range(n):
                if arrived[i] == 0:
                    wx = tx1 - px[i]
                    wy = ty1 - py[i]
                    if wx * wx + wy * wy <= ar2:
                        arrived[i] = 1
                        if after == 2:
                            px[i] = PARK + 1e6 * i
                            py[i] = PARK
                n_arr += arrived[i]
            if (end == 1 and n_arr > 0) or (end == 2 and n_arr == n) or (after == 2 and n - n_arr <= k):
                status[1] = 1
                break
    scale[0] = c
    scale[1] = ic
    acc[0] = racc
