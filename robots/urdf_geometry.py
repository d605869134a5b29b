"""The shapes of a URDF's links, in the root frame: what :func:`robots.spec.inspect_urdf` measures.

A wheel's round shape (:func:`wheel_shape`: its largest collision cylinder along the joint axis
or sphere, else the visual one), the lowest point of any collision element (:func:`lowest_z`,
meshes included: their vertices are loaded with trimesh), the footprint (:func:`footprint`: the
largest horizontal distance of any collision primitive from the root origin; meshes skipped)
and whether a joint's limit is usable (:func:`usable_limit`). Nothing here reads or writes files
except the meshes :func:`mesh_vertices` loads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import RobotError
from .urdf_io import resolve_mesh

__all__ = ["COLLISION_SIZE_WARN_REL", "LATERAL_COS", "WheelShape", "collision_points_xy", "collision_size_mismatch",
           "convex_hull_xy", "footprint", "footprint_hull", "lowest_z", "mesh_vertices", "origin_of", "primitive", "usable_limit", "wheel_shape"]

LATERAL_COS = 0.99  # |axis . y| above this counts as a lateral (wheel) axis


def primitive(geometry) -> tuple[str, float, float] | None:
    """(kind, radius or half-diagonal in xy, height) of a collision primitive, or None (mesh)."""
    if geometry is None:
        return None
    if geometry.cylinder is not None:
        return "cylinder", float(geometry.cylinder.radius), float(geometry.cylinder.length)
    if geometry.sphere is not None:
        return "sphere", float(geometry.sphere.radius), 2 * float(geometry.sphere.radius)
    if geometry.box is not None:
        sx, sy, sz = (float(x) for x in geometry.box.size)
        return "box", 0.5 * math.hypot(sx, sy), sz
    return None


def origin_of(el) -> np.ndarray:
    """The 4 x 4 transform of an element's ``<origin>`` (identity when it has none)."""
    return np.eye(4) if getattr(el, "origin", None) is None else np.asarray(el.origin, dtype=float)


@dataclass(frozen=True)
class WheelShape:
    """The round shape a wheel rolls on: radius, centre (root frame), kind and where it was read."""

    radius: float
    centre: np.ndarray  # root frame
    kind: str  # "cylinder" / "sphere"
    source: str  # "collision" / "visual"


def wheel_shape(src: str, link, T_link: np.ndarray, axis_root: np.ndarray, joint_name: str,
                 need_radius: bool) -> WheelShape | None:
    """The round shape a wheel rolls on: its link's largest collision cylinder or sphere (else
    the visual one), with its centre in the root frame. A cylinder must lie along the joint
    axis (whatever the joint frame's orientation); None when the link has only meshes."""
    for source, group in (("collision", link.collisions), ("visual", link.visuals)):
        best = None
        for el in group:
            g = el.geometry
            if g is None:
                continue
            T = T_link @ origin_of(el)
            if g.cylinder is not None:
                r = float(g.cylinder.radius)
                cyl_axis = T[:3, :3] @ np.array([0.0, 0.0, 1.0])
                cos = abs(float(cyl_axis @ axis_root)) / (np.linalg.norm(cyl_axis) or 1.0)
                if cos < LATERAL_COS:
                    if not need_radius:
                        continue
                    raise RobotError(
                        f"{src}: the {source} cylinder of wheel link {link.name!r} ({joint_name!r}) lies "
                        f"{math.degrees(math.acos(min(1.0, cos))):.0f} deg off the joint axis, so it does not "
                        "roll on its rim; fix the file or give --wheel-radius")
                cand = WheelShape(r, T[:3, 3].copy(), "cylinder", source)
            elif g.sphere is not None:
                cand = WheelShape(float(g.sphere.radius), T[:3, 3].copy(), "sphere", source)
            else:
                continue
            if best is None or cand.radius > best.radius:
                best = cand
        if best is not None:
            return best
    return None


def mesh_vertices(filename: str, scale, urdf_dir: Path, cache: dict) -> np.ndarray | None:
    """Vertices (n, 3) of a mesh file (scaled), or None when it cannot be found or read."""
    path = resolve_mesh(filename, urdf_dir)
    if path is None:
        return None
    if path not in cache:
        try:
            import trimesh

            mesh = trimesh.load(str(path), force="mesh", process=False)
            cache[path] = np.asarray(mesh.vertices, dtype=float)
        except Exception:  # noqa: BLE001 - any unreadable mesh: clearance unknown
            cache[path] = None
    v = cache[path]
    if v is None or len(v) == 0:
        return None
    s = np.ones(3) if scale is None else np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    return v * s


def lowest_z(el, T_link: np.ndarray, urdf_dir: Path, cache: dict) -> float | None:
    """Lowest z (root frame) of one collision element: box, cylinder, sphere or mesh."""
    g = el.geometry
    if g is None:
        return None
    T = T_link @ origin_of(el)
    R, c = T[:3, :3], T[:3, 3]
    if g.sphere is not None:
        return float(c[2] - float(g.sphere.radius))
    if g.box is not None:
        half = 0.5 * np.asarray(g.box.size, dtype=float)
        return float(c[2] - np.abs(R[2, :]) @ half)
    if g.cylinder is not None:
        r, h = float(g.cylinder.radius), float(g.cylinder.length)
        az = abs(float(R[2, 2]))  # z component of the cylinder axis
        return float(c[2] - (az * h / 2 + r * math.sqrt(max(0.0, 1 - az * az))))
    if g.mesh is not None and g.mesh.filename:
        v = mesh_vertices(g.mesh.filename, g.mesh.scale, urdf_dir, cache)
        if v is None:
            return None
        return float(np.min(v @ R[2, :] + c[2]))
    return None


