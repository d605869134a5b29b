"""The weighted Vicsek baseline (paper Section 3.3.1).

Each agent's new direction is a linear blend of its neighbours' mean direction and the
direction to the target, rotated by uniform noise::

    d_i = normalise((1 - w) * n_i + w * t_i)            (form = "convex", default)
    d_i = normalise(n_i + w * t_i)                      (form = "additive")
    heading_i(t+1) = R(xi_i) d_i,   xi_i ~ U[-eta_v/2, eta_v/2]

- n_i: the normalised sum of the heading unit vectors of the k nearest other agents (the same
  topological neighbours as the PS percept, :func:`pssim.model.knn_indices`, computed by :func:`pssim.fast.knn.knn`);
- t_i: the unit vector towards the target; w: the target weight.
- The paper lost the formula's exact form; "convex" (w in [0, 1]) is the brief's reading and
  ``w = 0`` is the classic Vicsek rule with k-nearest neighbours (without the agent itself).
  "additive" keeps the alignment term at weight 1 and lets w grow beyond 1.
- the noise width eta_v (``noise_width_deg``): the width of the uniform noise. The paper does not give it; the
  default 10 degrees (xi in [-5, +5] degrees) is small against theta_max = 35 degrees and
  gives a polarised group. ``noise_width_deg = 0`` turns the noise off.
- The turn is the signed angle from the current heading to the new direction, so by default
  the direction is set directly, as in the classic Vicsek model (unbounded turn, up to 180
  degrees per step). ``theta_max_deg`` clips the turn to +-theta_max (35 degrees in the
  paper's PS setting), which makes the baseline as manoeuvrable as the PS agent.
- Speed is the world's constant speed; the move follows the turn, as for PS.
- Sensory noise from :func:`pssim.rollout.rollout` (``sigma_deg``) rotates the perceived
  neighbour and target directions by the per-agent noise angles (columns 0 and 1), the
  same perturbation the PS percept gets.

The controller reports the PS percept state of each agent (for the state histogram) and a
single pseudo-action 0 (``m = 1``): its turns are continuous.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PssimError
from ..fast.knn import knn
from ..model.percept import bin_angle, neighbour_sum, signed_angle, wrap_angle
from ..perception import percept_of


class VicsekConfigError(PssimError, ValueError):
    """A Vicsek baseline parameter is out of range."""


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.hypot(v[:, 0], v[:, 1])
    ok = n > 0
    out = fallback.copy()
    out[ok] = v[ok] / n[ok, None]
    return out


def _rotate(v: np.ndarray, ang: np.ndarray) -> np.ndarray:
    c, s = np.cos(ang), np.sin(ang)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


class VicsekController:
    """Weighted Vicsek rule as a rollout controller.

    Args:
        w: target weight (convex form: 0 = pure alignment, 1 = pure target seeking).
        k: number of nearest neighbours (the PS default 7).
        noise_width_deg: width eta_v of the uniform direction noise, degrees (xi in [-eta/2, eta/2]).
        theta_max_deg: clip the turn to +-this (None = unbounded, the classic model).
        form: "convex" ((1 - w) n + w t) or "additive" (n + w t).
        theta_th_deg: threshold used only to report PS percept states.
    """

    m = 1

    def __init__(self, w: float = 0.5, k: int = 7, noise_width_deg: float = 10.0, theta_max_deg: float | None = None,
                 form: str = "convex", theta_th_deg: float = 10.0):
        if not math.isfinite(w):
            raise VicsekConfigError(f"vicsek: w must be finite, got {w!r}")
        if form not in ("convex", "additive"):
            raise VicsekConfigError(f"vicsek: form must be 'convex' or 'additive', got {form!r}")
        if form == "convex" and not 0.0 <= w <= 1.0:
            raise VicsekConfigError(f"vicsek: w must be in [0, 1] for the convex form, got {w!r} "
                                    "(use form='additive' for larger target weights)")
        if form == "additive" and w < 0:
            raise VicsekConfigError(f"vicsek: w must be >= 0, got {w!r}")
        if not isinstance(k, (int, np.integer)) or k < 1:
            raise VicsekConfigError(f"vicsek: k must be an integer >= 1, got {k!r}")
        if not (0.0 <= noise_width_deg <= 360.0):
            raise VicsekConfigError(f"vicsek: noise_width_deg must be in [0, 360], got {noise_width_deg!r}")
        if theta_max_deg is not None and not (0.0 < theta_max_deg <= 180.0):
            raise VicsekConfigError(f"vicsek: theta_max_deg must be in (0, 180], got {theta_max_deg!r}")
        self.w = float(w)
        self.k = int(k)
        self.noise_width_deg = float(noise_width_deg)
        self.theta_max_deg = None if theta_max_deg is None else float(theta_max_deg)
        self.form = form
        self.theta_th_rad = math.radians(theta_th_deg)
        if form == "convex":
            self.a_n, self.a_t = 1.0 - self.w, self.w
        else:
            self.a_n, self.a_t = 1.0, self.w

    def describe(self) -> dict:
        return {"model": "weighted_vicsek", "w": self.w, "k": self.k, "noise_width_deg": self.noise_width_deg,
                "theta_max_deg": self.theta_max_deg, "form": self.form}

    def directions(self, obs, act_rng: np.random.Generator | None = None, noise: np.ndarray | None = None):
        """New unit directions (N, 2) and the PS percept states (N,) for an observation.

        With a percept (``obs.percept``, a world's perception model, docs/model.md section 16)
        the neighbour and target directions and the agent's own heading are the perceived ones."""
        pc = percept_of(obs, self.k)
        if pc is not None:
            h = pc.heading
            n = h.shape[0]
            u = _unit(pc.neighbour, h)
            t = _unit(pc.target, h)
        else:
            p, h = obs.positions, obs.headings
            n = p.shape[0]
            nbrs = knn(p, self.k)
            u = _unit(neighbour_sum(h, nbrs), h)
            t = _unit(obs.target[None, :] - p, h)
        if noise is not None:  # perceived directions rotated by the sensory noise
            u = _rotate(u, noise[:, 0])
            t = _rotate(t, noise[:, 1])
        states = 3 * bin_angle(signed_angle(h, u), self.theta_th_rad) + bin_angle(signed_angle(h, t), self.theta_th_rad)
        d = _unit(self.a_n * u + self.a_t * t, h)
        if self.noise_width_deg > 0:
            if act_rng is None:
                raise ValueError("a Generator is needed for the direction noise")
            half = math.radians(self.noise_width_deg) / 2
            d = _rotate(d, act_rng.uniform(-half, half, n))
        return d, states

    def decide(self, obs, act_rng: np.random.Generator, noise: np.ndarray | None):
        d, states = self.directions(obs, act_rng, noise)
        pc = percept_of(obs, self.k)  # with latency the turn is relative to the heading sensed
        turns = wrap_angle(signed_angle(obs.headings if pc is None else pc.heading, d))
        if self.theta_max_deg is not None:
            lim = math.radians(self.theta_max_deg)
            turns = np.clip(turns, -lim, lim)
        return turns, states, np.zeros(obs.n, dtype=np.int64)


__all__ = ["VicsekController", "VicsekConfigError"]
