"""What a differential-drive URDF says about the robot: :class:`RobotSpec` and :func:`inspect_urdf`.

Rules (see ``urdf/README.md``):

- Frame: the root link's frame, x forward, y left, z up (REP 103).
- Wheels: ``continuous`` joints whose axis, in the root frame, is lateral (parallel to y).
  Two of them on a common axis make a differential drive; the one with the larger y is the
  left wheel. Four (two per side, all axes parallel) make a skid-steer robot, driven as two
  sides (both wheels of a side get the same speed; the track is the mean lateral spacing, so
  turns are less exact than on two wheels). Anything else is refused unless the wheel joints
  are named with ``left_joint`` / ``right_joint``.
- Wheel radius: the wheel link's collision cylinder or sphere (else its visual one); mesh-only
  wheels need the ``wheel_radius`` override.
- Track: the lateral distance between the left and right wheel joint origins.
- Wheel speed limit and motor effort: the joints' ``<limit velocity effort>``, or overrides.
- Footprint: the largest horizontal distance of any collision primitive from the root
  origin (wheels included); mesh geometry is not loaded and is skipped.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import RobotError
from .urdf_io import load_urdf, parse_urdf_xml

log = logging.getLogger(__name__)

_LATERAL_COS = 0.99  # |axis . y| above this counts as a lateral (wheel) axis


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive robot as read from its URDF (SI units, radians).

    Attributes:
        name: robot name (the URDF's ``<robot name>``, or the shipped name).
        urdf: path of the URDF it was read from.
        root_link: the URDF's root link (the robot's pose is this link's frame).
        left_joints / right_joints: wheel joint names of each side (one each, or two for
            skid steer).
        left_signs / right_signs: +1 if a positive joint velocity drives that wheel forward
            (its axis points along +y of the root frame), -1 if the axis is flipped.
        wheel_radius: metres.
        track: lateral distance between the left and right wheels, metres.
        max_wheel_speed: wheel angular speed limit, rad/s.
        max_effort: motor torque limit per wheel, N m.
        footprint_radius: largest horizontal extent of the body from the root origin, metres.
        axle_height: height of the wheel axle above the root origin, metres (the root
            origin sits ``wheel_radius - axle_height`` above the ground).
        mass: sum of the links' inertial masses, kg (links without one count 0).
        massless_links: links that have no ``<inertial>``.
        overrides: the values given by the user instead of read from the file.
    """

    name: str
    urdf: str
    root_link: str
    left_joints: tuple[str, ...]
    right_joints: tuple[str, ...]
    left_signs: tuple[int, ...]
    right_signs: tuple[int, ...]
    wheel_radius: float
    track: float
    max_wheel_speed: float
    max_effort: float
    footprint_radius: float
    axle_height: float
    mass: float
    massless_links: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "track", "max_wheel_speed", "max_effort", "footprint_radius"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise RobotError(f"robot {self.name!r}: {name} must be a positive number, got {val!r}")
        if not self.left_joints or len(self.left_joints) != len(self.right_joints):
            raise RobotError(f"robot {self.name!r}: needs as many left as right wheel joints")

    @property
    def max_speed(self) -> float:
        """Top straight-line speed, m/s: max_wheel_speed * wheel_radius."""
        return self.max_wheel_speed * self.wheel_radius

    @property
    def skid_steer(self) -> bool:
        return len(self.left_joints) > 1

    def max_turn_rate(self, v: float) -> float:
        """Largest yaw rate (rad/s) at forward speed v with both wheels within their limit.

        omega_max = 2 (w_max r - v) / b; negative when v itself exceeds the top speed.
        """
        return 2.0 * (self.max_speed - abs(v)) / self.track

    def max_turn_per_period(self, v: float, T: float) -> float:
        """Largest heading change (rad) in one control period T at speed v."""
        return self.max_turn_rate(v) * T

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["max_speed"] = self.max_speed
        d["skid_steer"] = self.skid_steer
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


# ---------------------------------------------------------------------------------------------
def _primitive(geometry) -> tuple[str, float, float] | None:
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


def _wheel_radius(link, joint_name: str) -> float | None:
    for group in (link.collisions, link.visuals):
        for el in group:
            prim = _primitive(el.geometry)
            if prim and prim[0] in ("cylinder", "sphere"):
                return prim[1]
    return None


def _footprint(urdf, root: str) -> float:
    best = 0.0
    for link in urdf.robot.links:
        try:
            T_link = urdf.get_transform(link.name, root)
        except Exception:  # disconnected link: ignore
            continue
        for el in link.collisions:
            prim = _primitive(el.geometry)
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


