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
from .urdf_io import load_urdf, read_urdf, resolve_mesh

log = logging.getLogger(__name__)

_LATERAL_COS = 0.99  # |axis . y| above this counts as a lateral (wheel) axis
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
            an eccentric wheel), also logged.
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


def _origin(el) -> np.ndarray:
    return np.eye(4) if getattr(el, "origin", None) is None else np.asarray(el.origin, dtype=float)


@dataclass(frozen=True)
class _WheelShape:
    radius: float
    centre: np.ndarray  # root frame
    kind: str  # "cylinder" / "sphere"
    source: str  # "collision" / "visual"


def _wheel_shape(src: str, link, T_link: np.ndarray, axis_root: np.ndarray, joint_name: str,
                 need_radius: bool) -> _WheelShape | None:
    """The round shape a wheel rolls on: its link's largest collision cylinder or sphere (else
    the visual one), with its centre in the root frame. A cylinder must lie along the joint
    axis (whatever the joint frame's orientation); None when the link has only meshes."""
    for source, group in (("collision", link.collisions), ("visual", link.visuals)):
        best = None
        for el in group:
            g = el.geometry
            if g is None:
                continue
            T = T_link @ _origin(el)
            if g.cylinder is not None:
                r = float(g.cylinder.radius)
                cyl_axis = T[:3, :3] @ np.array([0.0, 0.0, 1.0])
                cos = abs(float(cyl_axis @ axis_root)) / (np.linalg.norm(cyl_axis) or 1.0)
                if cos < _LATERAL_COS:
                    if not need_radius:
                        continue
                    raise RobotError(
                        f"{src}: the {source} cylinder of wheel link {link.name!r} ({joint_name!r}) lies "
                        f"{math.degrees(math.acos(min(1.0, cos))):.0f} deg off the joint axis, so it does not "
                        "roll on its rim; fix the file or give --wheel-radius")
                cand = _WheelShape(r, T[:3, 3].copy(), "cylinder", source)
            elif g.sphere is not None:
                cand = _WheelShape(float(g.sphere.radius), T[:3, 3].copy(), "sphere", source)
            else:
                continue
            if best is None or cand.radius > best.radius:
                best = cand
        if best is not None:
            return best
    return None


def _mesh_vertices(filename: str, scale, urdf_dir: Path, cache: dict) -> np.ndarray | None:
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


def _lowest_z(el, T_link: np.ndarray, urdf_dir: Path, cache: dict) -> float | None:
    """Lowest z (root frame) of one collision element: box, cylinder, sphere or mesh."""
    g = el.geometry
    if g is None:
        return None
    T = T_link @ _origin(el)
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
        v = _mesh_vertices(g.mesh.filename, g.mesh.scale, urdf_dir, cache)
        if v is None:
            return None
        return float(np.min(v @ R[2, :] + c[2]))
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


