"""An arena's walls and obstacles as static PyBullet bodies (docs/model.md, section 16).

Every body has mass 0 (a fixed base): a square wall is four boxes, a circular wall a ring of
boxes (segments no longer than about a twentieth of the radius, at least 24), each with its
inner face on the wall's line; box obstacles are boxes, cylinder obstacles cylinders, all
standing on the ground with the heights the config gives. They keep Bullet's default
collision groups (they collide with the robots) and a lateral friction of 0.5 (Bullet's
default). :meth:`robots.world.PyBulletWorld.robot_contacts` counts robot pairs only, so a
robot at a wall is not a robot-robot contact.
"""

from __future__ import annotations

import math

from pssim.config import ArenaConfig

from ._pb import pb

#: the colour of walls and obstacles in renders (RGBA)
ARENA_RGBA = (0.55, 0.55, 0.6, 1.0)
#: lateral friction of walls and obstacles
ARENA_FRICTION = 0.5


def _box(cid: int, half: tuple[float, float, float], pos: tuple[float, float, float], yaw: float) -> int:
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(half), physicsClientId=cid)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(half), rgbaColor=list(ARENA_RGBA), physicsClientId=cid)
    q = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
    return pb.createMultiBody(0, col, vis, list(pos), q, physicsClientId=cid)


def wall_segments(cfg: ArenaConfig) -> list[tuple[tuple[float, float, float], tuple[float, float], float]]:
    """(half extents, centre (x, y), yaw) of every wall box, the inner faces on the wall's line."""
    cx, cy = cfg.wall_center_m
    r, th, hz = cfg.wall_radius_m, cfg.wall_thickness_m, cfg.wall_height_m / 2
    out = []
    if cfg.wall == "square":
        half_len = r + th  # the corners overlap: no gap
        for k in range(4):
            ang = k * math.pi / 2
            d = r + th / 2
            out.append(((th / 2, half_len, hz), (cx + d * math.cos(ang), cy + d * math.sin(ang)), ang))
    elif cfg.wall == "circle":
        m = max(24, int(math.ceil(2 * math.pi * 20)))  # about r/20 long each
        d = r + th / 2
        half_len = (r + th) * math.tan(math.pi / m) * 1.02  # the outer corners meet
        for k in range(m):
            ang = 2 * math.pi * k / m
            out.append(((th / 2, half_len, hz), (cx + d * math.cos(ang), cy + d * math.sin(ang)), ang))
    return out


def build_arena_bodies(cfg: ArenaConfig, cid: int) -> list[int]:
    """Create the walls and obstacles in client ``cid``; returns their body ids."""
    ids = []
    for half, (x, y), yaw in wall_segments(cfg):
        ids.append(_box(cid, half, (x, y, half[2]), yaw))
    h = cfg.obstacle_height_m
    for (x, y), (hx, hy), yaw in zip(cfg.box_centers_m, cfg.box_half_sizes_m, cfg.box_yaws):
        ids.append(_box(cid, (hx, hy, h / 2), (x, y, h / 2), math.radians(yaw)))
    for (x, y), r in zip(cfg.cylinder_centers_m, cfg.cylinder_radii_m):
        col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, physicsClientId=cid)
        vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(ARENA_RGBA),
                                   physicsClientId=cid)
        ids.append(pb.createMultiBody(0, col, vis, [x, y, h / 2], physicsClientId=cid))
    for b in ids:
        pb.changeDynamics(b, -1, lateralFriction=ARENA_FRICTION, physicsClientId=cid)
    return ids


__all__ = ["ARENA_FRICTION", "ARENA_RGBA", "build_arena_bodies", "wall_segments"]