def inspect_urdf(path: str | Path, *, name: str | None = None, wheel_radius: float | None = None,
                 track: float | None = None, max_wheel_speed: float | None = None,
                 max_effort: float | None = None, left_joint: str | None = None,
                 right_joint: str | None = None) -> RobotSpec:
    """Read a differential-drive robot from any URDF (parsed safely; meshes are not loaded).

    Args:
        path: the URDF file (never modified).
        name: name to report (default: the URDF's robot name).
        wheel_radius, track, max_wheel_speed, max_effort: overrides (SI units) for values the
            file lacks (mesh wheels, missing joint limits) or states wrongly.
        left_joint, right_joint: wheel joint names when they cannot be told automatically.

    Raises:
        RobotError: with one line saying why the file is not a usable differential drive.
    """
    path = Path(path)
    tree = parse_urdf_xml(path)
    urdf = load_urdf(path, tree)
    src = path.name
    root = urdf.base_link
    joints = {j.name: j for j in urdf.robot.joints}
    overrides = []

    def axis_in_root(j) -> np.ndarray:
        T = urdf.get_transform(j.child, root)
        a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        a = T[:3, :3] @ a
        return a / (np.linalg.norm(a) or 1.0)

    def origin_in_root(j) -> np.ndarray:
        return urdf.get_transform(j.child, root)[:3, 3]

    if (left_joint is None) != (right_joint is None):
        raise RobotError(f"{src}: give both left_joint and right_joint, or neither")
    if left_joint is not None:
        for jn in (left_joint, right_joint):
            if jn not in joints:
                raise RobotError(f"{src}: no joint named {jn!r}; joints: {', '.join(joints) or 'none'}")
            if joints[jn].type not in ("continuous", "revolute"):
                raise RobotError(f"{src}: joint {jn!r} is {joints[jn].type}, not a wheel (continuous) joint")
        left, right = [joints[left_joint]], [joints[right_joint]]
        overrides += ["left_joint", "right_joint"]
    else:
        cont = [j for j in urdf.robot.joints if j.type == "continuous"]
        if not cont:
            raise RobotError(f"{src}: no continuous (wheel) joints: not a differential-drive robot")
        lateral = [j for j in cont if abs(axis_in_root(j)[1]) >= _LATERAL_COS]
        if len(lateral) == 0:
            raise RobotError(f"{src}: {len(cont)} continuous joint(s) but none turns about a lateral (y) axis: "
                             "not a differential-drive robot")
        if len(lateral) == 1:
            raise RobotError(f"{src}: only one wheel joint ({lateral[0].name!r}): a differential drive needs two")
        ys = {j.name: origin_in_root(j)[1] for j in lateral}
        left = sorted([j for j in lateral if ys[j.name] > 1e-6], key=lambda j: j.name)
        right = sorted([j for j in lateral if ys[j.name] < -1e-6], key=lambda j: j.name)
        centre = [j for j in lateral if abs(ys[j.name]) <= 1e-6]
        if len(lateral) == 2 and len(left) == 1 and len(right) == 1:
            pass
        elif len(lateral) == 4 and len(left) == 2 and len(right) == 2:
            log.info("%s: four wheel joints, driven as a skid-steer robot (two per side)", src)
        else:
            raise RobotError(
                f"{src}: {len(lateral)} lateral wheel joints ({len(left)} left, {len(right)} right, "
                f"{len(centre)} on the centre line): cannot tell the two driven wheels apart; name them with "
                "left_joint/right_joint (--left-joint/--right-joint)")
    # common axis (for a two-wheel drive: the two joint origins lie on the axis line)
    for j in left + right:
        if abs(axis_in_root(j)[1]) < _LATERAL_COS:
            raise RobotError(f"{src}: wheel joint {j.name!r} does not turn about a lateral axis")
    if len(left) == 1:
        d = origin_in_root(left[0]) - origin_in_root(right[0])
        if abs(d[1]) < 1e-6:
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not side by side")
        off_axis = math.hypot(d[0], d[2])
        if off_axis > 0.05 * abs(d[1]) + 1e-4:
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not on a common axis "
                             f"(offset {off_axis * 1000:.1f} mm)")
    if origin_in_root(left[0])[1] < origin_in_root(right[0])[1]:
        left, right = right, left  # user named them the other way round: sides follow position
        log.warning("%s: left/right wheel joints swapped to match their positions (left = +y)", src)
    signs_l = tuple(1 if axis_in_root(j)[1] > 0 else -1 for j in left)
    signs_r = tuple(1 if axis_in_root(j)[1] > 0 else -1 for j in right)

    # wheel radius
    radii = {j.name: _wheel_radius(urdf.link_map[j.child], j.name) for j in left + right}
    if wheel_radius is not None:
        r = float(wheel_radius)
        overrides.append("wheel_radius")
    else:
        missing = [n for n, v in radii.items() if v is None]
        if missing:
            raise RobotError(f"{src}: wheel link of {missing[0]!r} has no cylinder or sphere geometry (mesh wheels?); "
                             "give the wheel radius (--wheel-radius METRES)")
        vals = list(radii.values())
        if max(vals) - min(vals) > 0.02 * max(vals):
            raise RobotError(f"{src}: wheels of different radii {sorted(set(vals))}; give --wheel-radius")
        r = float(np.mean(vals))

    # track
    if track is not None:
        b = float(track)
        overrides.append("track")
    else:
        yl = np.mean([origin_in_root(j)[1] for j in left])
        yr = np.mean([origin_in_root(j)[1] for j in right])
        b = float(yl - yr)

    # limits
    def limit_of(attr: str, override, label: str, option: str) -> float:
        if override is not None:
            overrides.append(label)
            return float(override)
        vals = []
        for j in left + right:
            lim = getattr(j.limit, attr, None) if j.limit is not None else None
            if lim is None or not (lim > 0) or not math.isfinite(lim):
                raise RobotError(f"{src}: wheel joint {j.name!r} has no {attr} limit; give {option}")
            vals.append(float(lim))
        return min(vals)

    w_max = limit_of("velocity", max_wheel_speed, "max_wheel_speed", "--max-wheel-speed RAD_PER_S")
    effort = limit_of("effort", max_effort, "max_effort", "--max-effort NEWTON_METRES")

    masses, massless = 0.0, []
    for link in urdf.robot.links:
        if link.inertial is None or link.inertial.mass is None:
            massless.append(link.name)
        else:
            masses += float(link.inertial.mass)
    footprint = _footprint(urdf, root)
    if footprint <= 0:
        footprint = b / 2 + r  # no collision primitives (meshes only): a rough bound
    axle = float(np.mean([origin_in_root(j)[2] for j in left + right]))
    return RobotSpec(
        name=name or urdf.robot.name or path.stem, urdf=str(path), root_link=root,
        left_joints=tuple(j.name for j in left), right_joints=tuple(j.name for j in right),
        left_signs=signs_l, right_signs=signs_r, wheel_radius=r, track=b, max_wheel_speed=w_max,
        max_effort=effort, footprint_radius=float(footprint), axle_height=axle, mass=masses,
        massless_links=tuple(massless), overrides=tuple(overrides))


