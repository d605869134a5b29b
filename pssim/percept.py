"""The 9-state percept: neighbours' mean direction and target direction, each binned in three.

For agent i with heading h: the neighbours are its k nearest other agents (Euclidean,
ties to the lower index); u is the sum of their heading unit vectors; w points to the target.
Each reference vector r is binned against h: 0 = right (clockwise), 1 = aligned
(|angle| <= theta_th), 2 = left (counter-clockwise). State s = 3 * s_n + s_t.

Without sensory noise the binning is trig-free: aligned iff h.r >= cos(theta_th) |r|,
otherwise left iff h x r > 0. With noise the angle atan2(h x r, h.r) gets Gaussian noise and
is binned directly. This module is the reference used through the World interface; the
fused training kernel follows exactly the same rules.
"""

from __future__ import annotations

import math

import numpy as np

RIGHT, ALIGNED, LEFT = 0, 1, 2


def bin_angle(theta: np.ndarray | float, theta_th: float) -> np.ndarray:
    """Bin signed angles (radians, + = left): 0 if theta < -th, 1 if |theta| <= th, 2 if theta > th."""
    theta = np.asarray(theta, dtype=np.float64)
    return np.where(theta > theta_th, LEFT, np.where(theta < -theta_th, RIGHT, ALIGNED)).astype(np.int64)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles into (-pi, pi]."""
    out = np.mod(theta + np.pi, 2 * np.pi) - np.pi
    return np.where(out == -np.pi, np.pi, out)


def signed_angle(h: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Signed angle from heading vectors h to reference vectors r, radians in (-pi, pi]."""
    cross = h[:, 0] * r[:, 1] - h[:, 1] * r[:, 0]
    dot = h[:, 0] * r[:, 0] + h[:, 1] * r[:, 1]
    return np.arctan2(cross, dot)


def knn_indices(positions: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of each agent's k nearest other agents, sorted by ascending index.

    Ties in distance go to the lower index. Computed by :func:`pssim.kernels.knn`: brute
    force for small N, a uniform grid above ``kernels.GRID_THRESHOLD`` agents (same sets).
    """
    from . import kernels

    return kernels.knn(positions, k)


def knn_indices_numpy(positions: np.ndarray, k: int) -> np.ndarray:
    """The numpy reference of :func:`knn_indices` (O(N^2) memory), kept for tests."""
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[0]
    dx = p[:, 0][None, :] - p[:, 0][:, None]
    dy = p[:, 1][None, :] - p[:, 1][:, None]
    d2 = dx * dx + dy * dy
    d2[np.arange(n), np.arange(n)] = np.inf
    # stable sort keeps lower indices first among equal distances
    order = np.argsort(d2, axis=1, kind="stable")[:, :k]
    return np.sort(order, axis=1)


def _bin_vectors(h: np.ndarray, r: np.ndarray, cos_th: float) -> np.ndarray:
    cross = h[:, 0] * r[:, 1] - h[:, 1] * r[:, 0]
    dot = h[:, 0] * r[:, 0] + h[:, 1] * r[:, 1]
    norm = np.sqrt(r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1])
    aligned = (dot >= cos_th * norm) | (norm == 0)
    return np.where(aligned, ALIGNED, np.where(cross > 0, LEFT, RIGHT)).astype(np.int64)


def _bin_noisy(h: np.ndarray, r: np.ndarray, noise: np.ndarray, theta_th: float) -> np.ndarray:
    cross = h[:, 0] * r[:, 1] - h[:, 1] * r[:, 0]
    dot = h[:, 0] * r[:, 0] + h[:, 1] * r[:, 1]
    theta = wrap_angle(np.arctan2(cross, dot) + noise)
    return bin_angle(theta, theta_th)


def neighbour_sum(headings: np.ndarray, nbrs: np.ndarray) -> np.ndarray:
    """Sum of the neighbours' heading vectors, added in ascending neighbour order."""
    u = np.zeros((nbrs.shape[0], 2))
    for j in range(nbrs.shape[1]):
        u += headings[nbrs[:, j]]
    return u


def percept_states(positions: np.ndarray, headings: np.ndarray, target: np.ndarray, k: int,
                   theta_th_rad: float, noise: np.ndarray | None = None) -> np.ndarray:
    """The percept state 0..8 of every agent.

    Args:
        positions: (N, 2).
        headings: (N, 2) unit vectors.
        target: (2,) target position.
        k: number of neighbours.
        theta_th_rad: threshold in radians.
        noise: optional (N, 2) angle noise in radians (column 0 neighbours, 1 target).
    """
    from . import kernels

    # the numba kernel shared with the fused training loop (bit-identical paths; numpy's
    # SIMD arctan2 differs from libm's in the last bit, so the noisy path must be shared)
    return kernels.percept_states(positions, headings, target, k, theta_th_rad, noise)


def percept_states_numpy(positions: np.ndarray, headings: np.ndarray, target: np.ndarray, k: int,
                         theta_th_rad: float, noise: np.ndarray | None = None) -> np.ndarray:
    """The numpy reference of :func:`percept_states`, kept for tests (same bins without noise;
    with noise numpy's arctan2 may differ from the kernel's in the last bit)."""
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    nbrs = knn_indices_numpy(p, k)
    u = neighbour_sum(h, nbrs)
    w = np.asarray(target, dtype=np.float64)[None, :] - p
    if noise is None:
        cos_th = math.cos(theta_th_rad)
        sn = _bin_vectors(h, u, cos_th)
        st = _bin_vectors(h, w, cos_th)
    else:
        sn = _bin_noisy(h, u, noise[:, 0], theta_th_rad)
        st = _bin_noisy(h, w, noise[:, 1], theta_th_rad)
    return 3 * sn + st


def observe_states(obs, k: int, theta_th_rad: float, noise: np.ndarray | None = None) -> np.ndarray:
    """Percept states from a :class:`pssim.world.Observation`."""
    return percept_states(obs.positions, obs.headings, obs.target, k, theta_th_rad, noise)