def _usable_limit(joint, attr: str) -> bool:
    """Whether a joint's ``<limit attr>`` is there, finite and > 0."""
    lim = getattr(joint.limit, attr, None) if joint.limit is not None else None
    try:
        return lim is not None and math.isfinite(float(lim)) and float(lim) > 0
    except (TypeError, ValueError):
        return False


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
    src = path.name
    root = urdf.base_link
    joints = {j.name: j for j in urdf.robot.joints}
    overrides = []
    warnings: list[str] = []

    def warn(msg: str) -> None:
        warnings.append(msg)
        log.warning("%s: %s", src, msg)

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
        tol = 0.05 * abs(d[1]) + 1e-4
        if abs(d[0]) > tol:  # one wheel ahead of the other: no common axis at all
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not on a common axis "
                             f"(offset {math.hypot(d[0], d[2]) * 1000:.1f} mm)")
        # a height offset is allowed where both wheels still touch the ground (unequal wheels on
        # parallel axles): checked once the radii are known, below
        z_offset = float(d[2]) if abs(d[2]) > tol else 0.0
    else:
        z_offset = 0.0
    if origin_in_root(left[0])[1] < origin_in_root(right[0])[1]:
        left, right = right, left  # user named them the other way round: sides follow position
        log.warning("%s: left/right wheel joints swapped to match their positions (left = +y)", src)
    signs_l = tuple(1 if axis_in_root(j)[1] > 0 else -1 for j in left)
    signs_r = tuple(1 if axis_in_root(j)[1] > 0 else -1 for j in right)

    # wheel shapes: radius and centre (in the root frame) of the round shape each wheel rolls on
    side_override = wheel_radius_left is not None and wheel_radius_right is not None
    need_radius = wheel_radius is None and not side_override
    shapes: dict[str, _WheelShape | None] = {}
    for j in left + right:
        T_link = urdf.get_transform(j.child, root)
        shape = _wheel_shape(src, urdf.link_map[j.child], T_link, axis_in_root(j), j.name, need_radius)
        shapes[j.name] = shape
        if shape is not None:
            o, a = origin_in_root(j), axis_in_root(j)
            rel = shape.centre - o
            off = float(np.linalg.norm(rel - (rel @ a) * a))
            if off > 0.01 * shape.radius + 1e-5:
                warn(f"the {shape.kind} of wheel {j.name!r} is centred {off * 1000:.1f} mm off its joint axis "
                     "(an eccentric wheel)")

    def side_radius(side, override, label):
        if override is not None:
            overrides.append(label)
            return float(override)
        if wheel_radius is not None:
            return float(wheel_radius)
        missing = [j.name for j in side if shapes[j.name] is None]
        if missing:
            raise RobotError(f"{src}: wheel link of {missing[0]!r} has no cylinder or sphere geometry (mesh wheels?); "
                             "give the wheel radius (--wheel-radius METRES)")
        vals = [shapes[j.name].radius for j in side]
        if max(vals) - min(vals) > 1e-6 * max(vals):
            warn(f"the wheels {', '.join(j.name for j in side)} of one side have different radii "
                 f"({', '.join(f'{v * 1000:.2f}' for v in vals)} mm): they scrub against each other")
        return float(np.mean(vals))

    if wheel_radius is not None:
        overrides.append("wheel_radius")
    r_left = side_radius(left, wheel_radius_left, "wheel_radius_left")
    r_right = side_radius(right, wheel_radius_right, "wheel_radius_right")
    if abs(r_left - r_right) > 1e-6 * max(r_left, r_right):
        warn(f"left and right wheel radii differ: {r_left * 1000:.2f} mm and {r_right * 1000:.2f} mm "
             f"({(r_right - r_left) / min(r_left, r_right) * 100:+.2f}%); each side's speed is converted with its "
             "own radius")
    if z_offset:
        ground = [float((shapes[j.name].centre[2] if shapes[j.name] is not None else origin_in_root(j)[2]) - rad)
                  for j, rad in ((left[0], r_left), (right[0], r_right))]
        if abs(ground[0] - ground[1]) > 1e-3:
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not on a common axis "
                             f"(height offset {abs(z_offset) * 1000:.1f} mm, and the wheels' lowest points differ by "
                             f"{abs(ground[0] - ground[1]) * 1000:.1f} mm: one wheel would not touch the ground)")
        warn(f"wheel axles parallel but not common: height offset {abs(z_offset) * 1000:.1f} mm (radii "
             f"{r_left * 1000:.2f} and {r_right * 1000:.2f} mm, both touch the ground); each side converted with its "
             "own radius")
    r = 0.5 * (r_left + r_right)

    # track: between the ground contact points (right below each wheel's centre)
    def contact(j) -> np.ndarray:
        s = shapes[j.name]
        return s.centre if s is not None else origin_in_root(j)

    b_joints = float(np.mean([origin_in_root(j)[1] for j in left]) - np.mean([origin_in_root(j)[1] for j in right]))
    if track is not None:
        b = float(track)
        overrides.append("track")
    else:
        b = float(np.mean([contact(j)[1] for j in left]) - np.mean([contact(j)[1] for j in right]))
        if b <= 0:
            raise RobotError(f"{src}: the left wheels' contact points are not left of the right ones "
                             f"(track {b * 1000:.1f} mm)")
    if effective_track is not None:
        b_eff = float(effective_track)
        overrides.append("effective_track")
    else:
        b_eff = b

    # limits
    def limit_of(attr: str, override, label: str) -> float | None:
        if override is not None:
            overrides.append(label)
            return float(override)
        vals = []
        for j in left + right:
            if not _usable_limit(j, attr):
                return None
            vals.append(float(getattr(j.limit, attr)))
        return min(vals)

    w_max = limit_of("velocity", max_wheel_speed, "max_wheel_speed")
    effort = limit_of("effort", max_effort, "max_effort")
    lacking = [(what, flag) for val, what, flag in ((w_max, "velocity", "--max-wheel-speed RAD_PER_S"),
                                                    (effort, "effort", "--max-effort NEWTON_METRES")) if val is None]
    if lacking:
        joint_name = next((j.name for j in left + right if any(not _usable_limit(j, w) for w, _ in lacking)),
                          (left + right)[0].name)
        raise RobotError(f"{src}: wheel joint {joint_name!r} has no positive {' or '.join(w for w, _ in lacking)} "
                         f"limit; give {' '.join(f for _, f in lacking)}")

    masses, massless = 0.0, []
    for link in urdf.robot.links:
        if link.inertial is None or link.inertial.mass is None:
            massless.append(link.name)
        else:
            masses += float(link.inertial.mass)
    footprint = _footprint(urdf, root)
    if footprint <= 0:
        footprint = b / 2 + r  # no collision primitives (meshes only): a rough bound
    centres_z = [contact(j)[2] for j in left + right]
    axle = float(np.mean(centres_z))
    radii = [r_left] * len(left) + [r_right] * len(right)
    contact_z = float(min(z - rr for z, rr in zip(centres_z, radii)))

    # non-wheel links near the contact plane: casters and skids, whatever their shape
    wheel_links = {j.child for j in left + right}
    urdf_dir, cache = path.resolve().parent, {}
    clearances, ground = [], []
    for link in urdf.robot.links:
        if link.name in wheel_links or not link.collisions:
            continue
        try:
            T_link = urdf.get_transform(link.name, root)
        except Exception:  # noqa: BLE001 - a link outside the tree
            continue
        lows = [_lowest_z(el, T_link, urdf_dir, cache) for el in link.collisions]
        lows = [z for z in lows if z is not None]
        if not lows:
            continue
        clear = float(min(lows) - contact_z)
        clearances.append((link.name, clear))
        if clear <= ground_tolerance:
            ground.append(link.name)
    return RobotSpec(
        name=name or urdf.robot.name or path.stem, urdf=str(path), root_link=root,
        left_joints=tuple(j.name for j in left), right_joints=tuple(j.name for j in right),
        left_signs=signs_l, right_signs=signs_r, wheel_radius=r, track=b, max_wheel_speed=w_max,
        max_effort=effort, footprint_radius=float(footprint), axle_height=axle, mass=masses,
        massless_links=tuple(massless), overrides=tuple(overrides), wheel_radius_left_m=r_left,
        wheel_radius_right_m=r_right, effective_track_m=b_eff, track_joints_m=b_joints, contact_z_m=contact_z,
        ground_links=tuple(ground), link_clearance_m=tuple(clearances), substitutions=tuple(subs),
        warnings=tuple(warnings))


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

