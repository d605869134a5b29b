"""The fused frozen rollout of the point-agent world (numba): decisions, moves and per-step metrics.

:func:`rollout_loop` runs ``nsteps`` control steps of a frozen PS policy in the paper's world
(docs/model.md sections 1-4, no perception model, no arena) in one compiled call and measures
the group after every step, exactly as :func:`pssim.rollout.rollout` does through the
``World`` interface with a :class:`pssim.rollout.PSController` and
:class:`pssim.kinematic.KinematicWorld`:

- neighbour sets (:mod:`pssim.fast.knn`), percept states, action draw, the turn and the move
  (:func:`pssim.fast.step.act_all_raw`, compiled C; the world's :func:`pssim.model.move` with
  the same roundings), the same passes over the agents as the fused episode
  :func:`pssim.fast.episode.episode_loop`;
- then the metrics of the new state with the World path's own functions,
  :func:`pssim.fast.measure.measure_step` (polarization, elongation, centroid distance,
  arrivals, path length) and :func:`pssim.fast.measure.order_from_nearest` (the arithmetic of
  :func:`pssim.fast.measure.order_step`: longitudinal order, mean target distance): one
  implementation per equation. The nearest neighbour of the longitudinal order is read from
  the k-nearest sets of the new positions (which the next step's percept needs anyway)
  instead of a second O(N^2) scan: the same neighbour.

Seeding, drawing the random numbers (a chunk of steps at a time), dispatch and the result
record are :mod:`pssim.rollout`'s (:func:`pssim.rollout.rollout`, ``path="fast"``); tested
equal to the World path in ``tests/test_fast_rollout.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .knn import knn_brute_raw, knn_grid_all
from .measure import measure_step, order_from_nearest
from .sense import draw_step, ring_states, sense_ring
from .step import act_all_raw, check_loop_arrays, percept_all, row_cumsums


@njit(cache=True)
def rollout_loop(H, sw, mo, me, U, NZ, use_noise, t0, nsteps, use_grid, kws, sn):
    """``nsteps`` frozen steps from step t0 (t0 == 0 first measures the start state); in place.

    Per step: percept states from the neighbour sets of the current positions, action draw,
    turn and move; then the neighbour sets of the new positions (the next step's, and the
    nearest neighbour of the longitudinal order among them) and the metrics of the new state.

    Args:
        H: (9, m) frozen edge weights.
        sw: the agents, a :class:`pssim.fast.records.Swarm`: px, py, hx, hy (N,) positions and
            heading vectors (the kNN's and percept's layout); nbrs (N, k) the neighbour sets of
            the current positions (computed here when t0 == 0); scount, acount (9,), (m,) state
            and action counts (have_nbrs is not read).
        mo: a :class:`pssim.fast.records.Motion` (float64), as in
            :func:`pssim.fast.episode.episode_loop`.
        me: the measures, a :class:`pssim.fast.records.Metrics` with the fields below.
        P, Hd: (N, 2) the agents' state as rows (the metrics' layout), kept equal to sw's;
            Pold: (N, 2) scratch for the positions before the move.
        U: (nsteps, N) uniforms; NZ: (nsteps, N, 2) angle noise, radians (read if use_noise).
        kws: the tuple from :func:`pssim.fast.knn.knn_workspace`.
        arrival, path, path_at_arrival: (N,) as in :func:`pssim.fast.measure.measure_step`.
        cent: float64[2], the centroid of the last measured step (set here when t0 == 0).
        pol, elo, cdist, order, tdist: (steps + 1,), centroid (steps + 1, 2): the per-step series.
        nn: (N, 1) int64, each agent's nearest other agent (scratch).
        rec_every: keep P and Hd into rec_p, rec_h (K, N, 2) at steps divisible by it (0: never).
        sn: the perception model, a :class:`pssim.fast.records.Sensing` record, as in
            :func:`pssim.fast.episode.episode_loop`.
    """
    px, py, hx, hy, nbrs, scount, acount = sw.px, sw.py, sw.hx, sw.hy, sw.nbrs, sw.scount, sw.acount
    cos_a, sin_a, step = mo.cos_a, mo.sin_a, mo.step
    tx, ty, vx, vy, dt, cos_th, theta_th = mo.tx, mo.ty, mo.vx, mo.vy, mo.dt, mo.cos_th, mo.theta_th
    P, Hd, Pold, arrival, path, path_at_arrival = me.P, me.Hd, me.Pold, me.arrival, me.path, me.path_at_arrival
    arrival_r2, eps, cent, pol, elo, cdist, centroid = me.arrival_r2, me.eps, me.cent, me.pol, me.elo, me.cdist, me.centroid
    order, tdist, nn, rec_every, rec_p, rec_h = me.order, me.tdist, me.nn, me.rec_every, me.rec_p, me.rec_h
    n = px.shape[0]
    k = nbrs.shape[1]
    ns, m = H.shape
    perceive, use_range, r2, lat, ring, nd2 = sn.perceive, sn.use_range, sn.r2, sn.lat, sn.ring, sn.nd2
    use_loss, loss_thr, use_berr, btab, use_terr, ttab = sn.use_loss, sn.loss_thr, sn.use_berr, sn.btab, sn.use_terr, sn.ttab
    pst, lost, bc, bs, tc, ts = sn.pst, sn.lost, sn.bc, sn.bs, sn.tc, sn.ts
    want_d2 = perceive and use_range  # the range test reads the kNN's squared distances
    row, bd, bi, cell_of, items, start_buf, xs, ys = kws
    # the compiled passes' preconditions, checked once per call (their _raw wrappers do not check)
    check_loop_arrays(px, py, hx, hy, nbrs, U, nsteps, cos_a, sin_a, scount, acount, ns, row, nd2, want_d2, use_grid)
    if acount.shape[0] != m:
        raise ValueError("rollout_loop: the action counts do not match H's m")
    states = np.empty(n, dtype=np.int64)
    acts = np.empty(n, dtype=np.int64)
    live = np.ones(n, dtype=np.int64)
    dotb = np.empty(n, px.dtype)  # not written (no cosine_heading "before" in a frozen rollout)
    cum = np.empty(ns * m, px.dtype)
    row_cumsums(H.reshape(ns * m), cum, ns, m)
    out = np.empty(5)
    out2 = np.empty(2)
    if t0 == 0:
        if use_grid:
            knn_grid_all(px, py, k, nbrs, False, bd, bi, cell_of, items, start_buf, xs, ys, nd2,
                          want_d2)
        else:
            knn_brute_raw(px, py, k, nbrs, False, row, nd2, want_d2)
        _nearest_of_sets(px, py, nbrs, nn)
        _measure(0, P, Hd, tx, ty, 0.0, 0.0, False, Pold, False, arrival, path, path_at_arrival, arrival_r2, eps,
                 cent, pol, elo, cdist, centroid, order, tdist, nn, out, out2, rec_every, rec_p, rec_h)
    for ls in range(nsteps):
        t = t0 + ls
        # the percept states (written out here and in the other loop: through a helper taking the
        # Sensing record, inlined or not, training ran 3-7% slower, docs/speed.md)
        if perceive:
            size = lat + 1
            draw_step(pst, n, k, use_loss, loss_thr, use_berr, btab, use_terr, ttab, lost, bc, bs, tc, ts)
            sense_ring(px, py, hx, hy, nbrs, nd2, tx + vx * dt * t, ty + vy * dt * t, use_range, r2, use_loss, lost, use_berr, bc, bs,
                       use_terr, tc, ts, ring, t % size)
            ring_states(ring, max(0, t - lat) % size, cos_th, theta_th, NZ[ls], use_noise, states)
        elif use_noise:
            percept_all(px, py, hx, hy, nbrs, tx + vx * dt * t, ty + vy * dt * t, cos_th, theta_th, NZ[ls], True,
                        states)
        for i in range(n):
            Pold[i, 0] = px[i]
            Pold[i, 1] = py[i]
        # the compiled passes of the fused episode (the exact percept first without a perception
        # model or noise), then the draw, the counts, the turn and the move
        act_all_raw(nbrs, px, py, hx, hy, tx + vx * dt * t, ty + vy * dt * t, cos_th, not (perceive or use_noise),
                    states, cum, U[ls], cos_a, sin_a, live, acts, scount, acount, dotb, step, False)
        for i in range(n):
            P[i, 0] = px[i]
            P[i, 1] = py[i]
            Hd[i, 0] = hx[i]
            Hd[i, 1] = hy[i]
        # the new positions' neighbour sets, bounded by the last ones (a direct call per method,
        # as in the fused episode)
        if use_grid:
            knn_grid_all(px, py, k, nbrs, True, bd, bi, cell_of, items, start_buf, xs, ys, nd2,
                          want_d2)
        else:
            knn_brute_raw(px, py, k, nbrs, True, row, nd2, want_d2)
        _nearest_of_sets(px, py, nbrs, nn)
        _measure(t + 1, P, Hd, tx + vx * dt * (t + 1), ty + vy * dt * (t + 1), cent[0], cent[1], True, Pold, True,
                 arrival, path, path_at_arrival, arrival_r2, eps, cent, pol, elo, cdist, centroid, order, tdist,
                 nn, out, out2, rec_every, rec_p, rec_h)


@njit(cache=True, inline="always")
def _nearest_of_sets(px, py, nbrs, nn):
    """Each agent's nearest other agent, ties to the lower index, from its k nearest (N, k) in
    ascending index: the lexicographically smallest (squared distance, index) of all agents is
    in the set, so this is the neighbour of :func:`pssim.fast.measure.order_step`'s scan (the
    same squared distances, the same strict comparison)."""
    n, k = nbrs.shape
    for i in range(n):
        xi = px[i]
        yi = py[i]
        best = np.inf
        bj = 0
        for s in range(k):
            j = nbrs[i, s]
            dx = px[j] - xi
            dy = py[j] - yi
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                bj = j
        nn[i, 0] = bj


@njit(cache=True, inline="always")
def _measure(i, P, Hd, tx, ty, pcx, pcy, has_prev, Pold, has_prev_p, arrival, path, path_at_arrival, arrival_r2, eps,
             cent, pol, elo, cdist, centroid, order, tdist, nn, out, out2, rec_every, rec_p, rec_h):
    """Step i's metrics into the series, as :class:`pssim.rollout._Measure` stores them."""
    measure_step(P, Hd, tx, ty, pcx, pcy, has_prev, Pold, has_prev_p, arrival, path, path_at_arrival, i, arrival_r2,
                 eps, out)
    pol[i] = out[2]
    elo[i] = out[3]
    cdist[i] = out[4]
    centroid[i, 0] = out[0]
    centroid[i, 1] = out[1]
    cent[0] = out[0]
    cent[1] = out[1]
    order_from_nearest(P, Hd, tx, ty, nn, out2)
    order[i] = out2[0]
    tdist[i] = out2[1]
    if rec_every > 0 and i % rec_every == 0:
        r = i // rec_every
        for j in range(P.shape[0]):
            rec_p[r, j, 0] = P[j, 0]
            rec_p[r, j, 1] = P[j, 1]
            rec_h[r, j, 0] = Hd[j, 0]
            rec_h[r, j, 1] = Hd[j, 1]
