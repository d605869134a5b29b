"""Start state, target motion, the m steering actions and the move (docs/model.md, sections 1, 3, 4).

Angles are counter-clockwise positive: a positive turn is a left turn.
"""

from __future__ import annotations

import numpy as np


def initial_state(scenario, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start positions uniform in area in the disc of radius R0, headings uniform in (-pi, pi].

    With ``scenario.min_separation > 0`` positions are drawn one by one and redrawn while they
    come closer than that to an earlier one (robots must not start inside each other).

    Returns:
        positions (N, 2) and unit heading vectors (N, 2), float64.
    """
    n, r0, sep = scenario.N, scenario.R0, scenario.min_separation
    if sep <= 0:
        r = r0 * np.sqrt(rng.random(n))
        phi = rng.uniform(-np.pi, np.pi, n)
        pos = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    else:
        pos = np.empty((n, 2))
        placed = 0
        tries = 0
        while placed < n:
            tries += 1
            if tries > 1000 * n:
                raise ValueError(f"could not place {n} agents {sep:g} apart in radius {r0:g}")
            r = r0 * np.sqrt(rng.random())
            phi = rng.uniform(-np.pi, np.pi)
            p = np.array([r * np.cos(phi), r * np.sin(phi)])
            if placed and np.min(np.sum((pos[:placed] - p) ** 2, axis=1)) < sep * sep:
                continue
            pos[placed] = p
            placed += 1
    ang = np.pi - rng.uniform(0.0, 2 * np.pi, n)  # in (-pi, pi]
    heads = np.column_stack([np.cos(ang), np.sin(ang)])
    return pos, heads


def target_at(scenario, t: int) -> np.ndarray:
    """Target position after t control steps: target + target_velocity * dt * t."""
    tx, ty = scenario.target
    vx, vy = scenario.target_velocity
    return np.array([tx + vx * scenario.dt * t, ty + vy * scenario.dt * t])


def action_turns_deg(m: int, dtheta_deg: float) -> np.ndarray:
    """(m,) turn of each action in degrees: (a - (m-1)/2) * dtheta."""
    return (np.arange(m) - (m - 1) / 2) * dtheta_deg


def action_turns_rad(m: int, dtheta_deg: float) -> np.ndarray:
    """(m,) turn of each action in radians."""
    return np.radians(action_turns_deg(m, dtheta_deg))


def sample_actions(H: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Draw one action per agent from p(a|s) = h[s,a] / sum_b h[s,b].

    With one uniform number u in [0, 1) per agent, the action is the smallest a whose running
    row sum h[s,0] + ... + h[s,a] exceeds u * (h[s,0] + ... + h[s,m-1]).
    """
    cum = np.cumsum(H, axis=1)[states]  # (N, m), left-to-right sums
    threshold = u * cum[:, -1]
    a = np.sum(cum <= threshold[:, None], axis=1)
    return np.minimum(a, H.shape[1] - 1).astype(np.int64)


def move(positions: np.ndarray, headings: np.ndarray, turns: np.ndarray, step_length: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """Rotate each heading by its turn (radians, + = left), then move ``step_length`` along it.

    The rotated heading is not renormalised (a rotation keeps it a unit vector to rounding).
    Returns the new (positions, headings).
    """
    c, s = np.cos(turns), np.sin(turns)
    hx, hy = headings[:, 0], headings[:, 1]
    new_h = np.column_stack([c * hx - s * hy, s * hx + c * hy])
    return positions + step_length * new_h, new_h