def footprint(urdf, root: str) -> float:
    """The largest horizontal distance of any collision primitive from the root origin, metres
    (0 when there are none: meshes are skipped)."""
    best = 0.0
    for link in urdf.robot.links:
        try:
            T_link = urdf.get_transform(link.name, root)
        except Exception:  # disconnected link: ignore
            continue
        for el in link.collisions:
            prim = primitive(el.geometry)
            if prim is None:
                continue
            origin = np.eye(4) if el.origin is None else el.origin
            T = T_link @ origin
            centre = T[:3, 3]
            if prim[0] == "box":
                sx, sy, sz = (float(x) for x in el.geometry.box.size)
                corners = np.array([[a * sx / 2, b * sy / 2, c * sz / 2, 1.0]
                                    for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
                pts = (T @ corners.T).T[:, :2]
                best = max(best, float(np.max(np.hypot(pts[:, 0], pts[:, 1]))))
            elif prim[0] == "sphere":
                best = max(best, float(np.hypot(*centre[:2])) + prim[1])
            else:  # cylinder along T's z: sample both rim circles
                r, h = prim[1], prim[2]
                ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
                rim = np.array([[r * np.cos(a), r * np.sin(a), z, 1.0] for z in (-h / 2, h / 2) for a in ang])
                pts = (T @ rim.T).T[:, :2]
                best = max(best, float(np.max(np.hypot(pts[:, 0], pts[:, 1]))))
    return best


def _circle(r: float, k: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def collision_points_xy(el, T_link: np.ndarray, urdf_dir: Path | None, cache: dict, k: int = 32) -> np.ndarray:
    """(m, 2) points, root frame, whose convex hull in the ground plane covers one collision
    element: a box's corners, a cylinder's rims and a sphere's horizontal great circle sampled
    at ``k`` points (a polygon through them, inside the shape by at most 1 - cos(pi/k) of the
    radius: 0.5% at 32), a mesh's vertices (none when it cannot be read)."""
    g = el.geometry
    if g is None:
        return np.empty((0, 2))
    T = T_link @ origin_of(el)
    if g.box is not None:
        sx, sy, sz = (float(x) for x in g.box.size)
        local = np.array([[a * sx / 2, b * sy / 2, c * sz / 2] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
    elif g.cylinder is not None:
        r, h = float(g.cylinder.radius), float(g.cylinder.length)
        rim = _circle(r, k)
        local = np.concatenate([np.column_stack([rim, np.full(k, z)]) for z in (-h / 2, h / 2)])
    elif g.sphere is not None:
        c = T[:3, 3]
        return c[:2] + _circle(float(g.sphere.radius), k)
    elif g.mesh is not None and g.mesh.filename and urdf_dir is not None:
        v = mesh_vertices(g.mesh.filename, g.mesh.scale, urdf_dir, cache)
        if v is None:
            return np.empty((0, 2))
        local = v
    else:
        return np.empty((0, 2))
    return (local @ T[:3, :3].T + T[:3, 3])[:, :2]


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """The convex hull of (m, 2) points, counter-clockwise, no repeated first vertex (monotone
    chain); fewer than three distinct points are returned as they are."""
    pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def footprint_hull(urdf, root: str, urdf_dir: Path | None = None) -> np.ndarray:
    """(k, 2) counter-clockwise vertices, root frame, of the convex hull of every collision
    shape's projection on the ground plane (meshes included when ``urdf_dir`` lets them be
    read): what two robots' distance is measured between (:class:`robots.monitors.DistanceMonitor`)."""
    cache: dict = {}
    pts = [np.empty((0, 2))]
    for link in urdf.robot.links:
        try:
            T_link = urdf.get_transform(link.name, root)
        except Exception:  # noqa: BLE001 - disconnected link: ignore
            continue
        pts += [collision_points_xy(el, T_link, urdf_dir, cache) for el in link.collisions]
    return convex_hull_xy(np.concatenate(pts))


#: a link's collision shape this much larger (or smaller) than its visual one is warned of
COLLISION_SIZE_WARN_REL = 0.25


def collision_size_mismatch(urdf, tolerance: float = COLLISION_SIZE_WARN_REL) -> list[str]:
    """One line per link whose largest collision primitive's radius (box: half-diagonal in its
    xy plane) differs from its largest visual primitive's by more than ``tolerance`` (relative):
    the robot touches things where it is not drawn, or is drawn where it does not touch. Links
    with meshes only on either side are not compared."""
    lines = []
    for link in urdf.robot.links:
        def largest(elements):
            prims = [p for p in (primitive(el.geometry) for el in elements) if p is not None]
            return max(prims, key=lambda p: p[1], default=None)
        col, vis = largest(link.collisions), largest(link.visuals)
        if col is None or vis is None or vis[1] <= 0:
            continue
        rel = col[1] / vis[1] - 1.0
        if abs(rel) > tolerance:
            what = "half-diagonal" if col[0] == "box" else "radius"
            effect = "touches things where it is not drawn" if rel > 0 else "is drawn where it touches nothing"
            lines.append(f"link {link.name!r}: collision {col[0]} {what} {col[1] * 1000:.1f} mm is "
                         f"{abs(rel) * 100:.0f}% {'larger' if rel > 0 else 'smaller'} than the visual {vis[0]}'s "
                         f"{vis[1] * 1000:.1f} mm (it {effect})")
    return lines


def usable_limit(joint, attr: str) -> bool:
    """Whether a joint's ``<limit attr>`` is there, finite and > 0."""
    lim = getattr(joint.limit, attr, None) if joint.limit is not None else None
    try:
        return lim is not None and math.isfinite(float(lim)) and float(lim) > 0
    except (TypeError, ValueError):
        return False
