"""The PyBullet world: N differential-drive robots under physics behind the ``World`` interface.

One control step (period T = ``scenario.dt``): the policy's heading change per robot is turned
into wheel speeds (:mod:`robots.drive`, saturated at the robot's wheel limit), sent as velocity
motor commands limited to the motor effort, and the physics runs T / timestep steps
(240 Hz by default). Percepts come from the simulated poses and velocities: position = the
root link's origin in the plane, heading = the root's forward (x) axis projected on the plane,
speed = the base velocity along that heading.

Settings follow ``shared/spec/physics.md`` (measured for the e-puck): DIRECT mode, the client id
on every call, URDF_USE_INERTIA_FROM_FILE | URDF_USE_IMPLICIT_CYLINDER, wheels with lateral
friction 1.0, casters (non-wheel links with a sphere collision) with friction 0, a collision
filter so that wheels and casters touch only the ground and bodies touch bodies and the ground.

Each control period the world also counts robot-robot contacts (one whole-world
``getContactPoints``, robot pairs with contact distance <= ``contact_distance`` (0.1 mm), sampled at the end of the
period: a pair touching now but not in the previous period is one contact onset), detects
tipped robots (body z axis more than ``tip_angle`` from vertical) and stuck robots (moved
less than ``stuck_fraction`` of the commanded distance over ``stuck_window`` periods), and
stops with :class:`~robots.errors.SimulationError` when the state is not finite or a body is
thrown far away (a physics blow-up). Counters are in :attr:`PyBulletWorld.stats`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ._pb import pb

from pssim.config import ScenarioConfig
from pssim.world import Observation, World, as_seed_sequence, initial_state, target_at

from .drive import SATURATION_MODES, _wheel_speeds_into, wheel_speeds
from .errors import RobotError, SimulationError
from .prepare import PreparedURDF, prepare_urdf
from .spec import RobotSpec, inspect_urdf, resolve_robot, shipped_robots
from .urdf_io import load_urdf

log = logging.getLogger(__name__)

_GROUND, _BODY, _WHEEL = 1, 2, 4


@dataclass(frozen=True)
class PhysicsConfig:
    """Physics settings of the PyBullet world (defaults: physics.md's e-puck settings).

    Attributes:
        timestep: physics timestep, s (1/240 = 240 Hz); the control period must be a multiple.
        solver_iterations: constraint solver iterations per physics step (10-50 are faithful).
        motor_force: wheel motor torque limit, N m; None = the robot's effort limit.
        wheel_friction: lateral friction of the wheels (Bullet multiplies by the ground's 1.0).
        caster_friction: friction of casters (0: they must not steal traction).
        saturation: "curvature" (scale both wheels, keep the path's curvature) or "clip"
            (clip each wheel); see :mod:`robots.drive`.
        collision_filter: wheels and casters touch only the ground (-19% time, physics.md).
        engine_substeps: run the physics steps of a period as one stepSimulation with
            numSubSteps (-7% time) instead of one call per step.
        count_contacts: count robot-robot contacts every period.
        tip_angle: degrees from vertical beyond which a robot counts as tipped over.
        stuck_window: control periods over which stuck robots are judged.
        stuck_fraction: a robot that moved less than this fraction of v * T * window is stuck.
        blowup_distance: metres from the origin beyond which the physics has blown up.
        blowup_speed: a robot faster than this many times its top speed has blown up.
        contact_distance: contact points with a distance (m) up to this count as touching
            (resting contacts settle at +0.0 to a few micrometres, not strictly below 0).
    """

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 10
    motor_force: float | None = None
    wheel_friction: float = 1.0
    caster_friction: float = 0.0
    saturation: str = "curvature"
    collision_filter: bool = True
    engine_substeps: bool = True
    count_contacts: bool = True
    tip_angle: float = 30.0
    stuck_window: int = 20
    stuck_fraction: float = 0.1
    blowup_distance: float = 1.0e4
    blowup_speed: float = 50.0
    contact_distance: float = 1.0e-4

    def __post_init__(self) -> None:
        def check(ok: bool, msg: str) -> None:
            if not ok:
                raise RobotError(f"physics.{msg}")
        check(0 < self.timestep <= 0.1, f"timestep must be in (0, 0.1] s, got {self.timestep!r}")
        check(isinstance(self.solver_iterations, int) and 1 <= self.solver_iterations <= 1000,
              f"solver_iterations must be an integer in [1, 1000], got {self.solver_iterations!r}")
        check(self.motor_force is None or (math.isfinite(self.motor_force) and self.motor_force > 0),
              f"motor_force must be > 0 N m, got {self.motor_force!r}")
        check(self.wheel_friction >= 0 and self.caster_friction >= 0, "frictions must be >= 0")
        check(self.saturation in SATURATION_MODES, f"saturation must be one of {SATURATION_MODES}, got {self.saturation!r}")
        check(0 < self.tip_angle < 90, f"tip_angle must be in (0, 90) degrees, got {self.tip_angle!r}")
        check(isinstance(self.stuck_window, int) and self.stuck_window >= 1, "stuck_window must be an integer >= 1")
        check(0 <= self.stuck_fraction < 1, "stuck_fraction must be in [0, 1)")
        check(self.blowup_distance > 0 and self.blowup_speed > 1, "blowup_distance must be > 0, blowup_speed > 1")
        check(0 <= self.contact_distance < 0.01, "contact_distance must be in [0, 0.01) m")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "PhysicsConfig":
        """Build from a dict; unknown keys are errors."""
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise RobotError(f"physics: unknown key(s) {sorted(unknown)}; known: {sorted(names)}")
        return cls(**data)


@dataclass
class PhysicsStats:
    """Counters of one run (reset by :meth:`PyBulletWorld.reset`).

    Turn sums are over commands with a non-zero turn, signed along the command (so a turn
    the wrong way counts negative): achieved / commanded is the share of the commanded
    heading change the robots really made.
    """

    periods: int = 0
    commands: int = 0
    saturated: int = 0
    turn_commands: int = 0
    commanded_turn: float = 0.0          # sum |commanded|, rad
    planned_turn: float = 0.0            # sum of the saturated (kinematic) turns along the command
    achieved_turn: float = 0.0           # sum of the simulated turns along the command
    feasible_commanded_turn: float = 0.0  # the same three over commands within the wheel limit
    feasible_achieved_turn: float = 0.0
    contact_onsets: int = 0
    contact_pair_periods: int = 0
    tipped: set = field(default_factory=set)
    stuck: set = field(default_factory=set)
    stuck_robot_periods: int = 0

    def summary(self, n: int, T: float) -> dict[str, Any]:
        minutes = self.periods * T / 60.0
        def ratio(a, b):
            return float(a / b) if b > 0 else None
        return {
            "periods": self.periods,
            "saturated_fraction": ratio(self.saturated, self.commands),
            "turn_achieved_over_commanded": ratio(self.achieved_turn, self.commanded_turn),
            "turn_planned_over_commanded": ratio(self.planned_turn, self.commanded_turn),
            "turn_achieved_over_planned": ratio(self.achieved_turn, self.planned_turn),
            "feasible_turn_achieved_over_commanded": ratio(self.feasible_achieved_turn, self.feasible_commanded_turn),
            "contact_onsets": self.contact_onsets,
            # each contact involves two robots
            "contacts_per_robot_minute": ratio(2 * self.contact_onsets, n * minutes),
            "contact_pair_periods": self.contact_pair_periods,
            "tipped_robots": len(self.tipped),
            "stuck_robots": len(self.stuck),
            "stuck_robot_periods": self.stuck_robot_periods,
        }


def _quat_to_axes(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body x axes and z axes (N, 3) of quaternions (N, 4) in PyBullet's (x, y, z, w) order."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xa = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    za = np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    return xa, za


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate one vector v (3,) by quaternions q (N, 4)."""
    u = q[:, :3]
    w = q[:, 3:4]
    t = 2.0 * np.cross(u, v[None, :])
    return v[None, :] + w * t + np.cross(u, t)


# -- fused per-period kernels -----------------------------------------------------------------
# The per-period numpy work on (N,) arrays costs more in call overhead than in arithmetic, so
# it runs in a few numba kernels. They use the numpy code's formulas operation by operation
# (no fastmath, no reassociation), so every float is bit-identical to the numpy version;
# np.arctan2 stays in numpy (its SIMD atan2 may differ from libm's in the last bit), and sums
# follow numpy's pairwise summation exactly (:func:`_np_sum`).

@njit(cache=True)
def _pairwise_block(a, lo, n):
    """numpy's ``pairwise_sum`` (loops_utils.h.src) of a[lo:lo + n] for n <= 128 (PW_BLOCKSIZE):
    sequential below 8 elements, else 8 accumulators combined as a tree, then the rest."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    end = n - n % 8
    while i < end:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise(a, n):
    """numpy's ``pairwise_sum`` of a[:n]: above 128 elements split in two halves (the first a
    multiple of 8 long) and add their sums; the recursion runs on an explicit stack (numba
    cannot cache recursive functions)."""
    if n <= 128:
        return _pairwise_block(a, 0, n)
    los = np.empty(200, dtype=np.int64)
    ns = np.empty(200, dtype=np.int64)
    phase = np.empty(200, dtype=np.int64)
    vals = np.empty(100)
    sp = 1
    los[0], ns[0], phase[0] = 0, n, 0
    vp = 0
    while sp > 0:
        sp -= 1
        lo, m, ph = los[sp], ns[sp], phase[sp]
        if m <= 128:
            vals[vp] = _pairwise_block(a, lo, m)
            vp += 1
        elif ph == 0:
            m2 = m // 2
            m2 -= m2 % 8
            los[sp], ns[sp], phase[sp] = lo, m, 1  # add the two halves after both are done
            los[sp + 1], ns[sp + 1], phase[sp + 1] = lo + m2, m - m2, 0
            los[sp + 2], ns[sp + 2], phase[sp + 2] = lo, m2, 0  # first half first
            sp += 3
        else:
            vals[vp - 2] = vals[vp - 2] + vals[vp - 1]
            vp -= 1
    return vals[0]


@njit(cache=True)
def _np_sum(a, n):
    """``float(a[:n].sum())`` of a contiguous float64 array, bit for bit (identity 0.0 + pairwise)."""
    return 0.0 + _pairwise(a, n)


@njit(cache=True)
def _read_kernel(st, lp0, lp2, shift, lim_d, lim_v2, h0, pos, head, speeds, up, cross, dot):
    """Poses from the (N, 10) state rows [com 3, quaternion 4, linear velocity 3] of
    :meth:`PyBulletWorld._read` (identity local inertial rotation, no y offset), plus the
    cross and dot products of the previous headings h0 with the new ones (for the turn
    accounting). Returns False, with the outputs incomplete, when any value is not finite or
    beyond 1e300, a body is beyond ``lim_d`` or faster than sqrt(lim_v2): the caller then
    reruns the numpy code, which raises the blow-up error."""
    n = st.shape[0]
    for i in range(n):
        for j in range(10):
            if not abs(st[i, j]) <= 1e300:
                return False
        if abs(st[i, 0]) > lim_d or abs(st[i, 1]) > lim_d or abs(st[i, 2]) > lim_d:
            return False
        vx, vy, vz = st[i, 7], st[i, 8], st[i, 9]
        if vx * vx + vy * vy + vz * vz > lim_v2:
            return False
    for i in range(n):
        x, y, z, w = st[i, 3], st[i, 4], st[i, 5], st[i, 6]
        xa0 = 1 - 2 * (y * y + z * z)
        xa1 = 2 * (x * y + w * z)
        if shift:
            za0 = 2 * (x * z + w * y)
            za1 = 2 * (y * z - w * x)
            pos[i, 0] = st[i, 0] - xa0 * lp0 - za0 * lp2
            pos[i, 1] = st[i, 1] - xa1 * lp0 - za1 * lp2
        else:
            pos[i, 0] = st[i, 0]
            pos[i, 1] = st[i, 1]
        up[i] = 1 - 2 * (x * x + y * y)
        norm = math.sqrt(xa0 * xa0 + xa1 * xa1)
        if norm < 1e-12:
            norm = 1.0
        hx = xa0 / norm
        hy = xa1 / norm
        head[i, 0] = hx
        head[i, 1] = hy
        speeds[i] = st[i, 7] * hx + st[i, 8] * hy
        # achieved turn inputs: h0 x h1 and np.einsum("ij,ij->i", h0, h1) (= 0.0 + h0.h1)
        cross[i] = h0[i, 0] * hy - h0[i, 1] * hx
        dot[i] = (0.0 + h0[i, 0] * hx) + h0[i, 1] * hy
    return True


@njit(cache=True)
def _turn_kernel(cmd, planned, saturated, achieved, sums, scratch):
    """The turn sums of :meth:`PyBulletWorld._account` into sums[0:5] (commanded, planned,
    achieved, feasible commanded, feasible achieved), each as numpy sums it; returns
    (saturated count, turning count)."""
    n = cmd.shape[0]
    a_cmd = scratch[0]
    p_s = scratch[1]
    a_s = scratch[2]
    f_cmd = scratch[3]
    f_a = scratch[4]
    nsat = 0
    nturn = 0
    nok = 0
    for i in range(n):
        c = cmd[i]
        sign = 1.0 if c > 0 else (-1.0 if c < 0 else (0.0 if c == 0 else c))  # np.sign
        turning = sign != 0
        sat = saturated[i]
        nsat += sat
        nturn += turning
        a_cmd[i] = abs(c)
        p_s[i] = planned[i] * sign
        a_s[i] = achieved[i] * sign
        if turning and not sat:
            f_cmd[nok] = abs(c)
            f_a[nok] = a_s[i]
            nok += 1
    sums[0] = _np_sum(a_cmd, n)
    sums[1] = _np_sum(p_s, n)
    sums[2] = _np_sum(a_s, n)
    sums[3] = _np_sum(f_cmd, nok)
    sums[4] = _np_sum(f_a, nok)
    return nsat, nturn


@njit(cache=True)
def _stuck_kernel(up, cos_tip, hist, slot, older, pos, check, thresh, stuck_idx):
    """Ring buffer write hist[slot] = pos, the stuck robots (moved less than thresh since
    hist[older], when check) into stuck_idx; returns (tipped count, stuck count)."""
    n = pos.shape[0]
    ntip = 0
    for i in range(n):
        ntip += up[i] < cos_tip
        hist[slot, i, 0] = pos[i, 0]
        hist[slot, i, 1] = pos[i, 1]
    nstuck = 0
    if check:
        for i in range(n):
            dx = pos[i, 0] - hist[older, i, 0]
            dy = pos[i, 1] - hist[older, i, 1]
            if math.sqrt(dx * dx + dy * dy) < thresh:
                stuck_idx[nstuck] = i
                nstuck += 1
    return ntip, nstuck


@njit(cache=True)
def _drive_kernel(v, turns, T, wheel_radius, track, max_wheel_speed, clip, signs, nl, sent, changed):
    """:func:`robots.drive.wheel_speeds` plus the per-joint motor targets (N, 2 nl):
    left wheel speeds times the left joints' signs, then the right ones. The targets are
    written into ``sent`` (the last targets sent, (N, 2 nl)); ``changed`` (N,) gets the
    robots whose targets are not bit for bit the previous ones (NaN counts as changed);
    returns their count."""
    n = turns.shape[0]
    wl = np.empty(n)
    wr = np.empty(n)
    planned = np.empty(n)
    saturated = np.empty(n, dtype=np.bool_)
    _wheel_speeds_into(v, turns, T, wheel_radius, track, max_wheel_speed, clip, wl, wr, saturated, planned)
    nch = 0
    for i in range(n):
        same = True
        for j in range(2 * nl):
            x = (wl[i] if j < nl else wr[i]) * signs[j]
            y = sent[i, j]
            if not (x == y and math.copysign(1.0, x) == math.copysign(1.0, y)):
                same = False
            sent[i, j] = x
        if not same:
            changed[nch] = i
            nch += 1
    return saturated, planned, nch


class PyBulletWorld(World):
    """Differential-drive robots in PyBullet (DIRECT mode), one client per world.

    Args:
        scenario: the task in metres and seconds (``dt`` = control period T, ``v`` in m/s).
        robot: a shipped robot's name, a path to any URDF, or a :class:`RobotSpec`.
        physics: :class:`PhysicsConfig`.
        robot_overrides: ``inspect_urdf`` overrides (wheel_radius, track, max_wheel_speed,
            max_effort, left_joint, right_joint).

    Attributes:
        client: the PyBullet client id (pass it as ``physicsClientId`` on every call).
        body_ids: the robots' body ids, in agent order (valid after :meth:`reset`).
        ground_id: the ground body id.
        spec: the :class:`RobotSpec` of the (prepared) URDF.
        prepared: the :class:`~robots.prepare.PreparedURDF` actually loaded (its ``changes``).
        stats: :class:`PhysicsStats` of the current run.
        substeps: physics steps per control period.

    Raises:
        RobotError: the robot cannot drive this scenario (speed above its limit, start
            spacing smaller than its footprint, a period that is not a multiple of the timestep).
    """

    def __init__(self, scenario: ScenarioConfig, robot: str | Path | RobotSpec = "epuck",
                 physics: PhysicsConfig | None = None, *, robot_overrides: dict[str, Any] | None = None):
        self.scenario = scenario
        self.physics = physics or PhysicsConfig()
        overrides = dict(robot_overrides or {})
        if isinstance(robot, RobotSpec):
            for key in robot.overrides:
                overrides.setdefault(key, robot.left_joints[0] if key == "left_joint" else
                                     robot.right_joints[0] if key == "right_joint" else getattr(robot, key))
            src, name = Path(robot.urdf), robot.name
        else:
            src = resolve_robot(robot)
            name = str(robot) if str(robot) in shipped_robots() else None
        self.prepared: PreparedURDF = prepare_urdf(src)
        self.client = -1
        try:
            self.spec: RobotSpec = inspect_urdf(self.prepared.path, name=name, **overrides)
            self._check_scenario()
            self.client = pb.connect(pb.DIRECT)
        except BaseException:
            self.prepared.cleanup()
            raise
        self.body_ids: list[int] = []
        self.ground_id = -1
        self.stats = PhysicsStats()
        self.t = 0
        self._n = scenario.N
        self._turn_cmd = np.zeros(self._n)
        self._planned = np.zeros(self._n)
        self._saturated = np.zeros(self._n, dtype=bool)
        self._prev_pairs: set = set()
        self._hist: np.ndarray | None = None
        self._obs: Observation | None = None

    # -- setup ------------------------------------------------------------------------------
    def _check_scenario(self) -> None:
        sc, sp, ph = self.scenario, self.spec, self.physics
        if sc.v > sp.max_speed:
            raise RobotError(f"robot {sp.name!r} cannot drive at v = {sc.v:g} m/s: its top speed is "
                             f"{sp.max_speed:.4g} m/s ({sp.max_wheel_speed:.4g} rad/s x {sp.wheel_radius:.4g} m)")
        n_sub = sc.dt / ph.timestep
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise RobotError(f"control period dt = {sc.dt:g} s is not a whole number of physics steps of "
                             f"{ph.timestep:.6g} s ({n_sub:.3f})")
        self.substeps = int(round(n_sub))
        if sc.min_separation < 2 * sp.footprint_radius:
            raise RobotError(f"scenario min_separation = {sc.min_separation:g} m is smaller than the robot's diameter "
                             f"{2 * sp.footprint_radius:.3g} m: robots would start inside each other")
        turn = math.degrees(sp.max_turn_per_period(sc.v, sc.dt))
        if turn < 1.0:
            log.warning("robot %s at v = %g m/s can turn only %.2f deg per %.3g s period", sp.name, sc.v, turn, sc.dt)

    def _classify_links(self, body: int) -> tuple[list[int], list[int], list[int], list[int]]:
        """(left wheel joint indices, right ones, caster link indices, other link indices)."""
        cid = self.client
        by_name = {}
        for i in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, i, physicsClientId=cid)
            by_name[info[1].decode()] = i
        left = [by_name[j] for j in self.spec.left_joints]
        right = [by_name[j] for j in self.spec.right_joints]
        wheels = set(left + right)
        urdf = load_urdf(self.prepared.path)
        caster_links = {l.name for l in urdf.robot.links
                        if l.collisions and all(c.geometry is not None and c.geometry.sphere is not None
                                                for c in l.collisions)}
        casters, others = [], [-1]
        for i in range(pb.getNumJoints(body, physicsClientId=cid)):
            if i in wheels:
                continue
            link_name = pb.getJointInfo(body, i, physicsClientId=cid)[12].decode()
            (casters if link_name in caster_links else others).append(i)
        return left, right, casters, others

    def _build(self, pos: np.ndarray, heads: np.ndarray) -> None:
        cid, ph, sp = self.client, self.physics, self.spec
        pb.resetSimulation(physicsClientId=cid)
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        if ph.engine_substeps:
            pb.setPhysicsEngineParameter(fixedTimeStep=self.scenario.dt, numSubSteps=self.substeps,
                                         numSolverIterations=ph.solver_iterations, enableConeFriction=0,
                                         deterministicOverlappingPairs=1, physicsClientId=cid)
        else:
            pb.setPhysicsEngineParameter(fixedTimeStep=ph.timestep, numSubSteps=0,
                                         numSolverIterations=ph.solver_iterations, enableConeFriction=0,
                                         deterministicOverlappingPairs=1, physicsClientId=cid)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self.ground_id = pb.createMultiBody(0, plane, physicsClientId=cid)
        pb.changeDynamics(self.ground_id, -1, lateralFriction=1.0, physicsClientId=cid)
        if ph.collision_filter:
            pb.setCollisionFilterGroupMask(self.ground_id, -1, _GROUND, _GROUND | _BODY | _WHEEL, physicsClientId=cid)
        z0 = sp.wheel_radius - sp.axle_height + 1e-4
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        self.body_ids = []
        for i in range(self._n):
            yaw = math.atan2(heads[i, 1], heads[i, 0])
            q = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
            try:
                b = pb.loadURDF(str(self.prepared.path), [pos[i, 0], pos[i, 1], z0], q, flags=flags,
                                physicsClientId=cid)
            except pb.error as exc:
                raise RobotError(f"PyBullet cannot load {self.spec.urdf}: {exc}") from None
            self.body_ids.append(b)
        self._left, self._right, casters, others = self._classify_links(self.body_ids[0])
        self._joints = self._left + self._right
        force = ph.motor_force if ph.motor_force is not None else sp.max_effort
        self._forces = [force] * len(self._joints)
        nl = len(self._left)
        self._signs = np.array(list(sp.left_signs) + list(sp.right_signs), dtype=float)
        self._nl = nl
        for b in self.body_ids:
            for j in self._joints:
                pb.changeDynamics(b, j, lateralFriction=ph.wheel_friction, physicsClientId=cid)
            for c in casters:
                pb.changeDynamics(b, c, lateralFriction=ph.caster_friction, spinningFriction=0.0,
                                  rollingFriction=0.0, physicsClientId=cid)
            if ph.collision_filter:
                for l in others:
                    pb.setCollisionFilterGroupMask(b, l, _BODY, _GROUND | _BODY, physicsClientId=cid)
                for l in self._joints + casters:
                    pb.setCollisionFilterGroupMask(b, l, _WHEEL, _GROUND, physicsClientId=cid)
        info = pb.getDynamicsInfo(self.body_ids[0], -1, physicsClientId=cid)
        self._local_pos = np.array(info[3], dtype=float)
        lq = np.array(info[4], dtype=float)
        self._local_orn_identity = bool(np.allclose(lq, [0, 0, 0, 1]) or np.allclose(lq, [0, 0, 0, -1]))
        self._local_orn_inv = np.array([-lq[0], -lq[1], -lq[2], lq[3]])
        self._body_index = {b: i for i, b in enumerate(self.body_ids)}
        lp = self._local_pos
        # the fused read kernel covers the usual frames (no local inertial rotation, no y offset)
        self._fast_read = self._local_orn_identity and not lp[1]
        self._lp0, self._lp2, self._shift = float(lp[0]), float(lp[2]), bool(np.any(lp))
        self._lim_d = float(ph.blowup_distance)
        self._lim_v2 = float((ph.blowup_speed * self.spec.max_speed) ** 2)
        self._sums = np.zeros(5)
        self._scratch = np.zeros((5, self._n))
        self._stuck_idx = np.zeros(self._n, dtype=np.int64)
        self._cross_dot = None
        # the wheel targets last sent (NaN: none yet, so that every robot gets its first command)
        self._sent = np.full((self._n, 2 * nl), np.nan)
        self._changed = np.zeros(self._n, dtype=np.int64)

    # -- World interface --------------------------------------------------------------------
    def reset(self, seed) -> Observation:
        rng = np.random.default_rng(as_seed_sequence(seed))
        pos, heads = initial_state(self.scenario, rng)
        self._build(pos, heads)
        self.t = 0
        self.stats = PhysicsStats()
        self._turn_cmd = np.zeros(self._n)
        self._planned = np.zeros(self._n)
        self._saturated = np.zeros(self._n, dtype=bool)
        self._prev_pairs = set()
        self._obs = self._read()
        self._hist = np.repeat(self._obs.positions[None], self.physics.stuck_window + 1, axis=0)
        # start with the wheels turning at the cruise speed command of a straight line
        self.apply_turns(np.zeros(self._n), _count=False)
        return self._obs

    def observe(self) -> Observation:
        if self._obs is None:
            raise RuntimeError("observe() before reset()")
        o = self._obs
        return Observation(o.t, o.positions.copy(), o.headings.copy(), o.speeds.copy(), o.target.copy())

    def apply_turns(self, turns: np.ndarray, _count: bool = True) -> None:
        turns = np.asarray(turns, dtype=np.float64)
        if turns.shape != (self._n,):
            raise ValueError(f"expected {self._n} turns, got shape {turns.shape}")
        sp, sc = self.spec, self.scenario
        nl = self._nl
        sent = self._sent
        if np.ndim(sc.v) == 0:
            # only robots whose targets changed get a new command: re-sending the same velocity
            # motor command (same targets, same forces) sets the same motor state in Bullet
            sat, planned, nch = _drive_kernel(float(sc.v), turns, float(sc.dt), float(sp.wheel_radius),
                                              float(sp.track), float(sp.max_wheel_speed),
                                              self.physics.saturation == "clip", self._signs, nl, sent,
                                              self._changed)
            rows = self._changed[:nch].tolist()
        else:
            wl, wr, sat, planned = wheel_speeds(sc.v, turns, sc.dt, sp.wheel_radius, sp.track, sp.max_wheel_speed,
                                                self.physics.saturation)
            sent[:] = np.repeat(np.column_stack([wl, wr]), nl, axis=1) * self._signs
            rows = range(self._n)
        self._turn_cmd, self._planned, self._saturated = turns, planned, sat
        self._counting = _count
        cid, joints, forces, mode = self.client, self._joints, self._forces, pb.VELOCITY_CONTROL
        set_motors, bodies = pb.setJointMotorControlArray, self.body_ids
        for i in rows:
            set_motors(bodies[i], joints, mode, targetVelocities=sent[i].tolist(), forces=forces, physicsClientId=cid)

    def step(self) -> Observation:
        cid = self.client
        if self.physics.engine_substeps:
            pb.stepSimulation(physicsClientId=cid)
        else:
            for _ in range(self.substeps):
                pb.stepSimulation(physicsClientId=cid)
        prev = self._obs
        self.t += 1
        obs = self._read(prev.headings)
        self._account(prev, obs)
        self._obs = obs
        return self.observe()

    def close(self) -> None:
        if self.client >= 0:
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
            self.client = -1
        self.prepared.cleanup()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # -- internals --------------------------------------------------------------------------
    def _read(self, prev_headings: np.ndarray | None = None) -> Observation:
        """The observation now; with ``prev_headings`` also the cross and dot products of the
        previous headings with the new ones for :meth:`_account` (in ``self._cross_dot``)."""
        cid = self.client
        gp, gv = pb.getBasePositionAndOrientation, pb.getBaseVelocity
        flat: list[float] = []
        for b in self.body_ids:  # physicsClientId passed positionally (a little less argument parsing)
            pos, orn = gp(b, cid)
            flat += pos
            flat += orn
            flat += gv(b, cid)[0]
        # (N, 10): position 3, quaternion 4, linear velocity 3
        st = np.array(flat, dtype=np.float64).reshape(len(self.body_ids), 10)
        self._cross_dot = None
        if self._fast_read:
            n = self._n
            pos, head, speeds, up = np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n)
            cross, dot = np.empty(n), np.empty(n)
            h0 = head if prev_headings is None else prev_headings
            if _read_kernel(st, self._lp0, self._lp2, self._shift, self._lim_d, self._lim_v2, h0,
                            pos, head, speeds, up, cross, dot):
                self._up = up
                if prev_headings is not None:
                    self._cross_dot = (cross, dot)
                return Observation(self.t, pos, head, speeds, target_at(self.scenario, self.t))
        return self._read_numpy(st)

    def _read_numpy(self, st: np.ndarray) -> Observation:
        """The numpy reference of :meth:`_read` from the state rows (raises on a blow-up)."""
        com, quat, vel = st[:, 0:3], st[:, 3:7], st[:, 7:10]
        ph = self.physics
        if not np.isfinite(st.sum()):
            bad = int(np.argmax(~np.isfinite(st).all(axis=1)))
            raise SimulationError(f"physics blew up at step {self.t}: robot {bad} has a non-finite state")
        if np.abs(com).max() > ph.blowup_distance:
            bad = int(np.argmax(np.abs(com).max(axis=1)))
            raise SimulationError(f"physics blew up at step {self.t}: robot {bad} was thrown to {com[bad].round(2).tolist()}")
        v2 = vel[:, 0] ** 2 + vel[:, 1] ** 2 + vel[:, 2] ** 2
        if v2.max() > (ph.blowup_speed * self.spec.max_speed) ** 2:
            bad = int(np.argmax(v2))
            raise SimulationError(f"physics blew up at step {self.t}: robot {bad} moves at "
                                  f"{math.sqrt(v2[bad]):.3g} m/s (top speed {self.spec.max_speed:.3g} m/s)")
        if not self._local_orn_identity:
            # link frame = inertial frame * inverse(local inertial rotation)
            a, bq = quat, self._local_orn_inv
            x1, y1, z1, w1 = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
            x2, y2, z2, w2 = bq
            quat = np.column_stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                                    w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
        xa, za = _quat_to_axes(quat)
        lp = self._local_pos
        if np.any(lp):  # the root link's origin = centre of mass - R @ local inertial position
            origin = com - xa * lp[0] - za * lp[2]
            if lp[1]:
                origin -= _quat_rotate(quat, np.array([0.0, lp[1], 0.0]))
        else:
            origin = com
        self._up = za[:, 2]
        h = xa[:, :2]
        norm = np.sqrt(h[:, 0] ** 2 + h[:, 1] ** 2)
        norm[norm < 1e-12] = 1.0
        h = h / norm[:, None]
        speeds = vel[:, 0] * h[:, 0] + vel[:, 1] * h[:, 1]
        return Observation(self.t, origin[:, :2].copy(), h, speeds, target_at(self.scenario, self.t))

    def _account(self, prev: Observation, obs: Observation) -> None:
        st = self.stats
        st.periods += 1
        fast = self._cross_dot is not None and self._turn_cmd.dtype == np.float64
        if self._counting and fast:
            cross, dot = self._cross_dot
            achieved = np.arctan2(cross, dot)
            sums = self._sums
            nsat, nturn = _turn_kernel(self._turn_cmd, self._planned, self._saturated, achieved, sums, self._scratch)
            st.commands += self._n
            st.saturated += int(nsat)
            st.turn_commands += int(nturn)
            st.commanded_turn += float(sums[0])
            st.planned_turn += float(sums[1])
            st.achieved_turn += float(sums[2])
            st.feasible_commanded_turn += float(sums[3])
            st.feasible_achieved_turn += float(sums[4])
        elif self._counting:
            cmd = self._turn_cmd
            h0, h1 = prev.headings, obs.headings
            achieved = np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], np.einsum("ij,ij->i", h0, h1))
            sign = np.sign(cmd)
            turning = sign != 0
            st.commands += self._n
            st.saturated += int(self._saturated.sum())
            st.turn_commands += int(turning.sum())
            st.commanded_turn += float(np.abs(cmd).sum())
            st.planned_turn += float((self._planned * sign).sum())
            st.achieved_turn += float((achieved * sign).sum())
            ok = turning & ~self._saturated
            st.feasible_commanded_turn += float(np.abs(cmd[ok]).sum())
            st.feasible_achieved_turn += float((achieved * sign)[ok].sum())
        cos_tip = math.cos(math.radians(self.physics.tip_angle))
        w = self.physics.stuck_window
        slot = self.t % (w + 1)
        if fast:
            ntip, nstuck = _stuck_kernel(self._up, cos_tip, self._hist, slot, (self.t + 1) % (w + 1), obs.positions,
                                         self.t >= w,
                                         self.physics.stuck_fraction * self.scenario.v * self.scenario.dt * w,
                                         self._stuck_idx)
            if ntip:
                self._log_tipped(np.nonzero(self._up < cos_tip)[0])
            if self.t >= w:
                st.stuck_robot_periods += int(nstuck)
                if nstuck:
                    st.stuck.update(self._stuck_idx[:nstuck].tolist())
        else:
            self._log_tipped(np.nonzero(self._up < cos_tip)[0])
            self._stuck_numpy(obs, w, slot)
        if self.physics.count_contacts:
            pairs = self.robot_contacts()
            st.contact_pair_periods += len(pairs)
            st.contact_onsets += len(pairs - self._prev_pairs)
            self._prev_pairs = pairs

    def _log_tipped(self, tipped: np.ndarray) -> None:
        st = self.stats
        for i in tipped:
            if int(i) not in st.tipped:
                log.warning("robot %d tipped over at step %d", i, self.t)
            st.tipped.add(int(i))

    def _stuck_numpy(self, obs: Observation, w: int, slot: int) -> None:
        """Stuck robots: moved less than a fraction of the commanded distance over the window."""
        st = self.stats
        self._hist[slot] = obs.positions  # ring buffer: slot (t - w) is the next one to be overwritten
        if self.t >= w:
            d = obs.positions - self._hist[(self.t + 1) % (w + 1)]
            moved = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
            stuck = np.nonzero(moved < self.physics.stuck_fraction * self.scenario.v * self.scenario.dt * w)[0]
            st.stuck_robot_periods += int(stuck.size)
            st.stuck.update(int(i) for i in stuck)

    def robot_contacts(self) -> set[tuple[int, int]]:
        """Pairs (i, j), i < j, of robots (agent indices) touching now (contact distance <= contact_distance)."""
        idx = self._body_index
        tol = self.physics.contact_distance
        pairs = set()
        ground = self.ground_id
        for c in pb.getContactPoints(physicsClientId=self.client):
            a, b = c[1], c[2]
            # most contact points are wheels and casters on the ground: reject those first
            if a != ground and b != ground and a != b and c[8] <= tol and a in idx and b in idx:
                i, j = idx[a], idx[b]
                pairs.add((i, j) if i < j else (j, i))
        return pairs

    @property
    def footprint_radius(self) -> float:
        """The robot's footprint radius, metres (for overlays)."""
        return self.spec.footprint_radius

    def physics_summary(self) -> dict[str, Any]:
        """:meth:`PhysicsStats.summary` of the current run."""
        return self.stats.summary(self._n, self.scenario.dt)


def robot_scenario(spec: RobotSpec, n: int = 20, *, v: float | None = None, dt: float = 0.1, steps: int = 3000,
                   target: tuple[float, float] = (3.0, 3.0), R0: float | None = None,
                   arrival_radius: float | None = None, min_separation: float | None = None) -> ScenarioConfig:
    """A scenario in metres and seconds sized for a robot (the default for ``pssim validate``).

    Defaults: v = min(0.1 m/s, 0.78 x top speed) (e-puck: 0.1 m/s, below its 0.129 limit);
    T = dt = 0.1 s; min_separation = 1.2 x the body diameter; R0 so that the robots fill about
    15% of the start disc, rounded up to 5 cm (20 e-pucks: 0.5 m); target (3, 3) m, 4.24 m from
    the centre, reached in about 430 steps at 0.1 m/s so that 3000 steps (300 s) include
    arrival and circling; arrival radius = 3 body diameters (at least 0.1 m).
    """
    diam = 2 * spec.footprint_radius
    if v is None:
        v = round(min(0.1, 0.78 * spec.max_speed), 4)
    sep = 1.2 * diam if min_separation is None else min_separation
    if R0 is None:
        R0 = math.ceil(math.sqrt(n * (sep / 2) ** 2 / 0.15) / 0.05) * 0.05
    if arrival_radius is None:
        arrival_radius = max(0.1, 3 * diam)
    return ScenarioConfig(N=n, R0=R0, target=tuple(target), v=v, dt=dt, steps=steps,
                          arrival_radius=arrival_radius, min_separation=sep)

