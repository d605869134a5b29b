"""Building a :class:`robots.world.PyBulletWorld`'s simulation: engine, ground, bodies, links, contacts.

:func:`configure_engine` resets a client and sets gravity, the step (the control period with
``engine_substeps``, else the physics timestep), the solver and the ground plane;
:func:`load_bodies` loads one body per robot with the wheels just above the ground;
:func:`classify_links` finds the wheel joints, the casters and skids (``RobotSpec.ground_links``)
and the other links; :func:`contact_plans` says, per link, which contact parameters the engine
gets and where each comes from (the file's ``<contact>``, a setting, a default),
:func:`apply_contacts` sets them and :func:`contact_report` reads them back from the engine.
No collision groups are set: every link collides with the ground and with the other robots'
links; a robot's own links never collide with each other (no ``URDF_USE_SELF_COLLISION``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._pb import pb
from .errors import RobotError
from .physics import BULLET_RESIDUAL_THRESHOLD, CONTACT_KEYS, PhysicsConfig, contact_plan
from .spec import RobotSpec

__all__ = ["apply_contacts", "classify_links", "configure_engine", "contact_plans", "contact_report",
           "load_bodies", "root_inertial_frame"]

#: PyBullet's changeDynamics keyword of each contact parameter
_DYNAMICS_KEYS = {"lateral_friction": "lateralFriction", "rolling_friction": "rollingFriction",
                  "spinning_friction": "spinningFriction", "restitution": "restitution"}


def configure_engine(cid: int, physics: PhysicsConfig, dt: float, substeps: int) -> int:
    """Reset the simulation of client ``cid`` and set it up; returns the ground plane's body id."""
    ph = physics
    pb.resetSimulation(physicsClientId=cid)
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    if ph.engine_substeps:
        pb.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=substeps,
                                     numSolverIterations=ph.solver_iterations, enableConeFriction=0,
                                     deterministicOverlappingPairs=1, physicsClientId=cid)
    else:
        pb.setPhysicsEngineParameter(fixedTimeStep=ph.timestep, numSubSteps=0,
                                     numSolverIterations=ph.solver_iterations, enableConeFriction=0,
                                     deterministicOverlappingPairs=1, physicsClientId=cid)
    if ph.solver_residual_threshold != BULLET_RESIDUAL_THRESHOLD:
        pb.setPhysicsEngineParameter(solverResidualThreshold=ph.solver_residual_threshold, physicsClientId=cid)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
    ground = pb.createMultiBody(0, plane, physicsClientId=cid)
    pb.changeDynamics(ground, -1, lateralFriction=1.0, physicsClientId=cid)
    return ground


def load_bodies(cid: int, path: str, spec: RobotSpec, pos: np.ndarray, heads: np.ndarray) -> list[int]:
    """One body per robot from the (prepared) file ``path``, its reference point (the axle
    midpoint, ``spec.axle_midpoint_m``) at ``pos`` (N, 2), facing ``heads`` (N, 2 unit vectors),
    the wheels' lowest point 0.1 mm above the ground."""
    z0 = -spec.contact_z_m + 1e-4
    ax, ay = spec.axle_midpoint_m
    flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
    bodies = []
    for i in range(len(pos)):
        yaw = math.atan2(heads[i, 1], heads[i, 0])
        q = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        c, s = math.cos(yaw), math.sin(yaw)
        x0, y0 = pos[i, 0] - (c * ax - s * ay), pos[i, 1] - (s * ax + c * ay)
        try:
            b = pb.loadURDF(path, [x0, y0, z0], q, flags=flags, physicsClientId=cid)
        except pb.error as exc:
            raise RobotError(f"PyBullet cannot load {spec.urdf}: {exc}") from None
        bodies.append(b)
    return bodies


def classify_links(cid: int, body: int, spec: RobotSpec):
    """(left wheel joint indices, right ones, caster/skid link indices, other link indices,
    {link index: link name}).

    Casters and skids are the spec's ``ground_links``: every non-wheel link, of any shape,
    whose collision geometry comes within ``GROUND_TOLERANCE_M`` of the wheels' contact
    plane (index -1 is the root link)."""
    by_name = {}
    link_index = {spec.root_link: -1}
    for i in range(pb.getNumJoints(body, physicsClientId=cid)):
        info = pb.getJointInfo(body, i, physicsClientId=cid)
        by_name[info[1].decode()] = i
        link_index[info[12].decode()] = i
    link_names = {i: name for name, i in link_index.items()}
    left = [by_name[j] for j in spec.left_joints]
    right = [by_name[j] for j in spec.right_joints]
    wheels = set(left + right)
    ground = set(spec.ground_links)
    casters, others = [], []
    for name, i in link_index.items():
        if i in wheels:
            continue
        (casters if name in ground else others).append(i)
    return left, right, sorted(casters), sorted(others), link_names


def contact_plans(link_names: dict[int, str], wheels: list[int], casters: list[int], others: list[int],
                  file_contacts: dict[str, dict], physics: PhysicsConfig) -> dict[int, dict[str, tuple[float, str]]]:
    """{link index: :func:`robots.physics.contact_plan`} for the wheels, casters and any other
    link whose file gives ``<contact>`` values (links of neither kind keep what PyBullet read)."""
    plans = {}
    for li in wheels:
        plans[li] = contact_plan("wheel", file_contacts.get(link_names[li], {}), physics)
    for li in casters:
        plans[li] = contact_plan("caster", file_contacts.get(link_names[li], {}), physics)
    for li in others:
        if link_names[li] in file_contacts:
            plans[li] = contact_plan("body", file_contacts[link_names[li]], physics)
    return plans


def apply_contacts(cid: int, bodies: list[int], plans: dict[int, dict[str, tuple[float, str]]]) -> None:
    """Give every body the planned values whose source is a setting or pssim's default (the
    file's own values and PyBullet's defaults are already in the engine)."""
    for b in bodies:
        for li, plan in plans.items():
            kw = {_DYNAMICS_KEYS[k]: val for k, (val, src) in plan.items() if src in ("setting", "pssim default")}
            if kw:
                pb.changeDynamics(b, li, physicsClientId=cid, **kw)


def contact_report(cid: int, body: int, plans, link_names: dict[int, str], wheels: list[int],
                   casters: list[int]) -> list[dict[str, Any]]:
    """Per link: its role and, per contact parameter, the value in the engine (read back with
    getDynamicsInfo) and where it came from."""
    out = []
    wheels, casters = set(wheels), set(casters)
    for li in sorted(plans):
        info = pb.getDynamicsInfo(body, li, physicsClientId=cid)
        role = "wheel" if li in wheels else "caster" if li in casters else "body"
        out.append({"link": link_names[li], "role": role,
                    **{k: {"value": float(info[CONTACT_KEYS[k]]), "source": src}
                       for k, (_, src) in plans[li].items()}})
    return out


def root_inertial_frame(cid: int, body: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """(local inertial position, the inverse of its rotation as a quaternion, whether that
    rotation is not the identity) of a body's root link: the root frame is the inertial frame
    times their inverse."""
    info = pb.getDynamicsInfo(body, -1, physicsClientId=cid)
    local_pos = np.array(info[3], dtype=float)
    lq = np.array(info[4], dtype=float)
    rotate = not (np.allclose(lq, [0, 0, 0, 1]) or np.allclose(lq, [0, 0, 0, -1]))
    return local_pos, np.array([-lq[0], -lq[1], -lq[2], lq[3]]), rotate
