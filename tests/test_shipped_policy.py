"""The README's claims about the shipped default policy (pssim/data/default_policy.json).

If the file is retrained or replaced, these fail until the README's figures are checked
again: the conflict states turn towards the target, the group aligns by t = 100 and every
agent arrives.
"""

import json

import numpy as np
import pytest

from pssim.config import load_preset
from pssim.interpret import inspect_policy
from pssim.kinematic import KinematicWorld
from pssim.policy import action_turns_deg, default_policy_path, load_policy
from pssim.rollout import rollout


@pytest.fixture(scope="module")
def policy():
    return load_policy(None)


def test_the_file_is_the_documented_one(policy):
    data = json.loads(default_policy_path().read_text())
    assert data["format"] == "pssim-policy"
    assert (policy.m, policy.k, policy.dtheta_deg, policy.theta_th_deg) == (15, 7, 5.0, 10.0)
    assert np.array(data["H"]).shape == (9, 15)


@pytest.mark.parametrize("state, towards_target", [(2, "left"), (6, "right")])
def test_conflict_states_put_most_probability_on_turns_towards_the_target(policy, state, towards_target):
    # state 2: neighbours right, target left -> positive (left) turns; state 6: the mirror image
    P = policy.probabilities()[state]
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    left, right = P[turns > 0].sum(), P[turns < 0].sum()
    toward, away = (left, right) if towards_target == "left" else (right, left)
    assert toward > 0.75 and toward > 4 * away, (state, left, right)
    best = turns[np.argmax(P)]
    assert (best > 0) if towards_target == "left" else (best < 0)


def test_inspect_says_both_conflict_states_follow_the_target(policy):
    info = inspect_policy(policy)
    assert info["conflicts"] == {"2": "target", "6": "target"}


def test_readme_table_figures(policy):
    info = inspect_policy(policy)
    assert info["average_entropy"] == pytest.approx(0.567, abs=0.001)
    assert info["average_certainty"] == pytest.approx(0.786, abs=0.001)
    assert info["deterministic_states"] == [0, 3, 6]
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    top2 = np.argsort(-P[2])[:2]
    assert list(turns[top2]) == [15.0, 30.0] and P[2, top2[0]] == pytest.approx(0.44, abs=0.01)
    assert turns[np.argmax(P[6])] == -35.0 and P[6].max() >= 0.995


def test_frozen_rollout_aligns_and_arrives(policy):
    """The paper scenario (N = 50, R0 = 300) with the target at (1000, 1000): all arrive within 2000 steps."""
    scen = load_preset("paper").replace(scenario={"target": [1000.0, 1000.0]}).scenario
    assert scen.N == 50
    for seed in (0, 1):
        s = rollout(KinematicWorld(scen), policy, 2000, seed).summary()
        assert s["success"], (seed, s["arrived_fraction"])
        assert s["last_arrival"] < 2000
        assert s["polarization_aligned"] >= 0.95, (seed, s["polarization_aligned"])
