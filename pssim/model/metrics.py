"""Macroscopic and microscopic indicators (docs/model.md, sections 8-10; the paper's Section 2.3).

Macroscopic: polarization and the elongation ratio of the motion-aligned bounding box.
Microscopic: the ECM probability table, the average entropy and the average certainty.
"""

from __future__ import annotations

import numpy as np


def polarization(headings: np.ndarray) -> float:
    """|mean of the unit velocity vectors|, in [0, 1]: 1 when all agents move alike."""
    h = np.asarray(headings, dtype=np.float64)
    norms = np.sqrt(np.sum(h * h, axis=1))
    norms[norms == 0] = 1.0
    mean = (h / norms[:, None]).mean(axis=0)
    return float(np.sqrt(mean @ mean))


def aligned_box(positions: np.ndarray, direction: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The smallest box around all positions with one axis along ``direction``.

    Returns:
        (length along, width across, corners (4, 2) in world coordinates, counter-clockwise).
    """
    p = np.asarray(positions, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    nd = float(np.hypot(d[0], d[1]))
    d = np.array([1.0, 0.0]) if nd == 0 else d / nd
    perp = np.array([-d[1], d[0]])
    a = p @ d
    b = p @ perp
    a0, a1, b0, b1 = a.min(), a.max(), b.min(), b.max()
    corners = np.array([a0 * d + b0 * perp, a1 * d + b0 * perp, a1 * d + b1 * perp, a0 * d + b1 * perp])
    return float(a1 - a0), float(b1 - b0), corners


def elongation(positions: np.ndarray, direction: np.ndarray, eps: float = 1e-9) -> float:
    """Elongation ratio: length along the direction of motion over width across it.

    > 1 means the group is stretched along its motion (a queue). The width is floored at
    ``eps`` so that a perfect single file gives a large finite number, not infinity.
    """
    length, width, _ = aligned_box(positions, direction)
    return length / max(width, eps)


def probability_table(H: np.ndarray) -> np.ndarray:
    """The ECM probability table p(a|s) = h[s,a] / sum_b h[s,b], shape (9, m)."""
    H = np.asarray(H, dtype=np.float64)
    return H / H.sum(axis=1, keepdims=True)


def row_entropies(H: np.ndarray) -> np.ndarray:
    """Shannon entropy (natural log) of each state's action distribution; 0 log 0 = 0."""
    P = probability_table(H)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(P > 0, -P * np.log(P), 0.0)
    return terms.sum(axis=1)


def average_entropy(H: np.ndarray) -> float:
    """Mean of the 9 row entropies (each state weighted equally); ln m for a uniform H."""
    return float(row_entropies(H).mean())


def average_certainty(H: np.ndarray) -> float:
    """Mean over states of the largest action probability."""
    return float(probability_table(H).max(axis=1).mean())


def longitudinal_order(positions: np.ndarray, headings: np.ndarray) -> float:
    """Longitudinal order (docs/model.md section 15.1): how much each agent's nearest neighbour
    lies ahead of or behind it rather than beside it.

    ``Lambda = (1/N') sum_i |h_i . r_i| / (|h_i| |r_i|)``, with ``r_i = p_j(i) - p_i`` the vector
    to agent i's nearest other agent ``j(i)`` (squared Euclidean distance, ties to the lower
    index, as :func:`pssim.model.knn_indices` with k = 1). Agents with a zero heading or a
    neighbour at the same position have no direction and are left out; ``N'`` counts the
    others. 1 in a single file moving along itself, 0 in a line abreast, ``2/pi`` (0.637) on
    average for an isotropic cloud. NaN when no agent has a defined term (N < 2).
    """
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    n = p.shape[0]
    if n < 2:
        return float("nan")
    dx = p[:, 0][None, :] - p[:, 0][:, None]
    dy = p[:, 1][None, :] - p[:, 1][:, None]
    d2 = dx * dx + dy * dy
    d2[np.arange(n), np.arange(n)] = np.inf
    j = np.argmin(d2, axis=1)  # the first minimum: ties to the lower index
    r = p[j] - p
    rn = np.hypot(r[:, 0], r[:, 1])
    hn = np.hypot(h[:, 0], h[:, 1])
    ok = (rn > 0) & (hn > 0)
    if not ok.any():
        return float("nan")
    c = np.abs(h[ok, 0] * r[ok, 0] + h[ok, 1] * r[ok, 1]) / (hn[ok] * rn[ok])
    return float(c.mean())
