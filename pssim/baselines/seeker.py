"""A hand-set target seeker: the convergence baseline of the queue measures (issue 9, item 3).

Each agent ignores its neighbours and turns towards the target by at most theta_max::

    turn_i = clip(angle(h_i, t_i), -theta_max, +theta_max)   (+ xi_i, xi_i ~ U[-eta/2, eta/2])

- t_i: the unit vector from agent i to the target; ``angle`` the wrapped signed angle from the
  heading h_i to t_i (:func:`pssim.model.signed_angle`), radians in (-pi, pi].
- theta_max (``theta_max_deg``, default 35 degrees): the PS agent's largest turn in the paper's
  setting, so the seeker is exactly as manoeuvrable as PS, and better at reaching the target
  than any policy that also has to look at its neighbours.
- Optional uniform turn noise of width ``noise_width_deg`` (default 0: deterministic), added
  after the clip (so a noisy turn may exceed theta_max by half the width).
- Sensory noise from :func:`pssim.rollout.rollout` (``sigma_deg``) rotates the perceived target
  direction by the per-agent angle in column 1, the perturbation the PS percept's target angle
  gets.

Every agent aims at the same point, so the group converges: whatever elongation or order a
seeker shows comes from convergence and the start state alone, not from any interaction. A
measure that gives PS a queue must not give this one the same.

The controller reports the PS percept state of each agent (k nearest neighbours, for the state
histogram only; the decision never reads them) and one pseudo-action 0 (``m = 1``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PssimError
from ..fast.knn import knn
from ..model.percept import bin_angle, neighbour_sum, signed_angle, wrap_angle


class SeekerConfigError(PssimError, ValueError):
    """A target-seeker parameter is out of range."""


class SeekerController:
    """Turn towards the target by at most ``theta_max_deg`` per step, ignoring neighbours.

    Args:
        theta_max_deg: largest turn per step, degrees, in (0, 180] (default 35).
        noise_width_deg: width of uniform turn noise, degrees, in [0, 360] (default 0 = none).
        k: neighbours of the reported PS percept state (the histogram only).
        theta_th_deg: threshold of the reported PS percept state.
    """

    m = 1

    def __init__(self, theta_max_deg: float = 35.0, noise_width_deg: float = 0.0, k: int = 7,
                 theta_th_deg: float = 10.0):
        for name, v in (("theta_max_deg", theta_max_deg), ("noise_width_deg", noise_width_deg),
                        ("theta_th_deg", theta_th_deg)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
                raise SeekerConfigError(f"seeker: {name} must be a finite number, got {v!r}")
        if not 0.0 < theta_max_deg <= 180.0:
            raise SeekerConfigError(f"seeker: theta_max_deg must be in (0, 180], got {theta_max_deg!r}")
        if not 0.0 <= noise_width_deg <= 360.0:
            raise SeekerConfigError(f"seeker: noise_width_deg must be in [0, 360], got {noise_width_deg!r}")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise SeekerConfigError(f"seeker: k must be an integer >= 1, got {k!r}")
        self.theta_max_deg = float(theta_max_deg)
        self.noise_width_deg = float(noise_width_deg)
        self.k = int(k)
        self.theta_th_deg = float(theta_th_deg)
        self._lim = math.radians(self.theta_max_deg)
        self._th = math.radians(self.theta_th_deg)

    def describe(self) -> dict:
        return {"model": "target_seeker", "theta_max_deg": self.theta_max_deg,
                "noise_width_deg": self.noise_width_deg, "k": self.k}

    def decide(self, obs, act_rng: np.random.Generator | None, noise: np.ndarray | None):
        p = np.asarray(obs.positions, dtype=np.float64)
        h = np.asarray(obs.headings, dtype=np.float64)
        n = p.shape[0]
        if p.shape != (n, 2) or h.shape != (n, 2):
            raise ValueError(f"observation arrays must be (N, 2), got {p.shape} and {h.shape}")
        t = np.asarray(obs.target, dtype=np.float64)[None, :] - p  # zero at the target: turn 0
        theta_t = signed_angle(h, t)
        if noise is not None:
            theta_t = wrap_angle(theta_t + noise[:, 1])
        turns = np.clip(theta_t, -self._lim, self._lim)
        if self.noise_width_deg > 0:
            if act_rng is None:
                raise ValueError("a Generator is needed for the turn noise")
            half = math.radians(self.noise_width_deg) / 2
            turns = turns + act_rng.uniform(-half, half, n)
        if n > self.k:
            u = neighbour_sum(h, knn(p, self.k))
            theta_n = signed_angle(h, u)
            if noise is not None:
                theta_n = wrap_angle(theta_n + noise[:, 0])
        else:  # too few agents for k neighbours: report the neighbour angle as aligned
            theta_n = np.zeros(n)
        states = 3 * bin_angle(theta_n, self._th) + bin_angle(theta_t, self._th)
        return turns, states.astype(np.int64), np.zeros(n, dtype=np.int64)


__all__ = ["SeekerController", "SeekerConfigError"]
