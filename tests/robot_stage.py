"""Staging robots in a PyBulletWorld at chosen poses (for physics tests), and measuring drift."""

from __future__ import annotations

import math

import numpy as np

from robots._pb import pb


def stage(world, poses) -> None:
    """Put robot i at (x, y, yaw) = poses[i] (root frame on the ground, wheels 0.1 mm above it),
    at rest; the world's observation is read again."""
    cid = world.client
    z0 = -world.spec.contact_z_m + 1e-4
    lp = np.asarray(world._local_pos, dtype=float)
    for b, (x, y, yaw) in zip(world.body_ids, poses):
        q = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        R = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)
        com = np.array([x, y, z0]) + R @ lp
        # the base pose PyBullet takes is the inertial frame's; its orientation the link's times
        # the local inertial rotation, identity in these files
        pb.resetBasePositionAndOrientation(b, com.tolist(), q, physicsClientId=cid)
        pb.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for j in range(pb.getNumJoints(b, physicsClientId=cid)):
            pb.resetJointState(b, j, 0.0, 0.0, physicsClientId=cid)
    world._obs = world._read()


def drive_straight(world, periods: int) -> tuple[np.ndarray, np.ndarray]:
    """Command straight driving for ``periods``; (yaw change in degrees, lateral drift in metres)
    per robot, both relative to its heading at the start (+ = left)."""
    o = world.observe()
    h0, p0 = o.headings.copy(), o.positions.copy()
    for _ in range(periods):
        world.apply_turns(np.zeros(len(h0)))
        o = world.step()
    h1, dp = o.headings, o.positions - p0
    yaw = np.degrees(np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], np.sum(h0 * h1, axis=1)))
    lateral = h0[:, 0] * dp[:, 1] - h0[:, 1] * dp[:, 0]
    return yaw, lateral


def far_apart(n: int, spacing: float = 1.0) -> list[tuple[float, float, float]]:
    """n poses heading +x, side by side ``spacing`` apart (parallel, never meeting)."""
    return [(0.0, i * spacing, 0.0) for i in range(n)]


__all__ = ["stage", "drive_straight", "far_apart", "math"]
