"""Physics settings of the PyBullet world (a frozen, validated dataclass).

Defaults are ``docs/physics.md``'s settings, measured for the e-puck. Units are SI
unless the field name says otherwise (``*_deg``: degrees, ``*_periods``: control periods,
``*_factor``: a multiple of something named in its docstring).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from .drive import SATURATION_MODES
from .errors import RobotError

#: bump when the same settings drive robots differently, so that cached calibrations and the
#: run files of an interrupted stress suite made before are not reused (2: the velocity motors
#: apply the torque they name with engine sub-steps, not 24 x it; docs/physics.md section 17.3)
PHYSICS_VERSION = 3  # 3: a link's <contact> friction and restitution from the file are honoured (issue 23)

#: Bullet's own default of ``solverResidualThreshold`` (the solver stops iterating below it)
BULLET_RESIDUAL_THRESHOLD = 1e-7

#: the contact parameters a URDF ``<contact>`` element may give, and getDynamicsInfo's index of each
CONTACT_KEYS = {"lateral_friction": 1, "restitution": 5, "rolling_friction": 6, "spinning_friction": 7}
#: PyBullet's values for a link whose file gives none
BULLET_CONTACT_DEFAULTS = {"lateral_friction": 0.5, "restitution": 0.0, "rolling_friction": 0.0,
                           "spinning_friction": 0.0}

# older spellings still read by from_dict (before the units were put into the names)
_RENAMED = {"tip_angle": "tip_angle_deg", "stuck_window": "stuck_window_periods",
            "blowup_speed": "blowup_speed_factor"}


@dataclass(frozen=True)
class PhysicsConfig:
    """Physics settings of the PyBullet world, and the thresholds of its monitors.

    Attributes:
        timestep: physics timestep, s (1/240 = 240 Hz); the control period must be a multiple.
        solver_iterations: constraint solver iterations per physics step. Default 30: the
            fewest that keep straight-line yaw drift under 0.5 deg/min on the e-puck, burger
            and thymio while 50 e-pucks still run faster than 3x real time (docs/physics.md,
            section 9; `pssim robots calibrate ROBOT --solver-iterations N` measures a robot).
            The kilobot needs 100 (drift 1.6 deg/min at 30).
        motor_force: wheel motor torque limit, N m (Bullet's "force" of a revolute joint);
            None = the robot's effort limit.
        solver_residual_threshold: Bullet's ``solverResidualThreshold``: the solver stops iterating
            once its residual is below this (Bullet's default 1e-7). 0 = always run every
            iteration: at 100 iterations that removed straight-line drift on every shipped robot
            (<= 0.03 deg/min over 16 headings) at about 20% more CPU than 100 alone; at 30 or 50
            iterations it changes nothing (docs/physics.md, section 9).
        wheel_friction: lateral friction coefficient of the wheels (Bullet multiplies it by
            the ground's 1.0). A wheel whose URDF ``<contact>`` gives a lateral friction keeps
            the file's value unless this setting overrides it (see ``contact_overrides``).
        caster_friction: lateral friction coefficient of casters and skids: every non-wheel
            link whose collision geometry (box, cylinder, sphere or mesh) reaches within
            ``robots.spec.GROUND_TOLERANCE_M`` of the wheels' contact plane (``RobotSpec.ground_links``).
            Default 0: a skid that drags steals traction and yaws the robot (a box skid at
            PyBullet's default 0.5 veered 68 degrees and 2.0 m in 30 s at 0.1 m/s, docs/physics.md
            section 2); spinning and rolling friction of those links are 0 as well. A caster whose URDF ``<contact>`` gives its
            friction keeps the file's values unless this setting overrides them.
        contact_overrides: which of ``wheel_friction`` / ``caster_friction`` override the file's
            ``<contact>`` values. A setting whose value differs from its default always does; one
            at its default does only when named here (e.g. ``("caster_friction",)`` to force
            0 on a caster the file gives friction 1). Restitution and the friction of other
            links always come from the file (else PyBullet's defaults). The world reports which
            won, per link (``PyBulletWorld.contacts``).
        saturation: "curvature" (scale both wheels, keep the path's curvature) or "clip"
            (clip each wheel); see :mod:`robots.drive`.
        collision_filter: kept so that older configs load; it no longer filters anything. Wheels
            used to touch only the ground, so robots overlapped at protruding wheels without a
            contact (issue 8); now every link collides with the ground and with other robots, and
            only a robot's links among themselves are skipped (PyBullet's default without
            self-collision), whatever this says.
        engine_substeps: run the physics steps of a period as one stepSimulation with
            numSubSteps (-7% time) instead of one call per step.
        count_contacts: count robot-robot contacts every period (the contact monitor).
        tip_angle_deg: a robot whose body z axis is more than this from vertical is tipped.
        stuck_window_periods: control periods over which stuck robots are judged.
        stuck_fraction: a robot that moved less than this fraction of v * T * window is stuck.
        blowup_distance: m from the origin beyond which the physics has blown up.
        blowup_speed_factor: a robot faster than this many times its top speed has blown up.
        contact_distance: m; contact points with a distance up to this count as touching
            (resting contacts settle at +0.0 to a few micrometres, not strictly below 0).
    """

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 30
    solver_residual_threshold: float = BULLET_RESIDUAL_THRESHOLD
    motor_force: float | None = None
    wheel_friction: float = 1.0
    caster_friction: float = 0.0
    contact_overrides: tuple = ()
    saturation: str = "curvature"
    collision_filter: bool = True
    engine_substeps: bool = True
    count_contacts: bool = True
    tip_angle_deg: float = 30.0
    stuck_window_periods: int = 20
    stuck_fraction: float = 0.1
    blowup_distance: float = 1.0e4
    blowup_speed_factor: float = 50.0
    contact_distance: float = 1.0e-4

    def __post_init__(self) -> None:
        if isinstance(self.contact_overrides, (list, str)):
            object.__setattr__(self, "contact_overrides", tuple(
                [self.contact_overrides] if isinstance(self.contact_overrides, str) else self.contact_overrides))
        for f in fields(self):
            _check_type(f.name, getattr(self, f.name), f.default)
        bad = [k for k in self.contact_overrides if k not in _FRICTION_SETTINGS]
        if bad:
            raise RobotError(f"physics.contact_overrides: unknown setting {bad[0]!r}; known: "
                             f"{', '.join(_FRICTION_SETTINGS)}")
        checks = (
            (0 < self.timestep <= 0.1, f"timestep must be in (0, 0.1] s, got {self.timestep!r}"),
            (1 <= self.solver_iterations <= 1000,
             f"solver_iterations must be in [1, 1000], got {self.solver_iterations!r}"),
            (0 <= self.solver_residual_threshold < 1,
             f"solver_residual_threshold must be in [0, 1), got {self.solver_residual_threshold!r}"),
            (self.motor_force is None or (math.isfinite(self.motor_force) and self.motor_force > 0),
             f"motor_force must be > 0 N m, got {self.motor_force!r}"),
            (self.wheel_friction >= 0 and self.caster_friction >= 0, "frictions must be >= 0"),
            (self.saturation in SATURATION_MODES,
             f"saturation must be one of {SATURATION_MODES}, got {self.saturation!r}"),
            (0 < self.tip_angle_deg < 90, f"tip_angle_deg must be in (0, 90), got {self.tip_angle_deg!r}"),
            (self.stuck_window_periods >= 1, f"stuck_window_periods must be >= 1, got {self.stuck_window_periods!r}"),
            (0 <= self.stuck_fraction < 1, f"stuck_fraction must be in [0, 1), got {self.stuck_fraction!r}"),
            (self.blowup_distance > 0, f"blowup_distance must be > 0 m, got {self.blowup_distance!r}"),
            (self.blowup_speed_factor > 1, f"blowup_speed_factor must be > 1, got {self.blowup_speed_factor!r}"),
            (0 <= self.contact_distance < 0.01, f"contact_distance must be in [0, 0.01) m, got {self.contact_distance!r}"),
        )
        for ok, msg in checks:
            if not ok:
                raise RobotError(f"physics.{msg}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PhysicsConfig:
        """Build from a dict (older key spellings are read); unknown keys are errors."""
        if not isinstance(data, dict):
            raise RobotError(f"physics: expected a table of settings, got {type(data).__name__}")
        data = {_RENAMED.get(k, k): v for k, v in data.items()}
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise RobotError(f"physics: unknown key(s) {sorted(unknown)}; known: {sorted(names)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``from_dict(to_dict())`` gives the same config)."""
        d = asdict(self)
        d["contact_overrides"] = list(self.contact_overrides)
        return d

    def overrides_file(self, setting: str) -> bool:
        """Whether ``wheel_friction`` / ``caster_friction`` wins over a file's ``<contact>`` value."""
        default = next(f.default for f in fields(self) if f.name == setting)
        return setting in self.contact_overrides or getattr(self, setting) != default


_FRICTION_SETTINGS = ("wheel_friction", "caster_friction")


def file_contacts(path: str | Path) -> dict[str, dict[str, float]]:
    """The ``<contact>`` parameters each link of a URDF gives (lateral_friction, rolling_friction,
    spinning_friction, restitution: the ones PyBullet reads at load), by link name; links
    without ``<contact>`` are left out. Unreadable values are skipped (PyBullet reads them as 0)."""
    from .urdf_io import read_urdf  # lxml only when asked

    tree, _ = read_urdf(Path(path))
    out: dict[str, dict[str, float]] = {}
    for link in tree.getroot().findall("link"):
        c = link.find("contact")
        if c is None:
            continue
        vals = {}
        for key in CONTACT_KEYS:
            el = c.find(key)
            if el is None:
                continue
            try:
                val = float(el.get("value", ""))
            except ValueError:
                continue
            if math.isfinite(val):
                vals[key] = val
        if vals:
            out[link.get("name")] = vals
    return out


def contact_plan(role: str, from_file: dict[str, float], physics: PhysicsConfig) -> dict[str, tuple[float, str]]:
    """What the world sets on one link: {parameter: (value, source)} for the four contact
    parameters, source one of "file", "setting" (a pssim setting that overrides the file),
    "pssim default" (the setting at its default, the file silent), "PyBullet default".

    ``role``: "wheel", "caster" (a caster or skid: ``RobotSpec.ground_links``) or "body"."""
    out: dict[str, tuple[float, str]] = {}
    mine: dict[str, tuple[str, float]] = {}  # parameter -> (setting name, value) pssim would set
    if role == "wheel":
        mine = {"lateral_friction": ("wheel_friction", physics.wheel_friction)}
    elif role == "caster":
        mine = {k: ("caster_friction", physics.caster_friction if k == "lateral_friction" else 0.0)
                for k in ("lateral_friction", "rolling_friction", "spinning_friction")}
    for key in CONTACT_KEYS:
        if key in mine:
            setting, val = mine[key]
            if key in from_file and not physics.overrides_file(setting):
                out[key] = (from_file[key], "file")
            else:
                out[key] = (val, "setting" if physics.overrides_file(setting) and key in from_file else
                            ("setting" if physics.overrides_file(setting) else "pssim default"))
        elif key in from_file:
            out[key] = (from_file[key], "file")
        else:
            out[key] = (BULLET_CONTACT_DEFAULTS[key], "PyBullet default")
    return out


def _check_type(name: str, value: Any, default: Any) -> None:
    """A field's value must have its default's type (int where an int is due; a float may be an int)."""
    if isinstance(default, tuple):
        ok = isinstance(value, tuple) and all(isinstance(x, str) for x in value)
        want = "a list of setting names"
    elif isinstance(default, bool):
        ok = isinstance(value, bool)
        want = "true or false"
    elif isinstance(default, int):
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        want = "an integer"
    elif isinstance(default, str):
        ok = isinstance(value, str)
        want = "a string"
    else:  # float, or None allowed (motor_force)
        ok = (value is None and default is None) or (isinstance(value, numbers.Real) and not isinstance(value, bool)
                                                    and not math.isnan(value))
        want = "a number"
    if not ok:
        raise RobotError(f"physics.{name} must be {want}, got {value!r}")
