"""Glow, the shared H update and the composite reward (docs/model.md, sections 5-7).

One H (9 x m) is shared by every agent; each agent i keeps its own glow G_i (9 x m), reset
to zero at the start of every episode. Per step, after all agents have moved:

    G_i <- (1 - eta) G_i ;  G_i[s_i, a_i] += 1
    H   <- H - gamma (H - 1) + sum_i R_i G_i      (the sum divided by N for "mean")
    H   <- max(H, h_min)

With ``gamma_per = "episode"`` the per-step update has no damping term and
:func:`episode_damping` applies it once after each training episode.
"""

from __future__ import annotations

import numpy as np


def glow_update(G: np.ndarray, states: np.ndarray, actions: np.ndarray, eta: float) -> np.ndarray:
    """Damp every agent's glow (N, 9, m) by (1 - eta) and mark the pair it just used; returns the new G."""
    G = (1.0 - eta) * G
    G[np.arange(G.shape[0]), states, actions] += 1.0
    return G


def h_update(H: np.ndarray, G: np.ndarray, R: np.ndarray, gamma: float, h_min: float,
             aggregation: str = "sum", n_agents: int | None = None) -> np.ndarray:
    """The new H from the old one, every agent's glow G (N, 9, m) and reward R (N,).

    ``aggregation`` "sum" adds R_i G_i over agents; "mean" divides that sum by N
    (``n_agents``, default G's first axis: a shared glow passes G (1, 9, m), the summed
    reward (1,) and the group's N).
    """
    upd = np.tensordot(R, G, axes=1)
    if aggregation == "mean":
        upd = upd / (G.shape[0] if n_agents is None else n_agents)
    elif aggregation != "sum":
        raise ValueError(f"aggregation must be 'sum' or 'mean', got {aggregation!r}")
    return np.maximum(H - gamma * (H - 1.0) + upd, h_min)


def rewards(prev_positions: np.ndarray, prev_target: np.ndarray, positions: np.ndarray, headings: np.ndarray,
            target: np.ndarray, w_d: float, w_o: float, step_length: float, *, distance: str = "scaled",
            cosine: str = "after", prev_headings: np.ndarray | None = None) -> np.ndarray:
    """R_i = w_d D_i + w_o cos(heading, direction to the target) (docs/model.md, section 7).

    d_prev is the distance to the target before the move (target at t), d_now after it
    (target at t + 1). ``distance`` "scaled": D = (d_prev - d_now) / (v dt); "sign":
    D = sign(d_prev - d_now). ``cosine`` "after": the heading after the move and the direction
    from the new position to the target at t + 1; "before": ``prev_headings`` (the headings the
    agents perceived with) and the direction from the old position to the target at t. The
    cosine is 0 where the agent sits on the target.
    """
    d_prev = np.hypot(*(prev_target[None, :] - prev_positions).T)
    w = target[None, :] - positions
    d_now = np.hypot(w[:, 0], w[:, 1])
    if cosine == "after":
        h, wc, dc = headings, w, d_now
    elif cosine == "before":
        if prev_headings is None:
            raise ValueError("cosine = 'before' needs prev_headings")
        h, wc, dc = prev_headings, prev_target[None, :] - prev_positions, d_prev
    else:
        raise ValueError(f"cosine must be 'after' or 'before', got {cosine!r}")
    dot = h[:, 0] * wc[:, 0] + h[:, 1] * wc[:, 1]
    cos = np.divide(dot, dc, out=np.zeros_like(dot), where=dc > 0)
    if distance == "scaled":
        dterm = (d_prev - d_now) / step_length
    elif distance == "sign":
        dterm = np.sign(d_prev - d_now)
    else:
        raise ValueError(f"distance must be 'scaled' or 'sign', got {distance!r}")
    return w_d * dterm + w_o * cos


def agent_rewards(agent, old, new, step_length: float) -> np.ndarray:
    """:func:`rewards` of one step between two World observations, with ``agent``'s readings
    (w_d, w_o, distance_reward, cosine_heading)."""
    return rewards(old.positions, old.target, new.positions, new.headings, new.target, agent.w_d, agent.w_o,
                   step_length, distance=agent.distance_reward, cosine=agent.cosine_heading,
                   prev_headings=old.headings)


def episode_damping(H: np.ndarray, gamma: float, h_min: float) -> np.ndarray:
    """The damping of ``gamma_per = "episode"``: once after a training episode,
    H <- max(H - gamma (H - 1), h_min)."""
    return np.maximum(H - gamma * (H - 1.0), h_min)
