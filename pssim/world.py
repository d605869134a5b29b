"""The one ``World`` interface that the policy, the percept, the metrics and recorders see.

Two implementations: :class:`pssim.kinematic.KinematicWorld` (the paper's point agents) and
``robots.world.PyBulletWorld`` (differential-drive robots under physics). "Validate
on physics" is the same rollout with the other world.

A control step is: ``obs = world.observe()``; the policy picks one turn per agent;
``world.apply_turns(turns)``; ``obs = world.step()``. In the point-agent world the heading is
rotated by the turn and the agent then moves ``v * dt`` (the paper's order); a physical world
executes the turn over the control period.

Sign convention everywhere: angles are counter-clockwise positive, so a positive turn is a
left turn and a negative turn a right turn.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from .config import ScenarioConfig


@dataclass(frozen=True)
class Observation:
    """What a world shows after reset or a step.

    Attributes:
        t: control steps since reset.
        positions: (N, 2) float64 positions.
        headings: (N, 2) float64 unit vectors of each agent's direction of motion.
        speeds: (N,) float64 speeds along the heading.
        target: (2,) float64 current target position.
    """

    t: int
    positions: np.ndarray
    headings: np.ndarray
    speeds: np.ndarray
    target: np.ndarray

    @property
    def velocities(self) -> np.ndarray:
        """(N, 2) velocity vectors, headings times speeds."""
        return self.headings * self.speeds[:, None]

    @property
    def n(self) -> int:
        return self.positions.shape[0]


class World(abc.ABC):
    """A swarm world stepped by one turn per agent per control period."""

    scenario: ScenarioConfig

    @property
    def n_agents(self) -> int:
        return self.scenario.N

    @abc.abstractmethod
    def reset(self, seed: int | np.random.SeedSequence) -> Observation:
        """Place the group as :func:`pssim.model.initial_state` does for this seed; return the observation."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """The current observation (copies: callers may keep them)."""

    @abc.abstractmethod
    def apply_turns(self, turns: np.ndarray) -> None:
        """Command one heading change (radians, + = left) per agent for the next step."""

    @abc.abstractmethod
    def step(self) -> Observation:
        """Advance one control period and return the new observation."""

    def close(self) -> None:
        """Release resources (physics clients and the like)."""

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def as_seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """A world's reset seed as a SeedSequence (a non-negative int is wrapped)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, (int, np.integer)) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ValueError(f"seed must be a non-negative integer or a SeedSequence, got {seed!r}")
