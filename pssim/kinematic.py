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
"""

from __future__ import annotations

import numpy as np

from .arena import Arena, make_arena
from .config import ArenaConfig, ScenarioConfig
from .model.motion import initial_state, move, target_at
from .perception import Perception
from .world import Observation, World, as_seed_sequence


class KinematicWorld(World):
    """N point agents in a plane, unbounded unless an arena gives walls or obstacles.

    Args:
        scenario: the task.
        perception: a :class:`Perception` applied to every observation (None: the exact state).
        arena: an :class:`ArenaConfig` or :class:`Arena` (None or empty: the paper's plane).
    """

    def __init__(self, scenario: ScenarioConfig, *, perception: Perception | None = None,
                 arena: ArenaConfig | Arena | None = None):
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
