"""The PyBullet world: N differential-drive robots under physics behind the ``World`` interface.

One control step (period T = ``scenario.dt``): the policy's heading change per robot is turned
into wheel speeds (:mod:`robots.drive`, saturated at the robot's wheel limit), sent as velocity
motor commands limited to the motor effort, and the physics runs T / timestep steps
(240 Hz by default). Percepts come from the simulated poses and velocities: position = the
root link's origin in the plane, heading = the root's forward (x) axis projected on the plane,
speed = the base velocity along that heading.

Settings follow ``docs/physics.md`` (measured for the e-puck): DIRECT mode, the client id
on every call, URDF_USE_INERTIA_FROM_FILE | URDF_USE_IMPLICIT_CYLINDER, wheels with lateral
friction 1.0, casters and skids (every non-wheel link whose collision geometry, of any shape,
reaches the wheels' contact plane: ``RobotSpec.ground_links``) with ``caster_friction`` (default
0), unless the file's ``<contact>`` gives a link its own friction, which is kept unless a setting
overrides it (:attr:`PyBulletWorld.contacts` says which won, per link), and no collision groups: wheels and bodies collide with the ground and with other robots'
wheels and bodies; only a robot's links among themselves are skipped (PyBullet's default
without self-collision) (:class:`~robots.physics.PhysicsConfig`).

The world stops with :class:`~robots.errors.SimulationError` when the state is not finite or a
body is thrown far away (a physics blow-up). Contacts, tipped and stuck robots and wheel
saturation are counted by monitors (:mod:`robots.monitors`): the world runs
:func:`~robots.monitors.default_monitors` itself unless built with ``monitors=()``, and
:meth:`PyBulletWorld.physics_summary` reports them.

Actuation, body variation and faults (``actuation=``, ``faults=``; docs/physics.md, section 17)
act physically (:mod:`robots.actuation`) with the draws of :mod:`pssim.faults`, the twin's.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pssim.arena import Arena
from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, ScenarioConfig
from pssim.faults import make_actuation, make_faults
from pssim.perception import Perception
from pssim.model import initial_state, target_at
from pssim.world import Observation, World, as_seed_sequence

from ._pb import pb
from .actuation import body_masses, perturb_wheels, push_forces, vary_bodies
from .drive import wheel_speeds_into
from .arena import build_arena_bodies
from .errors import RobotError, SimulationError
from .monitors import DriveCommand, Monitor, default_monitors, summarize
from .physics import PhysicsConfig, file_contacts
from .prepare import PreparedURDF, prepare_urdf
from .spec import RobotSpec, inspect_urdf, resolve_robot, shipped_robots
from .world_build import (apply_contacts, classify_links, configure_engine, contact_plans, contact_report, load_bodies,
                          root_inertial_frame)
from .world_kernels import motor_targets, read_poses

__all__ = ["PhysicsConfig", "PyBulletWorld", "robot_scenario"]

log = logging.getLogger(__name__)


class PyBulletWorld(World):
    """Differential-drive robots in PyBullet (DIRECT mode), one client per world.

    Args:
        scenario: the task in metres and seconds (``dt`` = control period T, ``v`` in m/s).
        robot: a shipped robot's name, a path to any URDF, or a :class:`RobotSpec`.
        physics: :class:`PhysicsConfig`.
        robot_overrides: ``inspect_urdf`` overrides (wheel_radius, track, max_wheel_speed,
            max_effort, left_joint, right_joint).
        monitors: observers the world runs itself after reset and every step, reported by
            :meth:`physics_summary`; None = :func:`~robots.monitors.default_monitors`,
            ``()`` = none (attach them to a rollout instead).
        perception: a :class:`pssim.perception.Perception` whose percept every observation
            carries (the same model and random numbers as the point-agent twin's).
        arena: an :class:`pssim.config.ArenaConfig`: walls and obstacles as fixed collision
            bodies (:func:`robots.arena.build_arena_bodies`), dense starts; checked against the
            scenario with the robot's footprint radius as the clearance.
        actuation: an :class:`pssim.config.ActuationConfig`: wheel gain noise and radius bias,
            motor torque, battery speed drop, per-robot mass and wheel friction
            (:mod:`robots.actuation`); None or the defaults: nominal robots.
        faults: an :class:`pssim.config.FaultConfig`: robots that stop, turn one way only, or
            are pushed; None or empty: none.

    Attributes:
        client: the PyBullet client id (pass it as ``physicsClientId`` on every call).
        body_ids: the robots' body ids, in agent order (valid after :meth:`reset`).
        ground_id: the ground body id.
        arena_ids: the arena's wall and obstacle body ids (valid after :meth:`reset`).
        spec: the :class:`RobotSpec` of the (prepared) URDF.
        prepared: the :class:`~robots.prepare.PreparedURDF` actually loaded (its ``changes``).
        substeps: physics steps per control period.
        monitors: the world's own monitors (a tuple).
        command: the last :class:`~robots.monitors.DriveCommand` sent by :meth:`apply_turns`
            (None after reset, until the first one).
        up_z: (N,) the z component of each body's z axis at the last read (cos of its tilt).
        actuation, faults: the :class:`pssim.faults.Actuation` / :class:`pssim.faults.Faults`
            of the run (None when nominal), with what was drawn at reset.
        masses: (N,) each robot's total mass in the engine, kg (after any mass variation).
        contacts: per wheel, caster and link with file ``<contact>`` values (valid after
            :meth:`reset`): link, role, and per contact parameter (lateral_friction,
            rolling_friction, spinning_friction, restitution) its value in the engine and its
            source ("file", "setting", "pssim default", "PyBullet default").
        motor_force: the wheel motors' torque limit, N m (``physics.motor_force`` or the URDF
            effort, times ``actuation.motor_force_frac``), as applied in every physics step.

    Raises:
        RobotError: the robot cannot drive this scenario (speed above its limit, start
            spacing smaller than its footprint, a period that is not a multiple of the timestep).
    """

    def __init__(self, scenario: ScenarioConfig, robot: str | Path | RobotSpec = "epuck",
                 physics: PhysicsConfig | None = None, *, robot_overrides: dict[str, Any] | None = None,
                 monitors: Iterable[Monitor] | None = None, perception: Perception | None = None,
                 arena: ArenaConfig | None = None, actuation: ActuationConfig | None = None,
                 faults: FaultConfig | None = None):
        self.scenario = scenario
        self.actuation = make_actuation(actuation, scenario)
        self.faults = make_faults(faults, scenario)
        self.perception = perception
        if perception is not None:
            perception.check(scenario)
        if arena is not None and not isinstance(arena, ArenaConfig):
            raise RobotError(f"arena must be an ArenaConfig, got {type(arena).__name__}")
        self.arena_config = arena if arena is not None and not arena.empty else None
        self.physics = physics or PhysicsConfig()
        if not isinstance(self.physics, PhysicsConfig):
            raise RobotError(f"physics must be a PhysicsConfig, got {type(self.physics).__name__}")
        overrides = dict(robot_overrides or {})
        if isinstance(robot, RobotSpec):
            for key, val in robot.override_kwargs().items():
                overrides.setdefault(key, val)
            src, name = Path(robot.urdf), robot.name
        else:
            src = resolve_robot(robot)
            name = str(robot) if str(robot) in shipped_robots() else None
        self.prepared: PreparedURDF = prepare_urdf(src)
        self.client = -1
        try:
            self.spec: RobotSpec = inspect_urdf(self.prepared.path, name=name, **overrides)
            self._file_contacts = file_contacts(self.prepared.path)
            if self.prepared.missing_collision:
                log.warning("%s: %s", src.name, self.prepared.missing_collision_line())
            self._check_scenario()
            # the arena checked with the robot's own footprint as the clearance it needs
            self.arena = (None if self.arena_config is None else
                          Arena(dataclasses.replace(self.arena_config, agent_radius_m=max(
                              self.arena_config.agent_radius_m, self.spec.footprint_radius)), scenario))
            self.client = pb.connect(pb.DIRECT)
        except BaseException:
            self.prepared.cleanup()
            raise
        self.monitors: tuple[Monitor, ...] = tuple(default_monitors(self.physics) if monitors is None else monitors)
        self.body_ids: list[int] = []
        self.ground_id = -1
        self.arena_ids: list[int] = []
        self.t = 0
        self._n = scenario.N
        self.command: DriveCommand | None = None
        self.up_z = np.ones(self._n)
        self.masses: np.ndarray | None = None
        self.contacts: list[dict[str, Any]] = []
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
        self.substeps = round(n_sub)
        if sc.min_separation < 2 * sp.footprint_radius:
            raise RobotError(f"scenario min_separation = {sc.min_separation:g} m is smaller than the robot's diameter "
                             f"{2 * sp.footprint_radius:.3g} m: robots would start inside each other")
        turn = math.degrees(sp.max_turn_per_period(sc.v, sc.dt))
        if turn < 1.0:
            log.warning("robot %s at v = %g m/s can turn only %.2f deg per %.3g s period", sp.name, sc.v, turn, sc.dt)

    def _build(self, pos: np.ndarray, heads: np.ndarray) -> None:
        cid, ph, sp = self.client, self.physics, self.spec
        self.ground_id = configure_engine(cid, ph, self.scenario.dt, self.substeps)
        self.arena_ids = [] if self.arena is None else build_arena_bodies(self.arena_config, cid)
        self.body_ids = []
        self.body_ids = load_bodies(cid, str(self.prepared.path), sp, pos, heads)
        self._left, self._right, casters, others, self._link_names = classify_links(cid, self.body_ids[0], sp)
        self._casters_idx = casters
        self._joints = self._left + self._right
        force = ph.motor_force if ph.motor_force is not None else sp.max_effort
        act = self.actuation
        if act is not None and act.config.motor_force_frac != 1.0:
            force = force * act.config.motor_force_frac
        self.motor_force = force
        self._forces = [self._bullet_force(force)] * len(self._joints)
        nl = len(self._left)
        self._signs = np.array(list(sp.left_signs) + list(sp.right_signs), dtype=float)
        self._nl = nl
        # contact parameters: the file's <contact> values unless a setting overrides them (issue 23)
        plans = contact_plans(self._link_names, self._joints, casters, others, self._file_contacts, ph)
        apply_contacts(cid, self.body_ids, plans)
        self.contacts = contact_report(cid, self.body_ids[0], plans, self._link_names, self._joints, casters)
        wheel_mu = float(np.mean([plans[j]["lateral_friction"][0] for j in self._joints]))
        if act is not None and (act.config.mass_spread_pct > 0 or act.config.wheel_friction_spread_pct > 0):
            vary_bodies(cid, self.body_ids, self._joints, act.mass_factor, act.friction_factor, wheel_mu,
                        vary_mass=act.config.mass_spread_pct > 0, vary_friction=act.config.wheel_friction_spread_pct > 0)
        self.masses = body_masses(cid, self.body_ids) if self.faults is not None else None
        # no collision groups: every link (wheels included) collides with the ground and with every
        # link of the other robots; a robot's own links never collide with each other (the URDF is
        # loaded without URDF_USE_SELF_COLLISION), which is the one filtering a wheel needs
        self._casters = casters
        self._local_pos, self._local_orn_inv, self._rotate = root_inertial_frame(cid, self.body_ids[0])
        # the robot's reference point is its axle midpoint (issue 23): the pose read-out and
        # place_robots work with the inertial frame's offset from it (the root origin on the
        # shipped robots, whose axle midpoint is there)
        self._ref_lp = self._local_pos - np.array([*sp.axle_midpoint_m, 0.0])
        self._body_index = {b: i for i, b in enumerate(self.body_ids)}
        self._lim_v2 = float((ph.blowup_speed_factor * self.spec.max_speed) ** 2)
        # the wheel targets last sent (NaN: none yet, so that every robot gets its first command)
        self._sent = np.full((self._n, 2 * nl), np.nan)
        self._changed = np.zeros(self._n, dtype=np.int64)
        self._v = np.full(self._n, float(self.scenario.v))

    # -- World interface --------------------------------------------------------------------
    def reset(self, seed) -> Observation:
        ss = as_seed_sequence(seed)
        rng = np.random.default_rng(ss)
        pos, heads = initial_state(self.scenario, rng) if self.arena is None else self.arena.start_state(rng)
        if self.actuation is not None:
            self.actuation.reset(ss)
        if self.faults is not None:
            self.faults.reset(ss)
        self._build(pos, heads)
        self.t = 0
        self._obs = self._read()
        if self.perception is not None:
            self.perception.reset(ss, self._obs)
        # start with the wheels turning at the cruise speed command of a straight line
        self.apply_turns(np.zeros(self._n))
        self.command = None  # not a policy command: monitors do not count it
        for m in self.monitors:
            m.on_reset(self, self._obs)
        return self.observe()

    def observe(self) -> Observation:
        if self._obs is None:
            raise RuntimeError("observe() before reset()")
        o = self._obs
        obs = Observation(o.t, o.positions.copy(), o.headings.copy(), o.speeds.copy(), o.target.copy())
        return obs if self.perception is None else self.perception.attach(obs)

    def apply_turns(self, turns: np.ndarray) -> None:
        """Send one heading change per robot (radians over the next period, + = left) as wheel
        speed commands, saturated at the wheel limit (``physics.saturation``)."""
        turn_rad = np.array(turns, dtype=np.float64)  # a copy: the command is kept for the monitors
        if turn_rad.shape != (self._n,):
            raise ValueError(f"expected {self._n} turns, got shape {turn_rad.shape}")
        if not np.isfinite(turn_rad).all():
            raise ValueError(f"turns must be finite, got {turn_rad[~np.isfinite(turn_rad)][:3].tolist()}")
        sp, n = self.spec, self._n
        wl, wr, planned = np.empty(n), np.empty(n), np.empty(n)
        saturated = np.empty(n, dtype=np.bool_)
        flt, act = self.faults, self.actuation
        drive_turn = turn_rad if flt is None else flt.turns(turn_rad, self.t)
        wheel_speeds_into(self._v, drive_turn, float(self.scenario.dt), float(sp.wheel_radius_left_m),
                          float(sp.wheel_radius_right_m), float(sp.effective_track_m), float(sp.max_wheel_speed),
                          self.physics.saturation == "clip", wl, wr, saturated, planned)
        if act is not None:
            perturb_wheels(wl, wr, act.gain_noise(self.t), act.speed_factor(self.t), act.radius_factor,
                           float(sp.max_wheel_speed))
        if flt is not None:
            stopped = flt.stopped_mask(self.t)
            wl[stopped] = 0.0
            wr[stopped] = 0.0
            planned[stopped] = 0.0
            saturated[stopped] = False
        self.command = DriveCommand(turn_rad, planned, saturated)
        # only robots whose targets changed get a new command: re-sending the same velocity
        # motor command (same targets, same forces) sets the same motor state in Bullet
        sent = self._sent
        nch = motor_targets(wl, wr, self._signs, self._nl, sent, self._changed)
        cid, joints, forces, mode = self.client, self._joints, self._forces, pb.VELOCITY_CONTROL
        set_motors, bodies = pb.setJointMotorControlArray, self.body_ids
        for i in self._changed[:nch].tolist():
            set_motors(bodies[i], joints, mode, targetVelocities=sent[i].tolist(), forces=forces, physicsClientId=cid)

    def step(self) -> Observation:
        cid = self.client
        pushed = None if self.faults is None else self.faults.push_now(self.t)
        if pushed is not None and pushed.size:
            self._pushed_step(pushed)
        elif self.physics.engine_substeps:
            pb.stepSimulation(physicsClientId=cid)
        else:
            for _ in range(self.substeps):
                pb.stepSimulation(physicsClientId=cid)
        self.t += 1
        self._obs = obs = self._read()
        if self.perception is not None:
            self.perception.observe(obs)
        for m in self.monitors:
            m.on_step(self, obs)
        return self.observe()

    def _bullet_force(self, force: float) -> float:
        """The "force" to give Bullet so that a velocity motor applies at most ``force`` N m.

        Bullet turns a velocity motor's force into an impulse limit when the command is sent:
        force x the engine's fixedTimeStep. With ``engine_substeps`` that timestep is the whole
        control period, and the limit then acts in every one of its sub-steps (measured: force F
        with 24 sub-steps ran bit for bit as 24 F stepped one by one), so the force is divided by
        the sub-steps. Both stepping modes then move a robot alike (tests/test_actuation.py)."""
        return force / self.substeps if self.physics.engine_substeps else force

    def _pushed_step(self, idx: np.ndarray) -> None:
        """One control period whose first physics step carries the push (physics steps one by one,
        since Bullet applies an external force over every sub-step of one stepSimulation)."""
        cid, ph, flt = self.client, self.physics, self.faults
        heads = self._obs.headings
        push_forces(cid, self.body_ids, idx, flt.push_directions(heads, idx), self.masses,
                    flt.config.push_speed_m_s, ph.timestep)
        if ph.engine_substeps:
            pb.setPhysicsEngineParameter(fixedTimeStep=ph.timestep, numSubSteps=0, physicsClientId=cid)
        for _ in range(self.substeps):
            pb.stepSimulation(physicsClientId=cid)
        if ph.engine_substeps:
            pb.setPhysicsEngineParameter(fixedTimeStep=self.scenario.dt, numSubSteps=self.substeps,
                                         physicsClientId=cid)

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
    def _read(self) -> Observation:
        """The observation now (and :attr:`up_z`); raises SimulationError on a physics blow-up."""
        cid = self.client
        gp, gv = pb.getBasePositionAndOrientation, pb.getBaseVelocity
        flat: list[float] = []
        for b in self.body_ids:  # physicsClientId passed positionally (a little less argument parsing)
            pos, orn = gp(b, cid)
            flat += pos
            flat += orn
            flat += gv(b, cid)[0]
        n = self._n
        st = np.array(flat, dtype=np.float64).reshape(n, 10)
        pos, head, speeds, up = np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n)
        kind, bad = read_poses(st, self._ref_lp, self._local_orn_inv, self._rotate,
                                float(self.physics.blowup_distance), self._lim_v2, pos, head, speeds, up)
        if kind:
            raise self._blowup(kind, bad, st)
        self.up_z = up
        return Observation(self.t, pos, head, speeds, target_at(self.scenario, self.t))

    def _blowup(self, kind: int, bad: int, st: np.ndarray) -> SimulationError:
        where = f"physics blew up at step {self.t}: robot {bad}"
        if kind == 1:
            return SimulationError(f"{where} has a non-finite state")
        if kind == 2:
            return SimulationError(f"{where} was thrown to {st[bad, 0:3].round(2).tolist()}")
        speed = float(np.sqrt(np.sum(st[bad, 7:10] ** 2)))
        return SimulationError(f"{where} moves at {speed:.3g} m/s (top speed {self.spec.max_speed:.3g} m/s)")

    def robot_contacts(self, max_distance: float | None = None) -> set[tuple[int, int]]:
        """Pairs (i, j), i < j, of robots (agent indices) touching now: one whole-world
        ``getContactPoints``, points with a contact distance <= ``max_distance`` metres
        (default ``physics.contact_distance``)."""
        idx = self._body_index
        tol = self.physics.contact_distance if max_distance is None else max_distance
        pairs = set()
        ground = self.ground_id
        for c in pb.getContactPoints(physicsClientId=self.client):
            a, b = c[1], c[2]
            # most contact points are wheels and casters on the ground: reject those first
            if a != ground and b != ground and a != b and c[8] <= tol and a in idx and b in idx:
                i, j = idx[a], idx[b]
                pairs.add((i, j) if i < j else (j, i))
        return pairs

    # -- per-robot speed and wheel state (robots.calibrate drives single robots through these) --
    @property
    def speed_command(self) -> np.ndarray:
        """Each robot's forward speed command, m/s, shape (N,): a copy (the scenario's v until set)."""
        return self._v.copy()

    def set_speed_command(self, v) -> None:
        """Set the robots' forward speed command, m/s (a number or an (N,) array); the next
        :meth:`apply_turns` uses it."""
        self._v[:] = v

    @property
    def wheel_joints(self) -> tuple[list[int], list[int]]:
        """(left, right) wheel joint indices, the same in every body."""
        return list(self._left), list(self._right)

    @property
    def wheel_signs(self) -> np.ndarray:
        """+1 or -1 per wheel joint (the left joints, then the right): a joint's angle or velocity
        times its sign is the wheel's forward one. A copy."""
        return self._signs.copy()

    @property
    def wheel_commands(self) -> np.ndarray:
        """(N, wheel joints) forward wheel speed last commanded, rad/s (left joints, then right;
        NaN before a robot's first command)."""
        return self._sent * self._signs

    def place_robots(self, xy, yaw) -> None:
        """Teleport robot i's reference point (its axle midpoint, ``spec.axle_midpoint_m``: the
        root origin on the shipped robots) to ``xy[i]`` (metres, at its present height), heading
        ``yaw[i]`` (radians). The observation is read again and the wheel targets last sent are
        forgotten, so the next :meth:`apply_turns` commands every robot."""
        cid = self.client
        for i, body in enumerate(self.body_ids):
            pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
            # the base's centre of mass sits off the root origin: PyBullet places the former
            q = pb.getQuaternionFromEuler([0.0, 0.0, float(yaw[i])])
            R = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)
            com = np.array([float(xy[i][0]), float(xy[i][1]), 0.0]) + R @ self._ref_lp
            pb.resetBasePositionAndOrientation(body, [com[0], com[1], pos[2]], q, physicsClientId=cid)
        self._obs = self._read()
        self._sent[:] = np.nan

    @property
    def footprint_radius(self) -> float:
        """The robot's footprint radius, metres (for overlays)."""
        return self.spec.footprint_radius

    @property
    def footprint_hull(self) -> np.ndarray:
        """(K, 2) vertices, counter-clockwise, of the robot's collision footprint (the convex
        hull of its collision shapes in the ground plane) about its reference point, in its own
        frame (x forward): what :class:`robots.monitors.DistanceMonitor` measures gaps between."""
        h = np.asarray(self.spec.footprint_hull_m, dtype=np.float64).reshape(-1, 2)
        return h - np.asarray(self.spec.axle_midpoint_m, dtype=np.float64)

    def physics_summary(self) -> dict[str, Any]:
        """The figures of the world's monitors since reset (:data:`robots.monitors.SUMMARY_KEYS`,
        None where no monitor measures it: contacts when ``count_contacts`` is off, say)."""
        return summarize(self.monitors, self.t)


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



def training_world(scenario: ScenarioConfig, robot: str = "epuck", physics: dict[str, Any] | None = None,
                   robot_overrides: dict[str, Any] | None = None) -> "PyBulletWorld":
    """A :class:`PyBulletWorld` from plain data, for PS learning inside PyBullet
    (:func:`pssim.training.train` with ``world={"factory": "robots.world:training_world", ...}``)."""
    return PyBulletWorld(scenario, robot, None if physics is None else PhysicsConfig.from_dict(physics),
                         robot_overrides=robot_overrides)
