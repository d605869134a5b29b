"""What a differential-drive URDF says about the robot: :class:`RobotSpec` and :func:`inspect_urdf`.

Rules (see ``urdf/README.md``):

- Frame: the root link's frame, x forward, y left, z up (REP 103).
- Wheels: ``continuous`` joints whose axis, in the root frame, is lateral (parallel to y).
  Two of them on a common axis make a differential drive; the one with the larger y is the
  left wheel. Four (two per side, all axes parallel) make a skid-steer robot, driven as two
  sides (both wheels of a side get the same speed; the track is the mean lateral spacing, so
  turns are less exact than on two wheels). Anything else is refused unless the wheel joints
  are named with ``left_joint`` / ``right_joint``.
- Wheel radius and contact point: the wheel link's largest collision cylinder (lying along the
  joint axis, whatever the joint frame's orientation) or sphere, else the visual one; its
  centre, in the root frame, is right above the point where the wheel touches the ground.
  Each side keeps its own radius (a warning when they differ); mesh-only wheels need the
  ``wheel_radius`` override (their contact point is then taken below the joint origin).
- Track: the lateral distance between the left and right contact points (not the joint
  origins, which a xacro file may roll or set inboard of the wheel). The drive uses
  ``effective_track_m``: the same, unless set (calibration measures it for skid steer).
- Casters and skids: every non-wheel link whose collision geometry (box, cylinder, sphere or
  mesh) reaches within ``GROUND_TOLERANCE_M`` of the wheels' contact plane.
- Wheel speed limit and motor effort: the joints' ``<limit velocity effort>``, or overrides.
- Footprint: the largest horizontal distance of any collision primitive from the root
  origin (wheels included); mesh geometry is not loaded and is skipped.

The reading steps are :class:`robots.urdf_reader.UrdfReader`'s and the shape measurements
:mod:`robots.urdf_geometry`'s; this module holds the result (:class:`RobotSpec`), the order of
the steps (:func:`inspect_urdf`) and the shipped robots.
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
from .urdf_geometry import collision_size_mismatch, footprint, footprint_hull
from .urdf_io import load_urdf, read_urdf
from .urdf_reader import UrdfReader

log = logging.getLogger(__name__)

#: a non-wheel link whose collision geometry comes this close to the wheels' contact plane (or
#: below it) touches the ground: a caster or skid (the shipped casters sit 1 mm above it)
GROUND_TOLERANCE_M = 0.0015


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive robot as read from its URDF (SI units, radians).

    Geometry is read from the wheels' collision shapes, not from their joint frames: each wheel's
    collision cylinder or sphere (else its visual one) gives its radius and its centre, expressed
    in the root frame; the point where it touches the ground lies right below that centre. The
    track is the lateral distance between those contact points (so wheel frames rolled by 90
    degrees, or cylinders set outboard of the joint, are read right). Each side keeps its own
    radius, and :mod:`robots.drive` converts speeds per side (omega_left = v_left / r_left).

    Attributes:
        name: robot name (the URDF's ``<robot name>``, or the shipped name).
        urdf: path of the URDF it was read from.
        root_link: the URDF's root link (the robot's pose is this link's frame).
        left_joints / right_joints: wheel joint names of each side (one each, or two for
            skid steer).
        left_signs / right_signs: +1 if a positive joint velocity drives that wheel forward
            (its axis points along +y of the root frame), -1 if the axis is flipped.
        wheel_radius: metres, the mean of the two sides (kept for code that wants one radius;
            the drive uses the per-side radii).
        track: geometric track, metres: the lateral distance between the left and right wheels'
            ground contact points (for skid steer the mean over each side's wheels).
        max_wheel_speed: wheel angular speed limit, rad/s.
        max_effort: motor torque limit per wheel, N m.
        footprint_radius: largest horizontal extent of the body from the root origin, metres.
        axle_height: height of the wheel centres above the root origin, metres (mean).
        mass: sum of the links' inertial masses, kg (links without one count 0).
        massless_links: links that have no ``<inertial>``.
        overrides: the ``inspect_urdf`` keywords given by the user instead of read from the file
            (:meth:`override_kwargs` gives them back with their values).
        wheel_radius_left_m / wheel_radius_right_m: radius of each side's wheel(s), metres
            (mean over a side's wheels for skid steer). None in the constructor = ``wheel_radius``.
        effective_track_m: the track the drive converts turns with, metres. It is the geometric
            ``track`` unless set (``inspect_urdf(effective_track=...)``, e.g. by calibration,
            which measures it for skid steer, where wheels scrub and turns need more than the
            geometric spacing). None in the constructor = ``track``.
        track_joints_m: the lateral distance between the wheel joint origins (what older pssim
            versions used as the track), metres, reported beside ``track``.
        contact_z_m: height of the wheels' ground contact plane in the root frame, metres (the
            lowest wheel point; the root origin sits ``-contact_z_m`` above the ground).
        ground_links: non-wheel links whose collision geometry reaches within
            ``GROUND_TOLERANCE_M`` of the contact plane (casters and skids, of any shape); the
            world gives them ``PhysicsConfig.caster_friction``.
        link_clearance_m: (link, clearance in metres above the contact plane) of every non-wheel
            link with collision geometry whose lowest point could be measured (negative: below).
        substitutions: one line per ROS substitution arg (``$(optenv ...)``, ``$(arg ...)``,
            ``$(find ...)``) expanded in the file's text.
        warnings: one line per thing that is legal but suspect (wheels of different radii,
            an eccentric wheel, a collision shape much larger or smaller than the visual one),
            also logged.
        axle_midpoint_m: (x, y), root frame, metres: the midpoint between the left and right wheels'
            ground contact points, the point a differential drive turns about; the robot's
            reference point (:class:`robots.world.PyBulletWorld` reports and places robots by it).
        footprint_hull_m: ((x, y), ...), root frame, metres: the convex hull (counter-clockwise)
            of every collision shape's projection on the ground plane; distances between robots
            are measured between these (:class:`robots.monitors.DistanceMonitor`). Empty when
            the file has no collision geometry that could be read.
        collision_size_warnings: the lines of ``warnings`` on collision shapes more than
            ``urdf_geometry.COLLISION_SIZE_WARN_REL`` larger or smaller than their link's visual
            shape (calibration repeats them as a WARN line).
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
    wheel_radius_left_m: float | None = None
    wheel_radius_right_m: float | None = None
    effective_track_m: float | None = None
    track_joints_m: float | None = None
    contact_z_m: float | None = None
    ground_links: tuple[str, ...] = ()
    link_clearance_m: tuple[tuple[str, float], ...] = ()
    substitutions: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    collision_size_warnings: tuple[str, ...] = ()
    axle_midpoint_m: tuple[float, float] = (0.0, 0.0)
    footprint_hull_m: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        defaults = {"wheel_radius_left_m": self.wheel_radius, "wheel_radius_right_m": self.wheel_radius,
                    "effective_track_m": self.track, "track_joints_m": self.track,
                    "contact_z_m": self.axle_height - self.wheel_radius}
        for key, val in defaults.items():
            if getattr(self, key) is None:
                object.__setattr__(self, key, val)
        for name in ("wheel_radius", "track", "max_wheel_speed", "max_effort", "footprint_radius",
                     "wheel_radius_left_m", "wheel_radius_right_m", "effective_track_m"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise RobotError(f"robot {self.name!r}: {name} must be a positive number, got {val!r}")
        if not self.left_joints or len(self.left_joints) != len(self.right_joints):
            raise RobotError(f"robot {self.name!r}: needs as many left as right wheel joints")

    @property
    def wheel_radii(self) -> tuple[float, float]:
        """(left, right) wheel radius, metres."""
        return (self.wheel_radius_left_m, self.wheel_radius_right_m)

    @property
    def max_speed(self) -> float:
        """Top straight-line speed, m/s: max_wheel_speed times the smaller side's radius (the
        side that reaches the wheel limit first when both roll at the same ground speed)."""
        return self.max_wheel_speed * min(self.wheel_radius_left_m, self.wheel_radius_right_m)

    @property
    def skid_steer(self) -> bool:
        return len(self.left_joints) > 1

    def max_turn_rate(self, v: float) -> float:
        """Largest yaw rate (rad/s) at forward speed v with both wheels within their limit, in
        either direction: omega_max = 2 (w_max min(r_left, r_right) - v) / b_effective;
        negative when v itself exceeds the top speed."""
        return 2.0 * (self.max_speed - abs(v)) / self.effective_track_m

    def max_turn_per_period(self, v: float, T: float) -> float:
        """Largest heading change (rad) in one control period T at speed v."""
        return self.max_turn_rate(v) * T

    def override_kwargs(self) -> dict:
        """The ``inspect_urdf`` keywords that reproduce this spec's overrides."""
        values = {"wheel_radius": self.wheel_radius, "track": self.track, "effective_track": self.effective_track_m,
                  "max_wheel_speed": self.max_wheel_speed, "max_effort": self.max_effort,
                  "wheel_radius_left": self.wheel_radius_left_m, "wheel_radius_right": self.wheel_radius_right_m,
                  "left_joint": self.left_joints[0], "right_joint": self.right_joints[0]}
        return {k: values[k] for k in self.overrides if k in values}

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["max_speed"] = self.max_speed
        d["skid_steer"] = self.skid_steer
        d["link_clearance_m"] = {k: v for k, v in self.link_clearance_m}
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def inspect_urdf(path: str | Path, *, name: str | None = None, wheel_radius: float | None = None,
                 track: float | None = None, max_wheel_speed: float | None = None,
                 max_effort: float | None = None, left_joint: str | None = None,
                 right_joint: str | None = None, effective_track: float | None = None,
                 wheel_radius_left: float | None = None, wheel_radius_right: float | None = None,
                 ground_tolerance: float = GROUND_TOLERANCE_M) -> RobotSpec:
    """Read a differential-drive robot from any URDF (parsed safely; meshes are not loaded,
    except those of non-wheel collision shapes, for their lowest point).

    Args:
        path: the URDF file (never modified).
        name: name to report (default: the URDF's robot name).
        wheel_radius, track, max_wheel_speed, max_effort: overrides (SI units) for values the
            file lacks (mesh wheels, missing joint limits) or states wrongly; ``wheel_radius``
            sets both sides, ``wheel_radius_left`` / ``wheel_radius_right`` one side each.
        effective_track: the track the drive uses (default: the geometric track), e.g. the
            one calibration measured for a skid-steer robot.
        left_joint, right_joint: wheel joint names when they cannot be told automatically.
        ground_tolerance: metres above the wheels' contact plane within which a non-wheel link
            counts as touching the ground (a caster or skid).

    Raises:
        RobotError: with one line saying why the file is not a usable differential drive.
    """
    path = Path(path)
    tree, subs = read_urdf(path)
    urdf = load_urdf(path, tree)
    rd = UrdfReader(path, urdf, log)
    left, right = rd.wheel_joints(left_joint, right_joint)
    # a height offset is allowed where both wheels still touch the ground (unequal wheels on
    # parallel axles): checked once the radii are known (UrdfReader.check_radii)
    z_offset = rd.common_axis(left, right)
    left, right, signs_l, signs_r = rd.sides(left, right)

    # wheel shapes: radius and centre (in the root frame) of the round shape each wheel rolls on
    side_override = wheel_radius_left is not None and wheel_radius_right is not None
    shapes = rd.wheel_shapes(left + right, need_radius=wheel_radius is None and not side_override)
    if wheel_radius is not None:
        rd.overrides.append("wheel_radius")
    r_left = rd.side_radius(left, shapes, wheel_radius_left, "wheel_radius_left", wheel_radius)
    r_right = rd.side_radius(right, shapes, wheel_radius_right, "wheel_radius_right", wheel_radius)
    rd.check_radii(left, right, shapes, r_left, r_right, z_offset)
    r = 0.5 * (r_left + r_right)
    # track: between the ground contact points (right below each wheel's centre)
    b_joints, b, b_eff = rd.track(left, right, shapes, track, effective_track)
    w_max, effort = rd.limits(left + right, max_wheel_speed, max_effort)

    masses, massless = rd.masses()
    rd.check_masses()
    size_lines = collision_size_mismatch(urdf)
    for line in size_lines:
        rd.warn(line)
    fp = footprint(urdf, rd.root)
    if fp <= 0:
        fp = b / 2 + r  # no collision primitives (meshes only): a rough bound
    centres_z = [rd.contact(j, shapes)[2] for j in left + right]
    axle = float(np.mean(centres_z))
    radii = [r_left] * len(left) + [r_right] * len(right)
    contact_z = float(min(z - rr for z, rr in zip(centres_z, radii)))
    # non-wheel links near the contact plane: casters and skids, whatever their shape
    clearances, ground = rd.ground_links({j.child for j in left + right}, contact_z, ground_tolerance)
    mid = 0.5 * (np.mean([rd.contact(j, shapes)[:2] for j in left], axis=0)
                 + np.mean([rd.contact(j, shapes)[:2] for j in right], axis=0))
    hull = footprint_hull(urdf, rd.root, path.resolve().parent)
    return RobotSpec(
        name=name or urdf.robot.name or path.stem, urdf=str(path), root_link=rd.root,
        left_joints=tuple(j.name for j in left), right_joints=tuple(j.name for j in right),
        left_signs=signs_l, right_signs=signs_r, wheel_radius=r, track=b, max_wheel_speed=w_max,
        max_effort=effort, footprint_radius=float(fp), axle_height=axle, mass=masses,
        massless_links=tuple(massless), overrides=tuple(rd.overrides), wheel_radius_left_m=r_left,
        wheel_radius_right_m=r_right, effective_track_m=b_eff, track_joints_m=b_joints, contact_z_m=contact_z,
        ground_links=tuple(ground), link_clearance_m=tuple(clearances), substitutions=tuple(subs),
        warnings=tuple(rd.warnings), collision_size_warnings=tuple(size_lines),
        axle_midpoint_m=(float(mid[0]), float(mid[1])),
        footprint_hull_m=tuple((float(x), float(y)) for x, y in hull))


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
    if p.is_file() or (p.exists() and (p.suffix.lower() == ".urdf" or "/" in s)):
        return p  # a folder, FIFO or device is refused in one line when read (robots.urdf_io)
    if p.suffix.lower() == ".urdf" or "/" in s:
        raise RobotError(f"URDF file {s} does not exist")
    raise RobotError(f"unknown robot {s!r}; shipped robots: {', '.join(ships)} (or give a path to a .urdf file)")


def load_robot(name_or_path: str | Path, **overrides) -> RobotSpec:
    """:func:`resolve_robot` then :func:`inspect_urdf` (overrides as there)."""
    path = resolve_robot(name_or_path)
    ships = shipped_robots()
    name = overrides.pop("name", None) or (str(name_or_path) if str(name_or_path) in ships else None)
    return inspect_urdf(path, name=name, **overrides)

