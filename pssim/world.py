"""The one ``World`` interface that the policy, the percept, the metrics and recorders see.

Two implementations: :class:`pssim.kinematic.KinematicWorld` (the paper's point agents) and
``robots.pybullet_world.PyBulletWorld`` (differential-drive robots under physics). "Validate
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
        """Place the group as :func:`initial_state` does for this seed; return the observation."""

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
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, (int, np.integer)) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ValueError(f"seed must be a non-negative integer or a SeedSequence, got {seed!r}")


def initial_state(scenario: ScenarioConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start positions uniform in area in the disc of radius R0 and headings uniform in (-pi, pi].

    With ``scenario.min_separation > 0`` positions are drawn by rejection so that no two are
    closer than that (robots must not start inside each other). Both worlds call this, so
    the same scenario and seed start from the same state.

    Returns:
        positions (N, 2) and unit heading vectors (N, 2), float64.
    """
    n, r0, sep = scenario.N, scenario.R0, scenario.min_separation
    if sep <= 0:
        r = r0 * np.sqrt(rng.random(n))
        phi = rng.uniform(-np.pi, np.pi, n)
        pos = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    else:
        pos = np.empty((n, 2))
        placed = 0
        tries = 0
        while placed < n:
            tries += 1
            if tries > 1000 * n:
                raise ValueError(f"could not place {n} agents {sep:g} apart in radius {r0:g}")
            r = r0 * np.sqrt(rng.random())
            phi = rng.uniform(-np.pi, np.pi)
            p = np.array([r * np.cos(phi), r * np.sin(phi)])
            if placed and np.min(np.sum((pos[:placed] - p) ** 2, axis=1)) < sep * sep:
                continue
            pos[placed] = p
            placed += 1
    ang = np.pi - rng.uniform(0.0, 2 * np.pi, n)  # in (-pi, pi]
    heads = np.column_stack([np.cos(ang), np.sin(ang)])
    return pos, heads


def target_at(scenario: ScenarioConfig, t: int) -> np.ndarray:
    """Target position after t control steps (moves at target_velocity)."""
    tx, ty = scenario.target
    vx, vy = scenario.target_velocity
    return np.array([tx + vx * scenario.dt * t, ty + vy * scenario.dt * t])
