"""The steps of reading a differential drive from a URDF, for :func:`robots.spec.inspect_urdf`.

:class:`UrdfReader` holds one parsed file (its root frame, joints, the overrides used so far and
the warnings) and reads, in order: the wheel joints (named, or found: continuous joints on a
lateral axis, two or four), their common axis and sides, each wheel's round shape, each side's
radius, the track between the contact points, the joint limits, the masses and the non-wheel
links near the ground (casters and skids). Each step raises :class:`~robots.errors.RobotError`
with one line naming the file when the file is not a usable differential drive; suspect but
legal things are warnings (:meth:`UrdfReader.warn`, also logged).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from .errors import RobotError
from .urdf_geometry import LATERAL_COS, WheelShape, lowest_z, usable_limit, wheel_shape

__all__ = ["UrdfReader"]


class UrdfReader:
    """One URDF being read as a differential drive.

    Args:
        path: the file (reported by name in every message).
        urdf: the parsed file (:func:`robots.urdf_io.load_urdf`).
        log: the logger the warnings and notes go to (``robots.spec``'s).

    Attributes:
        src: the file's name; root: the root link; joints: {name: joint}.
        overrides: the ``inspect_urdf`` keywords used instead of the file, in the order used.
        warnings: one line per legal but suspect thing.
    """

    def __init__(self, path: Path, urdf, log: logging.Logger):
        self.path, self.urdf, self.log = path, urdf, log
        self.src = path.name
        self.root = urdf.base_link
        self.joints = {j.name: j for j in urdf.robot.joints}
        self.overrides: list[str] = []
        self.warnings: list[str] = []

    def warn(self, msg: str) -> None:
        self.warnings.append(msg)
        self.log.warning("%s: %s", self.src, msg)

    def axis_in_root(self, j) -> np.ndarray:
        """A joint's axis in the root frame (unit length)."""
        T = self.urdf.get_transform(j.child, self.root)
        a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        a = T[:3, :3] @ a
        return a / (np.linalg.norm(a) or 1.0)

    def origin_in_root(self, j) -> np.ndarray:
        return self.urdf.get_transform(j.child, self.root)[:3, 3]

    # -- wheel joints -------------------------------------------------------------------------
    def wheel_joints(self, left_joint: str | None, right_joint: str | None) -> tuple[list, list]:
        """(left joints, right joints): the named ones, or the lateral continuous joints (two,
        or four for skid steer), sorted by name on each side."""
        src, joints = self.src, self.joints
        if (left_joint is None) != (right_joint is None):
            raise RobotError(f"{src}: give both left_joint and right_joint, or neither")
        if left_joint is not None:
            for jn in (left_joint, right_joint):
                if jn not in joints:
                    raise RobotError(f"{src}: no joint named {jn!r}; joints: {', '.join(joints) or 'none'}")
                if joints[jn].type not in ("continuous", "revolute"):
                    raise RobotError(f"{src}: joint {jn!r} is {joints[jn].type}, not a wheel (continuous) joint")
            self.overrides += ["left_joint", "right_joint"]
            return [joints[left_joint]], [joints[right_joint]]
        cont = [j for j in self.urdf.robot.joints if j.type == "continuous"]
        if not cont:
            raise RobotError(f"{src}: no continuous (wheel) joints: not a differential-drive robot")
        lateral = [j for j in cont if abs(self.axis_in_root(j)[1]) >= LATERAL_COS]
        if len(lateral) == 0:
            raise RobotError(f"{src}: {len(cont)} continuous joint(s) but none turns about a lateral (y) axis: "
                             "not a differential-drive robot")
        if len(lateral) == 1:
            raise RobotError(f"{src}: only one wheel joint ({lateral[0].name!r}): a differential drive needs two")
        ys = {j.name: self.origin_in_root(j)[1] for j in lateral}
        left = sorted([j for j in lateral if ys[j.name] > 1e-6], key=lambda j: j.name)
        right = sorted([j for j in lateral if ys[j.name] < -1e-6], key=lambda j: j.name)
        centre = [j for j in lateral if abs(ys[j.name]) <= 1e-6]
        if len(lateral) == 2 and len(left) == 1 and len(right) == 1:
            pass
        elif len(lateral) == 4 and len(left) == 2 and len(right) == 2:
            self.log.info("%s: four wheel joints, driven as a skid-steer robot (two per side)", src)
        else:
            raise RobotError(
                f"{src}: {len(lateral)} lateral wheel joints ({len(left)} left, {len(right)} right, "
                f"{len(centre)} on the centre line): cannot tell the two driven wheels apart; name them with "
                "left_joint/right_joint (--left-joint/--right-joint)")
        return left, right

    def common_axis(self, left: list, right: list) -> float:
        """Check that the wheels turn about lateral axes and (two wheels) lie side by side on a
        common axis; returns the height offset between two wheels' joints (0 when common), which
        :meth:`check_radii` allows only when both wheels still touch the ground."""
        src = self.src
        for j in left + right:
            if abs(self.axis_in_root(j)[1]) < LATERAL_COS:
                raise RobotError(f"{src}: wheel joint {j.name!r} does not turn about a lateral axis")
        if len(left) != 1:
            return 0.0
        d = self.origin_in_root(left[0]) - self.origin_in_root(right[0])
        if abs(d[1]) < 1e-6:
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not side by side")
        tol = 0.05 * abs(d[1]) + 1e-4
        if abs(d[0]) > tol:  # one wheel ahead of the other: no common axis at all
            raise RobotError(f"{src}: wheel joints {left[0].name!r} and {right[0].name!r} are not on a common axis "
                             f"(offset {math.hypot(d[0], d[2]) * 1000:.1f} mm)")
        return float(d[2]) if abs(d[2]) > tol else 0.0

    def sides(self, left: list, right: list) -> tuple[list, list, tuple[int, ...], tuple[int, ...]]:
        """(left, right, left signs, right signs): the sides follow the joints' positions (left =
        +y); a sign is +1 when the joint's axis points along +y."""
        if self.origin_in_root(left[0])[1] < self.origin_in_root(right[0])[1]:
            left, right = right, left  # user named them the other way round: sides follow position
            self.log.warning("%s: left/right wheel joints swapped to match their positions (left = +y)", self.src)
        signs_l = tuple(1 if self.axis_in_root(j)[1] > 0 else -1 for j in left)
        signs_r = tuple(1 if self.axis_in_root(j)[1] > 0 else -1 for j in right)
        return left, right, signs_l, signs_r

    # -- wheel shapes and radii ---------------------------------------------------------------
    def wheel_shapes(self, wheels: list, need_radius: bool) -> dict[str, WheelShape | None]:
        """{joint name: the round shape its wheel rolls on (None: meshes only)}; warns of an
        eccentric wheel."""
        shapes: dict[str, WheelShape | None] = {}
        for j in wheels:
            T_link = self.urdf.get_transform(j.child, self.root)
            shape = wheel_shape(self.src, self.urdf.link_map[j.child], T_link, self.axis_in_root(j), j.name,
                                need_radius)
            shapes[j.name] = shape
            if shape is not None:
                o, a = self.origin_in_root(j), self.axis_in_root(j)
                rel = shape.centre - o
                off = float(np.linalg.norm(rel - (rel @ a) * a))
                if off > 0.01 * shape.radius + 1e-5:
                    self.warn(f"the {shape.kind} of wheel {j.name!r} is centred {off * 1000:.1f} mm off its joint "
                              "axis (an eccentric wheel)")
        return shapes

    def side_radius(self, side: list, shapes: dict, override, label: str, wheel_radius) -> float:
        """One side's wheel radius: its override, else ``wheel_radius``, else the mean of its
        wheels' shapes (warning when they differ)."""
        if override is not None:
            self.overrides.append(label)
            return float(override)
        if wheel_radius is not None:
            return float(wheel_radius)
        missing = [j.name for j in side if shapes[j.name] is None]
        if missing:
            raise RobotError(f"{self.src}: wheel link of {missing[0]!r} has no cylinder or sphere geometry (mesh "
                             "wheels?); give the wheel radius (--wheel-radius METRES)")
        vals = [shapes[j.name].radius for j in side]
        if max(vals) - min(vals) > 1e-6 * max(vals):
            self.warn(f"the wheels {', '.join(j.name for j in side)} of one side have different radii "
                      f"({', '.join(f'{v * 1000:.2f}' for v in vals)} mm): they scrub against each other")
        return float(np.mean(vals))

    def check_radii(self, left: list, right: list, shapes: dict, r_left: float, r_right: float,
                    z_offset: float) -> None:
        """Warn when the sides' radii differ; refuse a height offset between two wheels' joints
        unless both wheels still touch the ground (unequal wheels on parallel axles)."""
        if abs(r_left - r_right) > 1e-6 * max(r_left, r_right):
            self.warn(f"left and right wheel radii differ: {r_left * 1000:.2f} mm and {r_right * 1000:.2f} mm "
                      f"({(r_right - r_left) / min(r_left, r_right) * 100:+.2f}%); each side's speed is converted "
                      "with its own radius")
        if not z_offset:
            return
        ground = [float((shapes[j.name].centre[2] if shapes[j.name] is not None else self.origin_in_root(j)[2]) - rad)
                  for j, rad in ((left[0], r_left), (right[0], r_right))]
        if abs(ground[0] - ground[1]) > 1e-3:
            raise RobotError(f"{self.src}: wheel joints {left[0].name!r} and {right[0].name!r} are not on a common "
                             f"axis (height offset {abs(z_offset) * 1000:.1f} mm, and the wheels' lowest points "
                             f"differ by {abs(ground[0] - ground[1]) * 1000:.1f} mm: one wheel would not touch the "
                             "ground)")
        self.warn(f"wheel axles parallel but not common: height offset {abs(z_offset) * 1000:.1f} mm (radii "
                  f"{r_left * 1000:.2f} and {r_right * 1000:.2f} mm, both touch the ground); each side converted "
                  "with its own radius")

    # -- track, limits, masses, ground links --------------------------------------------------
    def contact(self, j, shapes: dict) -> np.ndarray:
        """The centre right above a wheel's ground contact point (its joint origin for a mesh wheel)."""
        s = shapes[j.name]
        return s.centre if s is not None else self.origin_in_root(j)

    def track(self, left: list, right: list, shapes: dict, track, effective_track) -> tuple[float, float, float]:
        """(between the joint origins, geometric track, effective track), metres: the geometric
        one between the contact points unless ``track`` overrides it."""
        b_joints = float(np.mean([self.origin_in_root(j)[1] for j in left])
                         - np.mean([self.origin_in_root(j)[1] for j in right]))
        if track is not None:
            b = float(track)
            self.overrides.append("track")
        else:
            b = float(np.mean([self.contact(j, shapes)[1] for j in left])
                      - np.mean([self.contact(j, shapes)[1] for j in right]))
            if b <= 0:
                raise RobotError(f"{self.src}: the left wheels' contact points are not left of the right ones "
                                 f"(track {b * 1000:.1f} mm)")
        if effective_track is not None:
            self.overrides.append("effective_track")
            return b_joints, b, float(effective_track)
        return b_joints, b, b

    def limits(self, wheels: list, max_wheel_speed, max_effort) -> tuple[float, float]:
        """(wheel speed limit rad/s, motor effort N m): the overrides, else the smallest of the
        wheel joints' ``<limit>``; refused when a joint has none usable."""
        def limit_of(attr: str, override, label: str) -> float | None:
            if override is not None:
                self.overrides.append(label)
                return float(override)
            vals = []
            for j in wheels:
                if not usable_limit(j, attr):
                    return None
                vals.append(float(getattr(j.limit, attr)))
            return min(vals)

        w_max = limit_of("velocity", max_wheel_speed, "max_wheel_speed")
        effort = limit_of("effort", max_effort, "max_effort")
        lacking = [(what, flag) for val, what, flag in ((w_max, "velocity", "--max-wheel-speed RAD_PER_S"),
                                                        (effort, "effort", "--max-effort NEWTON_METRES"))
                   if val is None]
        if lacking:
            joint_name = next((j.name for j in wheels if any(not usable_limit(j, w) for w, _ in lacking)),
                              wheels[0].name)
            raise RobotError(f"{self.src}: wheel joint {joint_name!r} has no positive "
                             f"{' or '.join(w for w, _ in lacking)} limit; give {' '.join(f for _, f in lacking)}")
        return w_max, effort

    def masses(self) -> tuple[float, list[str]]:
        """(sum of the links' inertial masses, kg; the links without one)."""
        total, massless = 0.0, []
        for link in self.urdf.robot.links:
            if link.inertial is None or link.inertial.mass is None:
                massless.append(link.name)
            else:
                total += float(link.inertial.mass)
        return total, massless

    def check_masses(self) -> None:
        """Refuse a body PyBullet would make static: every link of zero mass (or none given), or a
        root link whose ``<inertial>`` says mass 0 (PyBullet fixes a massless base in place). A
        massless root frame without geometry and with one fixed child is looked through, as
        :mod:`robots.prepare` removes it."""
        links = self.urdf.robot.links
        def mass(link) -> float | None:
            return None if link.inertial is None or link.inertial.mass is None else float(link.inertial.mass)
        if all(not mass(link) for link in links):
            names = [link.name for link in links]
            shown = ", ".join(repr(n) for n in names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
            raise RobotError(f"{self.src}: every link has zero or no mass ({shown}): a robot that weighs nothing "
                             "cannot be simulated (PyBullet makes a massless body static); give the links "
                             "<inertial><mass value=...> in kg")
        base = self.urdf.link_map[self.root]
        kids = [j for j in self.urdf.robot.joints if j.parent == base.name]
        if (base.inertial is None and not base.visuals and not base.collisions and len(kids) == 1
                and kids[0].type == "fixed"):
            base = self.urdf.link_map[kids[0].child]  # a bare root frame: removed for PyBullet
        if mass(base) == 0.0:
            raise RobotError(f"{self.src}: the base link {base.name!r} has mass 0: PyBullet would fix it in place "
                             "(a static body that cannot drive); give it <inertial><mass value=...> in kg")

    def ground_links(self, wheel_links: set[str], contact_z: float,
                     tolerance: float) -> tuple[list[tuple[str, float]], list[str]]:
        """(every non-wheel link's clearance above the contact plane, the links within
        ``tolerance`` of it: casters and skids, whatever their shape)."""
        urdf_dir, cache = self.path.resolve().parent, {}
        clearances, ground = [], []
        for link in self.urdf.robot.links:
            if link.name in wheel_links or not link.collisions:
                continue
            try:
                T_link = self.urdf.get_transform(link.name, self.root)
            except Exception:  # noqa: BLE001 - a link outside the tree
                continue
            lows = [lowest_z(el, T_link, urdf_dir, cache) for el in link.collisions]
            lows = [z for z in lows if z is not None]
            if not lows:
                continue
            clear = float(min(lows) - contact_z)
            clearances.append((link.name, clear))
            if clear <= tolerance:
                ground.append(link.name)
        return clearances, ground
