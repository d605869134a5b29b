"""Actuation, body variation and faults acting physically in PyBullet (docs/physics.md, section 17).

What is drawn (which robots fail, each robot's wheel bias, mass and friction factors, the gain
noise of each period) comes from :mod:`pssim.faults`, the same draws as the point-agent twin's;
this module applies them to the bodies and wheel commands of :class:`robots.world.PyBulletWorld`:

- **mass**: every link's mass and diagonal inertia times the robot's factor (``changeDynamics``
  ``mass`` and ``localInertiaDiagonal``: a uniformly denser or lighter robot of the same shape);
- **friction**: every wheel link's lateral friction is ``physics.wheel_friction`` times the
  robot's factor;
- **torque**: the velocity motors' force limit is ``motor_force_frac`` times the physics
  setting (``physics.motor_force`` or the URDF effort);
- **wheel speeds** (:func:`perturb_wheels`), after the drive's saturation: each wheel's target
  is multiplied by its gain noise and the battery factor and clipped to the wheel limit (a
  motor cannot exceed it), then by the wheel's radius factor. A wheel larger by X% covers X% more
  ground per turn; in Bullet the collision wheel keeps its URDF size and the target speed grows
  by X% instead, which gives the same ground speed (not the same torque at the contact);
- **faults**: a stopped robot's wheel targets are 0 from the stop on (velocity motors hold
  the wheels with the force limit, so the body brakes within a few physics steps and then
  stands as an obstacle that can still be shoved); a one-way turner's forbidden turns are 0
  before the drive; a push is :func:`push_forces`, applied for one physics step.
"""

from __future__ import annotations

import numpy as np

from ._pb import pb


def link_indices(cid: int, body: int) -> list[int]:
    """The root (-1) and every joint's child link of a body."""
    return [-1] + list(range(pb.getNumJoints(body, physicsClientId=cid)))


def body_masses(cid: int, bodies: list[int]) -> np.ndarray:
    """(N,) each body's total mass in the engine, kg (read back with getDynamicsInfo)."""
    out = np.empty(len(bodies))
    for i, b in enumerate(bodies):
        out[i] = sum(pb.getDynamicsInfo(b, j, physicsClientId=cid)[0] for j in link_indices(cid, b))
    return out


def vary_bodies(cid: int, bodies: list[int], wheel_joints: list[int], mass_factor: np.ndarray,
                friction_factor: np.ndarray, wheel_friction: float, *, vary_mass: bool, vary_friction: bool) -> None:
    """Scale each robot's link masses and inertias, and set its wheels' lateral friction."""
    for i, b in enumerate(bodies):
        if vary_mass:
            f = float(mass_factor[i])
            for j in link_indices(cid, b):
                info = pb.getDynamicsInfo(b, j, physicsClientId=cid)
                if info[0] > 0:
                    pb.changeDynamics(b, j, mass=info[0] * f, localInertiaDiagonal=[x * f for x in info[2]],
                                      physicsClientId=cid)
        if vary_friction:
            mu = wheel_friction * float(friction_factor[i])
            for j in wheel_joints:
                pb.changeDynamics(b, j, lateralFriction=mu, physicsClientId=cid)


def perturb_wheels(wl: np.ndarray, wr: np.ndarray, gains: np.ndarray, speed_factor: float,
                   radius_factor: np.ndarray, max_wheel_speed: float) -> None:
    """In place: ``w <- clip(w x gain x speed_factor, +-max) x radius_factor`` per wheel."""
    lim = float(max_wheel_speed)
    wl[:] = np.clip(wl * gains[:, 0] * speed_factor, -lim, lim) * radius_factor[:, 0]
    wr[:] = np.clip(wr * gains[:, 1] * speed_factor, -lim, lim) * radius_factor[:, 1]


def push_forces(cid: int, bodies: list[int], idx: np.ndarray, directions: np.ndarray, masses: np.ndarray,
                dv: float, timestep: float) -> None:
    """External forces, for the next physics step, on the robots ``idx``: each robot's mass x
    ``dv`` / ``timestep`` along its (unit, planar) direction, at its base's centre of mass, so that
    the impulse over that one step gives a free body the velocity change ``dv``."""
    for k, i in enumerate(idx.tolist()):
        b = bodies[i]
        com = pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0]
        f = masses[i] * dv / timestep
        pb.applyExternalForce(b, -1, [f * directions[k, 0], f * directions[k, 1], 0.0], list(com), pb.WORLD_FRAME,
                              physicsClientId=cid)


__all__ = ["body_masses", "link_indices", "perturb_wheels", "push_forces", "vary_bodies"]
