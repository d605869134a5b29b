"""A user's own controller for pssim: a Vicsek-like rule (align with the neighbours, seek the target).

Run it where pssim runs a PS policy (the controller protocol: evaluation/experiments/controllers.py,
docs/controllers.md):

    pssim evaluate --controller examples/vicsek_controller.py:VicsekRule --seeds 3 --steps 2000 --out DIR
    pssim render --world point --controller examples/vicsek_controller.py:VicsekRule --out run.mp4
    pssim render --world pybullet --controller examples/vicsek_controller.py:VicsekRule \\
        --controller-args '{"radius": 0.3, "max_turn_deg": 6}' --out robots.mp4

Each control period every agent turns toward (1 - w) x (the mean heading of the agents within
``radius``, itself included) + w x (the unit vector to the target), by at most ``max_turn_deg``,
plus uniform noise of ``noise_deg`` width drawn from the rollout's action stream (so one seed
gives one run). Nothing here is pssim's own rule: only numpy and the observation's arrays.
"""

from __future__ import annotations

import math

import numpy as np

from pssim.model import percept_states


class VicsekRule:
    """Metric-range Vicsek alignment plus target seeking, a continuous rule (m = 1).

    Args:
        w: target weight in [0, 1] (0: pure alignment, 1: pure target seeking).
        radius: alignment range in world units (the paper's: about 5; metres for robots).
        max_turn_deg: largest turn per period, degrees.
        noise_deg: width of the uniform heading noise, degrees.
    """

    m = 1            # one "action": the counts of a continuous rule
    k = 1            # the PS percept it reports for the state counts looks at 1 neighbour

    def __init__(self, w: float = 0.3, radius: float = 5.0, max_turn_deg: float = 20.0, noise_deg: float = 0.0):
        self.w, self.radius = float(w), float(radius)
        self.max_turn = math.radians(max_turn_deg)
        self.noise = math.radians(noise_deg)

    def describe(self) -> dict:
        return {"model": "vicsek_rule", "w": self.w, "radius": self.radius,
                "max_turn_deg": math.degrees(self.max_turn), "noise_deg": math.degrees(self.noise)}

    def decide(self, obs, act_rng: np.random.Generator, noise):
        p = np.asarray(obs.positions, dtype=float)
        h = np.asarray(obs.headings, dtype=float)
        d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
        near = d2 <= self.radius ** 2                        # includes the agent itself
        align = near.astype(float) @ h                       # sum of the neighbours' headings
        align /= np.maximum(np.linalg.norm(align, axis=1, keepdims=True), 1e-12)
        to_t = np.asarray(obs.target, dtype=float)[None, :] - p
        to_t /= np.maximum(np.linalg.norm(to_t, axis=1, keepdims=True), 1e-12)
        want = (1 - self.w) * align + self.w * to_t
        ang = np.arctan2(h[:, 0] * want[:, 1] - h[:, 1] * want[:, 0], (h * want).sum(1))  # signed, + = left
        if self.noise > 0:
            ang = ang + act_rng.uniform(-self.noise / 2, self.noise / 2, size=len(p))
        turns = np.clip(ang, -self.max_turn, self.max_turn)
        states = percept_states(p, h, np.asarray(obs.target, dtype=float), self.k, math.radians(10.0))
        return turns, states, np.zeros(len(p), dtype=np.int64)
