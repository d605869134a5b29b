"""A conformance checker of the :class:`~pssim.world.World` interface, run on every world.

Like Gymnasium's env checker: :func:`check_world` builds fresh worlds with a factory and checks
shapes and types, unit headings, the start state of :func:`~pssim.model.initial_state`,
same-seed determinism of ``reset`` and ``step`` (bit for bit), that ``observe`` returns copies,
that the step counter advances, the turn sign convention (+ = left / counter-clockwise), and
that a wrong number of turns is refused. It imports nothing but the core.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .model import initial_state
from .world import Observation, World


class WorldCheckError(AssertionError):
    """A world breaks the interface contract (the message says how)."""


def _fail(msg: str) -> None:
    raise WorldCheckError(msg)


def _check_obs(obs: Observation, n: int, t: int, where: str) -> None:
    if not isinstance(obs, Observation):
        _fail(f"{where}: returned {type(obs).__name__}, not an Observation")
    if obs.t != t:
        _fail(f"{where}: t = {obs.t}, expected {t}")
    for name, shape in (("positions", (n, 2)), ("headings", (n, 2)), ("speeds", (n,)), ("target", (2,))):
        arr = getattr(obs, name)
        if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != np.float64:
            _fail(f"{where}: {name} must be a float64 array of shape {shape}, got "
                  f"{getattr(arr, 'dtype', type(arr))} {getattr(arr, 'shape', '')}")
        if not np.all(np.isfinite(arr)):
            _fail(f"{where}: {name} holds non-finite values")
    norms = np.hypot(obs.headings[:, 0], obs.headings[:, 1])
    if np.max(np.abs(norms - 1.0)) > 1e-9:
        _fail(f"{where}: headings are not unit vectors (norms {norms.min():.6g}..{norms.max():.6g})")


def _same(a: Observation, b: Observation) -> bool:
    return (a.t == b.t and np.array_equal(a.positions, b.positions) and np.array_equal(a.headings, b.headings)
            and np.array_equal(a.speeds, b.speeds) and np.array_equal(a.target, b.target))


def _run(world: World, seed: int, turns: np.ndarray) -> list[Observation]:
    out = [world.reset(seed)]
    for row in turns:
        world.apply_turns(row)
        out.append(world.step())
    return out


def check_world(make_world: Callable[[], World], *, seed: int = 0, steps: int = 5, turn: float = 0.05,
                start_atol: float = 1e-6) -> None:
    """Check the World contract on worlds built by ``make_world()``; raise WorldCheckError if broken.

    Args:
        make_world: builds a fresh world (each call a new one; they are closed here).
        seed: the seed used; seed + 1 must give a different start.
        steps: control steps in the determinism runs.
        turn: a small turn (radians) that the world can make in one step (sign check).
        start_atol: how close reset positions must be to :func:`initial_state`'s.
    """
    a, b = make_world(), make_world()
    try:
        n = a.n_agents
        if n != a.scenario.N:
            _fail(f"n_agents = {n} but scenario.N = {a.scenario.N}")
        rng = np.random.default_rng(seed + 12345)
        turns = rng.uniform(-turn, turn, (steps, n))
        obs0 = a.reset(seed)
        _check_obs(obs0, n, 0, "reset")
        pos, heads = initial_state(a.scenario, np.random.default_rng(np.random.SeedSequence(seed)))
        if not np.allclose(obs0.positions, pos, atol=start_atol, rtol=0):
            _fail(f"reset({seed}) does not start at initial_state()'s positions "
                  f"(max error {np.abs(obs0.positions - pos).max():.3g})")
        if not np.allclose(obs0.headings, heads, atol=max(start_atol, 1e-9), rtol=0):
            _fail(f"reset({seed}) does not start with initial_state()'s headings")
        # observe returns copies
        o1 = a.observe()
        o1.positions[:] = 1e9
        o1.headings[:] = 0.0
        if not _same(a.observe(), obs0):
            _fail("observe() returned arrays that alias the world's state (must be copies)")
        # determinism: two worlds, and one world reset twice
        ra = _run(a, seed, turns)
        rb = _run(b, seed, turns)
        ra2 = _run(a, seed, turns)
        for i, (x, y, z) in enumerate(zip(ra, rb, ra2)):
            _check_obs(x, n, i, f"step {i}")
            if not _same(x, y):
                _fail(f"two worlds with seed {seed} and the same turns differ at step {i}")
            if not _same(x, z):
                _fail(f"reset({seed}) twice on one world and the same turns differ at step {i}")
        other = a.reset(seed + 1)
        if np.array_equal(other.positions, obs0.positions):
            _fail(f"seeds {seed} and {seed + 1} give the same start positions")
        # sign convention: + = left (counter-clockwise)
        for sign, label in ((1.0, "positive (left)"), (-1.0, "negative (right)")):
            h0 = a.reset(seed).headings
            a.apply_turns(np.full(n, sign * turn))
            h1 = a.step().headings
            cross = h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0]
            if not np.all(np.sign(cross) == sign):
                bad = int(np.argmax(np.sign(cross) != sign))
                _fail(f"a {label} turn turned agent {bad} the other way (cross product {cross[bad]:.3g})")
        # wrong shape is refused
        try:
            a.apply_turns(np.zeros(n + 1))
        except ValueError:
            pass
        else:
            _fail("apply_turns accepted the wrong number of turns (must raise ValueError)")
    finally:
        a.close()
        b.close()
