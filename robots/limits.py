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

import dataclasses
import math
from typing import Any

from pssim.config import Config, ScenarioConfig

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


def robot_training_scenario(scenario: ScenarioConfig, spec: RobotSpec, v: float, T: float) -> ScenarioConfig:
    """``scenario`` (the paper's units: a step of ``v dt``) as the same task for ``spec`` in metres
    and seconds: one step is one control period ``T`` at forward speed ``v``, so every length is
    scaled by ``v T / (scenario.v scenario.dt)`` and the step count is kept (the paper's R0 = 300
    steps of start disc is 3 m for an e-puck at 0.1 m/s and 0.1 s). The start positions keep
    1.2 body diameters apart (as :func:`robots.world.robot_scenario`), since the agents are now
    bodies. For training with the avoidance layer in the point-agent twin (docs/physics.md,
    section 19)."""
    feasible_turn_deg(spec, v, T)  # one line on a speed or period the robot cannot use
    s = v * T / (scenario.v * scenario.dt)

    def m(x: float) -> float:  # 12 significant digits: 300 steps read 3 m, not 3.0000000000000004
        return float(f"{x:.12g}")
    vel = tuple(m(float(c) * s * scenario.dt / T) for c in scenario.target_velocity)
    return dataclasses.replace(scenario, R0=m(scenario.R0 * s), target=tuple(m(float(c) * s) for c in scenario.target),
                               target_velocity=vel, v=float(v), dt=float(T),
                               arrival_radius=m(scenario.arrival_radius * s),
                               min_separation=m(max(scenario.min_separation * s, 2.4 * spec.footprint_radius)))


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


__all__ = ["feasible_turn_deg", "limit_agent", "robot_training_scenario", "MARGIN_DEG"]
