"""PettingZoo and Gymnasium environments over PyBullet robots (the ``rl`` and ``physics`` extras).

The environments themselves are :mod:`pssim.envs`; this module only builds their world: a
:class:`~robots.world.PyBulletWorld` of ``n`` robots on a :func:`~robots.world.robot_scenario`
(metres and seconds: v, dt, start disc, target, arrival radius sized for the robot). The env
owns the world and closes its physics client on ``close()``. Observations, actions and
rewards are the point-agent env's: the percept and the reward are computed from the robots'
simulated poses, and an action's turn is executed by the wheels over one control period
(saturated at the robot's wheel limit, docs/physics.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pssim.config import AgentConfig, ScenarioConfig
from pssim.envs import SwarmGymEnv, SwarmParallelEnv
from pssim.envs.task import EnvError

from .physics import PhysicsConfig
from .spec import RobotSpec, load_robot
from .world import PyBulletWorld, robot_scenario

__all__ = ["pybullet_gym_env", "pybullet_parallel_env", "pybullet_world_factory"]


def pybullet_world_factory(robot: str | Path | RobotSpec = "epuck", n: int = 20, *, steps: int = 3000,
                           physics: PhysicsConfig | None = None, robot_overrides: dict[str, Any] | None = None,
                           scenario: ScenarioConfig | None = None, **scenario_kw):
    """(scenario, a zero-argument callable building the PyBulletWorld) for ``pssim.envs``.

    ``scenario`` replaces :func:`robot_scenario` (then ``n``, ``steps`` and ``scenario_kw`` must
    not be given); ``scenario_kw`` are ``robot_scenario``'s (v, dt, target, R0, arrival_radius,
    min_separation).
    """
    spec = robot if isinstance(robot, RobotSpec) else load_robot(robot, **dict(robot_overrides or {}))
    if scenario is None:
        sc = robot_scenario(spec, n, steps=steps, **scenario_kw)
    elif scenario_kw:
        raise EnvError(f"give either scenario or robot_scenario options, not both ({', '.join(scenario_kw)})")
    else:
        sc = scenario
    return sc, lambda: PyBulletWorld(sc, spec, physics, robot_overrides=robot_overrides)


def _agent(agent: AgentConfig | None, n: int) -> AgentConfig:
    # the shipped policy's agent (its action set, so the others can follow it), with k clipped
    # below the group size (3 robots see 2 neighbours)
    if agent is not None:
        return agent
    from pssim.policy import load_policy

    pol = load_policy()
    return AgentConfig(k=min(pol.k, n - 1), m=pol.m, dtheta_deg=pol.dtheta_deg, theta_th_deg=pol.theta_th_deg)


def pybullet_parallel_env(robot: str | Path | RobotSpec = "epuck", n: int = 20, *, steps: int = 3000,
                          agent: AgentConfig | None = None, physics: PhysicsConfig | None = None,
                          robot_overrides: dict[str, Any] | None = None, angles: bool = False,
                          render_mode: str | None = None, renderer=None, **scenario_kw) -> SwarmParallelEnv:
    """A :class:`pssim.envs.SwarmParallelEnv` of ``n`` robots in PyBullet."""
    sc, factory = pybullet_world_factory(robot, n, steps=steps, physics=physics, robot_overrides=robot_overrides,
                                         **scenario_kw)
    return SwarmParallelEnv(agent=_agent(agent, sc.N), world=factory, angles=angles, render_mode=render_mode,
                            renderer=renderer)


def pybullet_gym_env(robot: str | Path | RobotSpec = "epuck", n: int = 20, *, steps: int = 3000,
                     agent: AgentConfig | None = None, policy=None, learner: int = 0,
                     physics: PhysicsConfig | None = None, robot_overrides: dict[str, Any] | None = None,
                     angles: bool = False, render_mode: str | None = None, renderer=None,
                     **scenario_kw) -> SwarmGymEnv:
    """A :class:`pssim.envs.SwarmGymEnv` (robot ``learner`` learns, the others follow ``policy``)."""
    sc, factory = pybullet_world_factory(robot, n, steps=steps, physics=physics, robot_overrides=robot_overrides,
                                         **scenario_kw)
    return SwarmGymEnv(agent=_agent(agent, sc.N), world=factory, policy=policy, learner=learner, angles=angles,
                       render_mode=render_mode, renderer=renderer)
