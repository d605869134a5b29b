"""A robot's limits as point-world training settings (issue 11, item 6a).

The paper's policy turns by up to theta_max = dtheta (m - 1) / 2 = 35 deg per step, while a
differential-drive robot at forward speed v with wheels limited to w_max can change its heading
by at most omega_max T = 2 (w_max r - v) T / b per control period T
(:meth:`robots.spec.RobotSpec.max_turn_per_period`; an e-puck at 0.1 m/s and 0.1 s: 6.2 deg).
Commands beyond that saturate at the wheels (docs/physics.md). :func:`limit_agent` keeps the
policy's m actions and scales dtheta so that its largest turn is the robot's largest feasible
one: a policy trained with it never commands a turn the robot cannot make at that speed.
"""

from __future__ import annotations

import math
from typing import Any

from pssim.config import Config

from .errors import RobotError
from .spec import RobotSpec

#: the largest turn is kept this far inside the limit (degrees), so rounding never saturates it
MARGIN_DEG = 1e-6


def feasible_turn_deg(spec: RobotSpec, v: float, T: float) -> float:
    """The largest heading change per control period T (s) at forward speed v (m/s), degrees."""
    if not (math.isfinite(v) and v >= 0):
        raise RobotError(f"robot speed must be a number >= 0 m/s, got {v!r}")
    if not (math.isfinite(T) and T > 0):
        raise RobotError(f"control period must be a number > 0 s, got {T!r}")
    turn = math.degrees(spec.max_turn_per_period(v, T))
    if turn <= 0:
        raise RobotError(f"robot {spec.name!r} cannot drive at {v:g} m/s (top speed {spec.max_speed:.4g} m/s), "
                         "so it can make no turn there")
    return turn


def limit_agent(cfg: Config, spec: RobotSpec, v: float, T: float) -> tuple[Config, dict[str, Any]]:
    """``cfg`` with ``agent.dtheta_deg`` scaled so that theta_max equals the robot's feasible turn
    per period (less :data:`MARGIN_DEG`), when the policy's theta_max exceeds it; and what was done."""
    turn = feasible_turn_deg(spec, v, T)
    half = (cfg.agent.m - 1) / 2
    theta_max = cfg.agent.dtheta_deg * half
    info = {"robot": spec.name, "speed_m_s": v, "period_s": T, "feasible_turn_deg": turn,
            "theta_max_deg_before": theta_max}
    if theta_max <= turn - MARGIN_DEG:
        return cfg, {**info, "dtheta_deg": cfg.agent.dtheta_deg, "limited": False}
    dtheta = (turn - MARGIN_DEG) / half
    return cfg.replace(agent={"dtheta_deg": dtheta}), {**info, "dtheta_deg": dtheta, "limited": True}


__all__ = ["feasible_turn_deg", "limit_agent", "MARGIN_DEG"]
