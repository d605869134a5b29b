"""The paper's point-agent world: constant speed, the heading turned by the chosen action, then a move.

Units are whatever the scenario uses: the paper's (v = 1 per step) or metres and seconds
(one step = the control period dt, an agent moves v * dt per step), so it doubles as the
kinematic twin of a physical run. The move is :func:`pssim.model.move` (docs/model.md,
section 3).
"""

from __future__ import annotations

import numpy as np

from .config import ScenarioConfig
from .model.motion import initial_state, move, target_at
from .world import Observation, World, as_seed_sequence


class KinematicWorld(World):
    """N point agents in an unbounded plane (the paper's model)."""

    def __init__(self, scenario: ScenarioConfig):
        self.scenario = scenario
        self._pos = np.zeros((scenario.N, 2))
        self._head = np.tile([1.0, 0.0], (scenario.N, 1))
        self._speeds = np.full(scenario.N, scenario.v)
        self._turns = np.zeros(scenario.N)
        self.t = 0

    def reset(self, seed) -> Observation:
        rng = np.random.default_rng(as_seed_sequence(seed))
        self._pos, self._head = initial_state(self.scenario, rng)
        self._turns = np.zeros(self.scenario.N)
        self.t = 0
        return self.observe()

    def observe(self) -> Observation:
        return Observation(self.t, self._pos.copy(), self._head.copy(), self._speeds.copy(),
                           target_at(self.scenario, self.t))

    def apply_turns(self, turns: np.ndarray) -> None:
        turns = np.asarray(turns, dtype=np.float64)
        if turns.shape != (self.scenario.N,):
            raise ValueError(f"expected {self.scenario.N} turns, got shape {turns.shape}")
        self._turns = turns.copy()

    def step(self) -> Observation:
        self._pos, self._head = move(self._pos, self._head, self._turns, self.scenario.v * self.scenario.dt)
        self._turns = np.zeros(self.scenario.N)
        self.t += 1
        return self.observe()
