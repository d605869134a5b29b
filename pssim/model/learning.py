"""Glow, the shared H update and the composite reward (docs/model.md, sections 5-7).

One H (9 x m) is shared by every agent; each agent i keeps its own glow G_i (9 x m), reset
to zero at the start of every episode. Per step, after all agents have moved:

    G_i <- (1 - eta) G_i ;  G_i[s_i, a_i] += 1
    H   <- H - gamma (H - 1) + sum_i R_i G_i      (the sum divided by N for "mean")
    H   <- max(H, h_min)
"""

from __future__ import annotations

import numpy as np


def glow_update(G: np.ndarray, states: np.ndarray, actions: np.ndarray, eta: float) -> np.ndarray:
    """Damp every agent's glow (N, 9, m) by (1 - eta) and mark the pair it just used; returns the new G."""
    G = (1.0 - eta) * G
    G[np.arange(G.shape[0]), states, actions] += 1.0
    return G


def h_update(H: np.ndarray, G: np.ndarray, R: np.ndarray, gamma: float, h_min: float,
             aggregation: str = "sum") -> np.ndarray:
    """The new H from the old one, every agent's glow G (N, 9, m) and reward R (N,).

    ``aggregation`` "sum" adds R_i G_i over agents; "mean" divides that sum by N.
    """
    upd = np.tensordot(R, G, axes=1)
    if aggregation == "mean":
        upd = upd / G.shape[0]
    elif aggregation != "sum":
        raise ValueError(f"aggregation must be 'sum' or 'mean', got {aggregation!r}")
    return np.maximum(H - gamma * (H - 1.0) + upd, h_min)


def rewards(prev_positions: np.ndarray, prev_target: np.ndarray, positions: np.ndarray, headings: np.ndarray,
            target: np.ndarray, w_d: float, w_o: float, step_length: float) -> np.ndarray:
    """R_i = w_d (d_prev - d_now) / (v dt) + w_o cos(heading, direction to the target).

    d_prev is the distance to the target before the move (target at t), d_now after it
    (target at t + 1); the cosine uses the heading after the move and the direction from the
    new position to the target at t + 1 (0 when the agent sits on the target).
    """
    d_prev = np.hypot(*(prev_target[None, :] - prev_positions).T)
    w = target[None, :] - positions
    d_now = np.hypot(w[:, 0], w[:, 1])
    dot = headings[:, 0] * w[:, 0] + headings[:, 1] * w[:, 1]
    cos = np.divide(dot, d_now, out=np.zeros_like(dot), where=d_now > 0)
    return w_d * (d_prev - d_now) / step_length + w_o * cos
