"""Policy.actions: the compiled draw equals the reference model's sample_actions."""

from __future__ import annotations

import numpy as np
import pytest

from pssim.model import sample_actions
from pssim.policy import Policy, PolicyError, load_policy


@pytest.mark.parametrize("m", [1, 2, 7, 15, 17])
def test_actions_equal_the_reference_draw(m):
    rng = np.random.default_rng(m)
    H = rng.exponential(1.0, (9, m)) * rng.choice([1e-3, 1.0, 1e4], (9, m))
    pol = Policy(H)
    for n in (1, 9, 1000):
        states = rng.integers(0, 9, n)
        u = rng.random(n)
        u[:1] = 0.0
        assert np.array_equal(pol.actions(states, u), sample_actions(pol.H, states, u))
    shipped = load_policy()
    s, u = rng.integers(0, 9, 500), rng.random(500)
    assert np.array_equal(shipped.actions(s, u), sample_actions(shipped.H, s, u))


@pytest.mark.parametrize("states, u, match", [
    (np.array([0, 9]), np.zeros(2), "0..8"),
    (np.array([-1, 0]), np.zeros(2), "0..8"),
    (np.array([0.5, 1.0]), np.zeros(2), "integer"),
    (np.zeros((2, 2), dtype=int), np.zeros(4), "1-d"),
    (np.array([0, 1]), np.zeros(3), "one uniform per state"),
])
def test_bad_arrays_are_one_policy_error(states, u, match):
    with pytest.raises(PolicyError, match=match):
        Policy.uniform().actions(states, u)
