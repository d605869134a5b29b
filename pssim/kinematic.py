"""The paper's point-agent world: constant speed, the heading turned by the chosen action, then a move.

Units are whatever the scenario uses: the paper's (v = 1 per step) or metres and seconds
(one step = the control period dt, an agent moves v * dt per step), so it doubles as the
kinematic twin of a physical run. The move is :func:`pssim.model.move` (docs/model.md,
section 3).

Optional (docs/model.md, section 16): a perception model (:class:`pssim.perception.Perception`)
whose percept every observation carries, and an arena (:class:`pssim.config.ArenaConfig`:
walls, obstacles, dense starts) whose walls and obstacles stop an agent's move
(:meth:`pssim.arena.Arena.move`). Without them (or with the defaults) the world is the
paper's, bit for bit.

Optional (docs/physics.md, section 17): actuation (:class:`pssim.config.ActuationConfig`) and
faults (:class:`pssim.config.FaultConfig`) through :mod:`pssim.faults`, with the same draws as
the PyBullet world's. What has a kinematic meaning applies: wheel gain noise and radius bias
as turn and speed errors through the ideal wheel model of the robot's track (``track_m``), the
battery speed drop; torque limits, mass and friction are PyBullet-only. A stopped agent neither
turns nor moves (speed 0) and is still perceived; the others pass through it as through any
agent here. A one-way turner's forbidden turns become 0. A pushed agent is displaced, in the
push's direction, by :meth:`pssim.faults.Faults.point_push_distance` after its move (walls and
obstacles stop the displacement as they stop a move).
"""

from __future__ import annotations

import numpy as np

from .arena import Arena, make_arena
from .config import ActuationConfig, ArenaConfig, FaultConfig, ScenarioConfig
from .faults import make_actuation, make_faults, point_motion
from .model.motion import initial_state, move, target_at
from .perception import Perception
from .world import Observation, World, as_seed_sequence


class KinematicWorld(World):
    """N point agents in a plane, unbounded unless an arena gives walls or obstacles.

    Args:
        scenario: the task.
        perception: a :class:`Perception` applied to every observation (None: the exact state).
        arena: an :class:`ArenaConfig` or :class:`Arena` (None or empty: the paper's plane).
        actuation: an :class:`ActuationConfig` (None or the defaults: exact turns and speed).
        faults: a :class:`FaultConfig` (None or empty: every agent healthy).
        track_m: the robot's track (the twin of a robot: ``RobotSpec.effective_track_m``),
            needed by wheel gain noise and radius bias.

    Attributes:
        actuation, faults: the :class:`pssim.faults.Actuation` and :class:`pssim.faults.Faults`
            of the run (None when nominal), with what was drawn at reset.
    """

    def __init__(self, scenario: ScenarioConfig, *, perception: Perception | None = None,
                 arena: ArenaConfig | Arena | None = None, actuation: ActuationConfig | None = None,
                 faults: FaultConfig | None = None, track_m: float | None = None):
        self.scenario = scenario
        self.perception = perception
        if perception is not None:
            perception.check(scenario)
        self.arena = arena if isinstance(arena, Arena) or arena is None else make_arena(arena, scenario)
        self._pos = np.zeros((scenario.N, 2))
        self._head = np.tile([1.0, 0.0], (scenario.N, 1))
        self._speeds = np.full(scenario.N, scenario.v)
        self._turns = np.zeros(scenario.N)
        self.t = 0
        self.actuation = make_actuation(actuation, scenario)
        self.faults = make_faults(faults, scenario)
        self.track_m = track_m
        if self.actuation is not None and self.actuation.wheel_noise and not (track_m and track_m > 0):
            raise ValueError("actuation.wheel_gain_noise_pct and wheel_radius_bias_pct need the robot's track in the "
                             "point-agent world (KinematicWorld(track_m=...))")

    def reset(self, seed) -> Observation:
        ss = as_seed_sequence(seed)
        rng = np.random.default_rng(ss)
        if self.arena is not None:
            self._pos, self._head = self.arena.start_state(rng)
        else:
            self._pos, self._head = initial_state(self.scenario, rng)
        self._speeds = np.full(self.scenario.N, self.scenario.v)
        self._turns = np.zeros(self.scenario.N)
        self.t = 0
        if self.actuation is not None:
            self.actuation.reset(ss)
        if self.faults is not None:
            self.faults.reset(ss)
        if self.perception is not None:
            self.perception.reset(ss, self._true())
        return self.observe()

    def _true(self) -> Observation:
        return Observation(self.t, self._pos.copy(), self._head.copy(), self._speeds.copy(),
                           target_at(self.scenario, self.t))

    def observe(self) -> Observation:
        obs = self._true()
        return obs if self.perception is None else self.perception.attach(obs)

    def apply_turns(self, turns: np.ndarray) -> None:
        turns = np.asarray(turns, dtype=np.float64)
        if turns.shape != (self.scenario.N,):
            raise ValueError(f"expected {self.scenario.N} turns, got shape {turns.shape}")
        self._turns = turns.copy()

    def step(self) -> Observation:
        if self.actuation is not None or self.faults is not None:
            return self._perturbed_step()
        step = self.scenario.v * self.scenario.dt
        if self.arena is not None and self.arena.bounded:
            _, head = move(self._pos, self._head, self._turns, 0.0)
            self._pos, moved = self.arena.move(self._pos, head, step)
            self._head = head
            self._speeds = moved / self.scenario.dt
        else:
            self._pos, self._head = move(self._pos, self._head, self._turns, step)
        self._turns = np.zeros(self.scenario.N)
        self.t += 1
        if self.perception is not None:
            self.perception.observe(self._true())
        return self.observe()

    def _perturbed_step(self) -> Observation:
        """A step with actuation and faults (the rules of the module docstring)."""
        sc, act, flt, t = self.scenario, self.actuation, self.faults, self.t
        turns = self._turns if flt is None else flt.turns(self._turns, t)
        gains = None
        if act is not None and act.wheel_noise:
            gains = act.gain_noise(t) * act.radius_factor
        turns, steps = point_motion(sc.v, turns, sc.dt, self.track_m, gains,
                                    1.0 if act is None else act.speed_factor(t))
        stopped = np.zeros(sc.N, dtype=bool) if flt is None else flt.stopped_mask(t)
        steps[stopped] = 0.0
        _, head = move(self._pos, self._head, turns, 0.0)
        if self.arena is not None and self.arena.bounded:
            pos, frac = self.arena.move(self._pos, head * steps[:, None], 1.0)
            moved = frac * steps
        else:
            pos, moved = self._pos + steps[:, None] * head, steps
        pos[stopped] = self._pos[stopped]
        pushed = np.zeros(0, dtype=np.int64) if flt is None else flt.push_now(t)
        if pushed.size:
            d = flt.push_directions(head, pushed) * flt.point_push_distance()
            if self.arena is not None and self.arena.bounded:
                q, _ = self.arena.move(pos[pushed], d, 1.0)
            else:
                q = pos[pushed] + d
            pos[pushed] = q
        self._pos, self._head = pos, head
        self._speeds = moved / sc.dt
        self._turns = np.zeros(sc.N)
        self.t += 1
        if self.perception is not None:
            self.perception.observe(self._true())
        return self.observe()
