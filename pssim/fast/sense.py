"""The perception models' sensing as numba primitives (docs/model.md, section 16.1).

:func:`sense_one` is what one agent senses of its k nearest neighbours and the target: the
neighbours within range (``range_bearing``), each slot's packet lost or heard, each heard
heading turned by its bearing error, and the target vector turned by the target error. It is
the one implementation: :func:`pssim.perception.sense` (the World path) and the fused loops
(:func:`pssim.fast.episode.episode_loop`, :func:`pssim.fast.rollout.rollout_loop`) call it.

:func:`sense_ring` senses every agent into one slot of a ring of L + 1 percepts (latency L);
:func:`ring_states` bins the percept sensed L steps ago (the reset percept before that) with
:func:`pssim.fast.step.percept_state`, as :func:`pssim.perception.decide_from_percept` does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .step import percept_state


@njit(cache=True, inline="always")
def sense_one(i, px, py, hx, hy, nbrs, tx, ty, use_range, r2, loss_u, use_loss, p_loss, berr, use_berr, terr,
              use_terr):
    """(ux, uy, wx, wy, heard) of agent i. ``nbrs`` (N, k) in ascending index; ``loss_u``,
    ``berr`` (N, k) and ``terr`` (N,) this step's draws, read only where their flag is set."""
    k = nbrs.shape[1]
    ux = 0.0
    uy = 0.0
    cnt = 0
    for s in range(k):  # ascending neighbour order, as the exact percept adds them
        j = nbrs[i, s]
        heard = True
        if use_range:
            dx = px[j] - px[i]
            dy = py[j] - py[i]
            heard = dx * dx + dy * dy <= r2
        if use_loss:
            heard = heard & (loss_u[i, s] >= p_loss)
        if use_berr:
            if heard:  # the cosine and sine only for a heard slot
                c = math.cos(berr[i, s])
                sn = math.sin(berr[i, s])
                ux += c * hx[j] - sn * hy[j]
                uy += sn * hx[j] + c * hy[j]
        else:
            # branch-free (who is heard is unpredictable): a slot not heard adds +-0.0, which
            # leaves the sum's bits as skipping it would (the sum starts at +0.0 and a rounded
            # sum is never -0.0)
            w = np.float64(heard)
            ux += w * hx[j]
            uy += w * hy[j]
        cnt += heard
    wx = tx - px[i]
    wy = ty - py[i]
    if use_terr:
        c = math.cos(terr[i])
        sn = math.sin(terr[i])
        return ux, uy, c * wx - sn * wy, sn * wx + c * wy, cnt
    return ux, uy, wx, wy, cnt


@njit(cache=True)
def sense_ring(px, py, hx, hy, nbrs, tx, ty, use_range, r2, loss_u, use_loss, p_loss, berr, use_berr, terr,
               use_terr, ring, slot):
    """Every agent's percept of the current state into ``ring[slot]`` ((L + 1, N, 6): own heading,
    neighbour vector, target vector)."""
    for i in range(px.shape[0]):
        ux, uy, wx, wy, _ = sense_one(i, px, py, hx, hy, nbrs, tx, ty, use_range, r2, loss_u, use_loss, p_loss,
                                      berr, use_berr, terr, use_terr)
        ring[slot, i, 0] = hx[i]
        ring[slot, i, 1] = hy[i]
        ring[slot, i, 2] = ux
        ring[slot, i, 3] = uy
        ring[slot, i, 4] = wx
        ring[slot, i, 5] = wy


@njit(cache=True)
def ring_states(ring, slot, cos_th, theta_th, noise, use_noise, out):
    """Percept states (N,) of the percept in ``ring[slot]``, with the sensory angle noise (N, 2)."""
    for i in range(ring.shape[1]):
        r = ring[slot, i]
        if use_noise:
            out[i] = percept_state(r[0], r[1], r[2], r[3], r[4], r[5], cos_th, theta_th, noise[i, 0], noise[i, 1],
                                   True)
        else:
            out[i] = percept_state(r[0], r[1], r[2], r[3], r[4], r[5], cos_th, theta_th, 0.0, 0.0, False)


def ring_slots(t: int, latency: int) -> tuple[int, int]:
    """(write, read) slots at step t of a ring of latency + 1: state t is sensed into ``write``;
    the decision reads the percept of state max(0, t - latency)."""
    size = latency + 1
    return t % size, (max(0, t - latency)) % size