# ---------------------------------------------------------------------------------------------
def _urdf_dir() -> Path:
    """The shipped robots' folder: ``urdf/`` beside the package in a source tree, else ``robots.urdf``."""
    src = Path(__file__).resolve().parent.parent / "urdf"
    if src.is_dir():
        return src
    return Path(str(resources.files("robots.urdf")))


def shipped_robots() -> dict[str, Path]:
    """Names and paths of the robots shipped in ``urdf/`` (installed as ``robots.urdf``)."""
    return {p.stem: p for p in sorted(_urdf_dir().glob("*.urdf"))}


def resolve_robot(name_or_path: str | Path) -> Path:
    """A shipped robot's name, or a path to a URDF file, as a path.

    Raises:
        RobotError: neither a shipped name nor an existing file.
    """
    s = str(name_or_path)
    ships = shipped_robots()
    if s in ships:
        return ships[s]
    p = Path(s)
    if p.is_file():
        return p
    if p.suffix.lower() == ".urdf" or "/" in s:
        raise RobotError(f"URDF file {s} does not exist")
    raise RobotError(f"unknown robot {s!r}; shipped robots: {', '.join(ships)} (or give a path to a .urdf file)")


def load_robot(name_or_path: str | Path, **overrides) -> RobotSpec:
    """:func:`resolve_robot` then :func:`inspect_urdf` (overrides as there)."""
    path = resolve_robot(name_or_path)
    ships = shipped_robots()
    name = overrides.pop("name", None) or (str(name_or_path) if str(name_or_path) in ships else None)
    return inspect_urdf(path, name=name, **overrides)

