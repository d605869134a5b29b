"""The perception models' sensing and random numbers as numba primitives (docs/model.md, section 16.1).

:func:`draw_step` draws one step of the models' random numbers (packet losses, bearing and
target errors) from two SFC64 generators whose state the caller keeps, so a chunk of steps in
the fused loops and step-by-step draws on the World path are the same numbers.

:func:`sense_one` is what one agent senses of its k nearest neighbours and the target: the
neighbours within range (``range_bearing``), each slot's packet lost or heard, each heard
heading turned by its bearing error, and the target vector turned by the target error. It is
the one implementation: :func:`pssim.perception.sense` (the World path) and the fused loops
(:func:`pssim.fast.episode.episode_loop`, :func:`pssim.fast.rollout.rollout_loop`) call it.

:func:`sense_ring` senses every agent into one slot of a ring of L + 1 percepts (latency L);
:func:`ring_states` bins the percept sensed L steps ago (the reset percept before that) with
:func:`pssim.fast.step.vector_states`, as :func:`pssim.perception.decide_from_percept` does.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .step import vector_states


#: the bearing and target errors are one of 2**NOISE_BITS equally likely angles: sigma times the
#: standard normal's quantile at each cell's midpoint (:func:`pssim.perception.noise_table`)
NOISE_BITS = 12
_NOISE_MASK = np.uint64((1 << NOISE_BITS) - 1)
_S11 = np.uint64(11)
_S3 = np.uint64(3)
_S24 = np.uint64(24)
_S40 = np.uint64(40)
_S32 = np.uint64(32)
_ONE = np.uint64(1)


@njit(cache=True, inline="always")
def sfc64_step(a, b, c, w):
    """numpy's SFC64 algorithm: (word, a, b, c, counter) from the state (a, b, c, counter)."""
    tmp = a + b + w
    return tmp, b ^ (b >> _S11), c + (c << _S3), ((c << _S24) | (c >> _S40)) + tmp, w + _ONE


@njit(cache=True)
def draw_step(st, n, k, use_loss, loss_thr, use_berr, btab, use_terr, ttab, lost, bc, bs, tc, ts):
    """One step of the perception models' random numbers into the scratch arrays.

    Generator 0 gives one word per slot (agent-major, slots in ascending neighbour index) when
    packet loss or bearing noise is on: its high 32 bits decide the loss (lost when below
    ``loss_thr`` = round(packet_loss * 2**32)), its low NOISE_BITS pick the bearing error's
    cell of ``btab`` ((2**NOISE_BITS, 2): cos, sin). Generator 1 gives one word per agent when
    target noise is on: its low NOISE_BITS pick the cell of ``ttab``. ``lost`` (N, k) bool,
    ``bc``/``bs`` (N, k), ``tc``/``ts`` (N,) are written only where their flag is set. The
    generators' state is held in locals through the loop and stored back at the end."""
    if use_loss or use_berr:
        a, b, c, w = st[0, 0], st[0, 1], st[0, 2], st[0, 3]
        for i in range(n):
            for s in range(k):
                x, a, b, c, w = sfc64_step(a, b, c, w)
                if use_loss:
                    lost[i, s] = (x >> _S32) < loss_thr
                if use_berr:
                    j = x & _NOISE_MASK
                    bc[i, s] = btab[j, 0]
                    bs[i, s] = btab[j, 1]
        st[0, 0], st[0, 1], st[0, 2], st[0, 3] = a, b, c, w
    if use_terr:
        a, b, c, w = st[1, 0], st[1, 1], st[1, 2], st[1, 3]
        for i in range(n):
            x, a, b, c, w = sfc64_step(a, b, c, w)
            j = x & _NOISE_MASK
            tc[i] = ttab[j, 0]
            ts[i] = ttab[j, 1]
        st[1, 0], st[1, 1], st[1, 2], st[1, 3] = a, b, c, w


@njit(cache=True, inline="always")
def sense_one(i, px, py, hx, hy, nbrs, nd2, tx, ty, use_range, r2, use_loss, lost, use_berr, bc, bs, use_terr, tc,
              ts):
    """(ux, uy, wx, wy, heard) of agent i. ``nbrs`` (N, k) in ascending index and ``nd2`` (N, k)
    their squared distances (:func:`pssim.fast.knn.knn`'s, read only with ``use_range``: a slot
    is in range when its squared distance is at most ``r2``); ``lost`` (N, k)
    bool, ``bc``/``bs`` (N, k) the cosine and sine of each slot's bearing error and ``tc``/``ts``
    (N,) of each agent's target error: this step's draws, read only where their flag is set."""
    k = nbrs.shape[1]
    ux = 0.0
    uy = 0.0
    cnt = 0
    for s in range(k):  # ascending neighbour order, as the exact percept adds them
        j = np.uint64(nbrs[i, s])  # unsigned: no negative-index wraparound code (numba emits it for signed ones)
        heard = True
        if use_range:
            heard = nd2[i, s] <= r2
        if use_loss:
            heard = heard & (not lost[i, s])
        # branch-free (who is heard is unpredictable): a slot not heard adds +-0.0, which
        # leaves the sum's bits as skipping it would (the sum starts at +0.0 and a rounded
        # sum is never -0.0)
        w = np.float64(heard)
        if use_berr:
            c = bc[i, s]
            sn = bs[i, s]
            ux += w * (c * hx[j] - sn * hy[j])
            uy += w * (sn * hx[j] + c * hy[j])
        else:
            ux += w * hx[j]
            uy += w * hy[j]
        cnt += heard
    wx = tx - px[i]
    wy = ty - py[i]
    if use_terr:
        c = tc[i]
        sn = ts[i]
        return ux, uy, c * wx - sn * wy, sn * wx + c * wy, cnt
    return ux, uy, wx, wy, cnt


@njit(cache=True)
def sense_ring(px, py, hx, hy, nbrs, nd2, tx, ty, use_range, r2, use_loss, lost, use_berr, bc, bs, use_terr, tc,
               ts, ring, slot):
    """Every agent's percept of the current state into ``ring[slot]`` ((L + 1, N, 6): own heading,
    neighbour vector, target vector)."""
    for i in range(px.shape[0]):
        ux, uy, wx, wy, _ = sense_one(i, px, py, hx, hy, nbrs, nd2, tx, ty, use_range, r2, use_loss, lost, use_berr,
                                      bc, bs, use_terr, tc, ts)
        ring[slot, i, 0] = hx[i]
        ring[slot, i, 1] = hy[i]
        ring[slot, i, 2] = ux
        ring[slot, i, 3] = uy
        ring[slot, i, 4] = wx
        ring[slot, i, 5] = wy


@njit(cache=True)
def ring_states(ring, slot, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) of the percept in ``ring[slot]``, with the sensory angle noise (N, 2)
    (:func:`pssim.fast.step.vector_states` on the slot's six columns)."""
    r = ring[slot]
    vector_states(r[:, 0], r[:, 1], r[:, 2], r[:, 3], r[:, 4], r[:, 5], cos_th, theta_th, noise, use_noise, out)
