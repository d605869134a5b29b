"""One frozen-policy decision for every agent (numba): the World-interface rollout's hot path.

The same primitives as the fused episode (:mod:`pssim.fast.episode`): neighbour sets,
percept states, the action draw; so a rollout through the World interface and a fused
frozen episode make the same decisions on the same numbers.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .knn import knn_brute_all, knn_grid_all
from .step import percept_all, pick_all, row_cumsums


@njit(cache=True)
def decide(px, py, hx, hy, tx, ty, nbrs, use_grid, cos_th, theta_th, noise, use_noise, H, u, tab,
           states, actions, turns, kws):
    """States, actions and turns ``tab[actions]`` of N agents (all (N,) outputs, in place).

    px, py, hx, hy: (N,) positions and headings; nbrs (N, k) scratch; u (N,) uniforms;
    noise (N, 2) radians (read if use_noise); kws from :func:`pssim.fast.knn.knn_workspace`.
    """
    k = nbrs.shape[1]
    row, bd, bi, cell_of, items, start_buf, xs, ys = kws
    if use_grid:
        knn_grid_all(px, py, k, nbrs, False, bd, bi, cell_of, items, start_buf, xs, ys, np.empty((1, 1)),
                      False)
    else:
        knn_brute_all(px, py, k, nbrs, False, row, np.empty((1, 1)), False)
    percept_all(px, py, hx, hy, nbrs, tx, ty, cos_th, theta_th, noise, use_noise, states)
    draw_actions(H, states, u, tab, actions, turns)


@njit(cache=True)
def draw_actions(H, states, u, tab, actions, turns):
    """Every agent's action drawn from H for its state with its uniform u[i] into actions
    (:func:`pssim.fast.step.pick_all` on H's row sums) and its turn ``tab[action]`` into turns: the
    decision of :func:`decide`, and of :func:`pssim.perception.decide_from_percept` from a percept."""
    ns, m = H.shape
    cum = np.empty(ns * m)
    row_cumsums(H.reshape(ns * m), cum, ns, m)
    pick_all(cum, states, u, m, actions)
    for i in range(states.shape[0]):
        turns[i] = tab[actions[i]]
