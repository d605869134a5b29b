"""The 9-state percept (docs/model.md, section 2).

Agent i with heading h perceives two reference vectors: u, the sum of the heading vectors of
its k nearest other agents, and w, the vector to the target. Each is binned against h:
0 = right (clockwise), 1 = aligned (angle within theta_th), 2 = left. State s = 3 s_n + s_t.

Without noise the binning needs no trigonometry: r is aligned when h.r >= cos(theta_th) |r|
(a zero vector counts as aligned), else left when h x r > 0, else right. With sensory noise
the signed angle atan2(h x r, h.r) receives the noise, is wrapped into (-pi, pi] and binned.
"""

from __future__ import annotations

import math

import numpy as np

RIGHT, ALIGNED, LEFT = 0, 1, 2


def knn_indices(positions: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of each agent's k nearest other agents (Euclidean), ascending index.

    Distances are compared as squared distances dx*dx + dy*dy; equal distances go to the
    lower index (a stable sort). O(N^2) memory: the reference, not for large N.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[0]
    if not 1 <= k < n:
        raise ValueError(f"k must be in [1, N-1], got k={k} with N={n}")
    dx = p[:, 0][None, :] - p[:, 0][:, None]
    dy = p[:, 1][None, :] - p[:, 1][:, None]
    d2 = dx * dx + dy * dy
    d2[np.arange(n), np.arange(n)] = np.inf
    nearest = np.argsort(d2, axis=1, kind="stable")[:, :k]
    return np.sort(nearest, axis=1)


def neighbour_sum(headings: np.ndarray, nbrs: np.ndarray) -> np.ndarray:
    """u_i = sum of the neighbours' heading vectors, added in ascending neighbour order."""
    u = np.zeros((nbrs.shape[0], 2))
    for j in range(nbrs.shape[1]):
        u += headings[nbrs[:, j]]
    return u


def signed_angle(h: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Signed angle from heading vectors h to reference vectors r, radians in (-pi, pi]."""
    cross = h[:, 0] * r[:, 1] - h[:, 1] * r[:, 0]
    dot = h[:, 0] * r[:, 0] + h[:, 1] * r[:, 1]
    return np.arctan2(cross, dot)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles into (-pi, pi]."""
    out = np.mod(theta + np.pi, 2 * np.pi) - np.pi
    return np.where(out == -np.pi, np.pi, out)


def bin_angle(theta: np.ndarray | float, theta_th_rad: float) -> np.ndarray:
    """0 (right) if theta < -theta_th, 1 (aligned) if |theta| <= theta_th, 2 (left) if theta > theta_th."""
    theta = np.asarray(theta, dtype=np.float64)
    return np.where(theta > theta_th_rad, LEFT, np.where(theta < -theta_th_rad, RIGHT, ALIGNED)).astype(np.int64)


def bin_vectors(h: np.ndarray, r: np.ndarray, theta_th_rad: float) -> np.ndarray:
    """Noise-free bin of reference vectors r against headings h (trig-free; |r| = 0 is aligned)."""
    cross = h[:, 0] * r[:, 1] - h[:, 1] * r[:, 0]
    dot = h[:, 0] * r[:, 0] + h[:, 1] * r[:, 1]
    norm = np.sqrt(r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1])
    aligned = (dot >= math.cos(theta_th_rad) * norm) | (norm == 0)
    return np.where(aligned, ALIGNED, np.where(cross > 0, LEFT, RIGHT)).astype(np.int64)


def percept_states(positions: np.ndarray, headings: np.ndarray, target: np.ndarray, k: int,
                   theta_th_rad: float, noise: np.ndarray | None = None) -> np.ndarray:
    """The percept state 0..8 of every agent.

    Args:
        positions, headings: (N, 2); headings are unit vectors.
        target: (2,) the target's position now.
        k: neighbours.
        theta_th_rad: the aligned half-width, radians.
        noise: optional (N, 2) angle noise, radians (column 0: neighbours, 1: target).
    """
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    u = neighbour_sum(h, knn_indices(p, k))
    w = np.asarray(target, dtype=np.float64)[None, :] - p
    return vector_states(h, u, w, theta_th_rad, noise)


def vector_states(h: np.ndarray, u: np.ndarray, w: np.ndarray, theta_th_rad: float,
                  noise: np.ndarray | None = None) -> np.ndarray:
    """The percept states 3 s_n + s_t from each agent's heading h, perceived neighbour vector u
    and perceived target vector w, all (N, 2) (what a perception model senses, section 16)."""
    h, u, w = (np.asarray(x, dtype=np.float64) for x in (h, u, w))
    if noise is None:
        s_n = bin_vectors(h, u, theta_th_rad)
        s_t = bin_vectors(h, w, theta_th_rad)
    else:
        s_n = bin_angle(wrap_angle(signed_angle(h, u) + noise[:, 0]), theta_th_rad)
        s_t = bin_angle(wrap_angle(signed_angle(h, w) + noise[:, 1]), theta_th_rad)
    return 3 * s_n + s_t
