"""``[agent]``: the PS agent shared by every individual (docs/model.md sections 2-7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import Section, check


#: the training readings' allowed values (AgentConfig; the first of each is the default)
AFTER_ARRIVAL = ("learn", "stop", "remove")
EPISODE_END = ("steps", "first_arrival", "last_arrival")
REWARD_BASELINE = ("none", "running_mean", "cone")
GLOW = ("agent", "shared")
#: the fast path's arithmetic (AgentConfig.precision; the first is the default)
PRECISION = ("float64", "float32")


@dataclass(frozen=True)
class AgentConfig(Section):
    """The PS agent shared by every individual (one H-matrix for the whole group).

    Attributes:
        k: number of topological neighbours (the k nearest other agents).
        m: number of steering actions, odd so that one action goes straight.
        dtheta_deg: basic steering unit, degrees; action a turns by (a - (m-1)/2) * dtheta.
        theta_th_deg: percept threshold, degrees; |theta| <= theta_th is "aligned".
        eta: glow damping; g <- (1 - eta) g, then g[s, a] += 1 for the pair just used.
        gamma: forgetting (damping) of H towards 1 per step: h <- h - gamma (h - 1) + ...
        h_min: floor on h after each update (rewards can be negative).
        w_d: weight of the distance-change reward, w_d * (d_prev - d_now) / (v dt).
        w_o: weight of the orientation reward, w_o * cos(heading, direction to target).
        reward_aggregation: "sum" adds R_i g_i over agents (learning rate grows with N);
            "mean" divides that sum by N. The paper does not say which; "sum" is default.
        sigma_deg: sensory noise, degrees; Gaussian noise of this standard deviation is added
            to both perceived angles (theta_n and theta_t) before binning. 0 = none.
        gamma_per: when the damping acts: "step" (every step, the default) or "episode"
            (h <- h - gamma (h - 1) once after each training episode).
        distance_reward: the distance term's form: "scaled" (d_prev - d_now) / (v dt), the
            default, or "sign", +1 / -1 / 0 as the distance shrinks / grows / stays.
        cosine_heading: the heading the orientation term uses: "after" this step's turn and
            move (with the direction from the new position, the default) or "before" them
            (the heading the agent perceived with, direction from the old position).

    Training readings (docs/model.md section 6.1; they change how an episode teaches H, not
    the percept, so a policy file does not carry them and frozen rollouts ignore them):

        after_arrival: what an agent does once it has arrived (first within
            ``scenario.arrival_radius`` of the target): "learn" (as before, the default),
            "stop" (its reward no longer enters H and it no longer marks a shared glow) or
            "remove" (it leaves the world: no longer anybody's neighbour, no learning; the
            episode ends when k or fewer agents remain).
        episode_end: "steps" (the full ``scenario.steps``, the default), "first_arrival"
            (after the step at which the first agent arrives) or "last_arrival" (after the
            step at which every agent has arrived).
        reward_baseline: "none" (the default); "running_mean": each learning reward minus
            b, the running mean of the learning agents' rewards (b = the first step's mean,
            then b <- b + baseline_rate (mean - b) after each step); "cone": a reward only
            when the target lies inside the aligned cone (theta_th) after the move, else 0.
        baseline_rate: the running mean's rate per step (0, 1].
        glow: "agent" (each agent its own glow matrix, the default) or "shared" (one
            G-matrix damped once per step and marked by every learning agent, H updated
            with the sum of their rewards).

    precision: the fast path's arithmetic (training and frozen fast episodes): "float64"
        (the default, equal to :mod:`pssim.model` on fixed random numbers) or "float32"
        (statistically equal, faster; docs/speed.md). The reference model is float64 always.
    """

    k: int = 7
    m: int = 15
    dtheta_deg: float = 5.0
    theta_th_deg: float = 10.0
    eta: float = 0.5
    gamma: float = 1e-4
    h_min: float = 1e-3
    w_d: float = 0.5
    w_o: float = 0.5
    reward_aggregation: str = "sum"
    sigma_deg: float = 0.0
    gamma_per: str = "step"
    distance_reward: str = "scaled"
    cosine_heading: str = "after"
    after_arrival: str = "learn"
    episode_end: str = "steps"
    reward_baseline: str = "none"
    baseline_rate: float = 0.01
    glow: str = "agent"
    precision: str = "float64"

    def __post_init__(self) -> None:
        check(isinstance(self.k, int) and self.k >= 1, f"agent.k must be an integer >= 1, got {self.k!r}")
        check(isinstance(self.m, int) and self.m >= 1 and self.m % 2 == 1,
               f"agent.m must be a positive odd integer (one action goes straight), got {self.m!r}")
        check(0.0 < self.dtheta_deg <= 180.0, f"agent.dtheta_deg must be in (0, 180] degrees, got {self.dtheta_deg!r}")
        check((self.m - 1) / 2 * self.dtheta_deg <= 180.0,
               f"agent: the largest turn (m-1)/2*dtheta = {(self.m - 1) / 2 * self.dtheta_deg:g} deg exceeds 180 deg")
        check(0.0 <= self.theta_th_deg < 180.0, f"agent.theta_th_deg must be in [0, 180) degrees, got {self.theta_th_deg!r}")
        check(0.0 < self.eta <= 1.0, f"agent.eta must be in (0, 1], got {self.eta!r}")
        check(0.0 <= self.gamma < 1.0, f"agent.gamma must be in [0, 1), got {self.gamma!r}")
        check(0.0 < self.h_min <= 1.0, f"agent.h_min must be in (0, 1], got {self.h_min!r}")
        check(math.isfinite(self.w_d) and math.isfinite(self.w_o), "agent.w_d and agent.w_o must be finite")
        check(self.reward_aggregation in ("sum", "mean"),
               f"agent.reward_aggregation must be 'sum' or 'mean', got {self.reward_aggregation!r}")
        check(self.sigma_deg >= 0.0 and math.isfinite(self.sigma_deg), f"agent.sigma_deg must be >= 0 degrees, got {self.sigma_deg!r}")
        check(self.gamma_per in ("step", "episode"), f"agent.gamma_per must be 'step' or 'episode', got {self.gamma_per!r}")
        check(self.distance_reward in ("scaled", "sign"),
               f"agent.distance_reward must be 'scaled' or 'sign', got {self.distance_reward!r}")
        check(self.cosine_heading in ("after", "before"),
               f"agent.cosine_heading must be 'after' or 'before', got {self.cosine_heading!r}")
        for name, allowed in (("after_arrival", AFTER_ARRIVAL), ("episode_end", EPISODE_END),
                              ("reward_baseline", REWARD_BASELINE), ("glow", GLOW)):
            val = getattr(self, name)
            check(val in allowed, f"agent.{name} must be one of {', '.join(repr(a) for a in allowed)}, got {val!r}")
        check(self.precision in PRECISION, f"agent.precision must be 'float64' or 'float32', got {self.precision!r}")
        check(isinstance(self.baseline_rate, (int, float)) and not isinstance(self.baseline_rate, bool)
               and 0.0 < self.baseline_rate <= 1.0, f"agent.baseline_rate must be in (0, 1], got {self.baseline_rate!r}")

    @property
    def n_states(self) -> int:
        return 9

    @property
    def dtheta_rad(self) -> float:
        return math.radians(self.dtheta_deg)

    @property
    def theta_th_rad(self) -> float:
        return math.radians(self.theta_th_deg)

    @property
    def sigma_rad(self) -> float:
        return math.radians(self.sigma_deg)

    @property
    def theta_max_deg(self) -> float:
        """Largest turn, degrees: (m - 1) / 2 * dtheta."""
        return (self.m - 1) / 2 * self.dtheta_deg
