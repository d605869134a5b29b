"""The README's claims about the shipped default policy (pssim/data/default_policy.json).

It is the run chosen by the protocol's fixed rule from the 30-run protocol of the reproduction
search's best reading (search trial 21; docs/results/search21_protocol_1500). If the file is
replaced, these fail until the README's figures are checked again: the conflict states turn
towards the target, every agent arrives in the paper scenario near the paper's step 4200,
aligned by t = 100, and the group mostly keeps a common heading after arrival.
"""

import json

import numpy as np
import pytest

from pssim.config import load_preset
from pssim.interpret import inspect_policy
from pssim.kinematic import KinematicWorld
from pssim.model import action_turns_deg
from pssim.policy import default_policy_path, load_policy
from pssim.rollout import rollout


@pytest.fixture(scope="module")
def policy():
    return load_policy(None)


def test_the_file_is_the_documented_one(policy):
    data = json.loads(default_policy_path().read_text())
    assert data["format"] == "pssim-policy"
    assert (policy.m, policy.k) == (15, 8)
    assert policy.dtheta_deg == pytest.approx(8.2697, abs=1e-4) and policy.theta_th_deg == pytest.approx(21.7276, abs=1e-4)
    assert np.array(data["H"]).shape == (9, 15)


@pytest.mark.parametrize("state, towards_target", [(2, "left"), (6, "right")])
def test_conflict_states_put_most_probability_on_turns_towards_the_target(policy, state, towards_target):
    # state 2: neighbours right, target left -> positive (left) turns; state 6: the mirror image
    P = policy.probabilities()[state]
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    left, right = P[turns > 0].sum(), P[turns < 0].sum()
    toward, away = (left, right) if towards_target == "left" else (right, left)
    # state 2: 0.62 towards the target, 0.36 straight on; state 6: 0.66 towards it, 0.34 away
    assert toward > 0.6 and toward > 1.9 * away, (state, left, right)
    best = turns[np.argmax(P)]
    assert (best > 0) if towards_target == "left" else (best < 0)


def test_inspect_says_both_conflict_states_follow_the_target(policy):
    info = inspect_policy(policy)
    assert info["conflicts"] == {"2": "target", "6": "target"}


def test_readme_table_figures(policy):
    info = inspect_policy(policy)
    assert info["average_entropy"] == pytest.approx(0.609, abs=0.001)
    assert info["average_certainty"] == pytest.approx(0.759, abs=0.001)
    assert info["deterministic_states"] == [1, 5, 8]
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    # the conflict states turn 4 dtheta (33 deg) towards the target, not the paper's 2 dtheta
    assert turns[np.argmax(P[2])] == pytest.approx(4 * policy.dtheta_deg) and P[2].max() == pytest.approx(0.552, abs=0.001)
    assert turns[np.argmax(P[6])] == pytest.approx(-5 * policy.dtheta_deg) and P[6].max() == pytest.approx(0.381, abs=0.001)
    # the oddities the README states: target ahead with the neighbours to the right, it turns
    # left by one dtheta (p 1); an aligned group with the target ahead drifts right by one dtheta
    assert turns[np.argmax(P[1])] == pytest.approx(policy.dtheta_deg) and P[1].max() >= 0.99
    assert turns[np.argmax(P[4])] == pytest.approx(-policy.dtheta_deg)


def test_it_is_the_protocols_rule_choice():
    import json as _json
    from pathlib import Path

    prov = load_policy(None).provenance
    sel = prov["selection"]
    root = Path(__file__).resolve().parents[1] / "docs" / "results" / "search21_protocol_1500"
    summary = _json.loads((root / "protocol.json").read_text())
    assert sel["run"] == summary["shipped"]["run"] and "median" in sel["rule"]
    assert (sel["runs"], sel["episodes"]) == (30, 1500) and sel["reading"].startswith("search trial 21")
    assert np.array_equal(load_policy(None).H, load_policy(root / "policies" / f"run_{sel['run']:03d}.json").H)


def test_frozen_rollout_arrives_on_time_aligned_and_keeps_a_heading(policy):
    """The paper scenario (N = 50, target (3000, 3000), 10,000 steps): every agent arrives, the
    first near the paper's ~4200 steps, the group aligned by t = 100 (README); on seed 1 the
    group circles with one heading after arrival (polarization 0.99), on seed 0 it does not."""
    scen = load_preset("paper").scenario
    assert scen.N == 50 and tuple(scen.target) == (3000.0, 3000.0)
    after = []
    for seed in (0, 1):
        s = rollout(KinematicWorld(scen), policy, 10000, seed).summary()
        assert s["success"], (seed, s["arrived_fraction"])
        assert 3900 < s["first_arrival"] < 4300, (seed, s["first_arrival"])
        assert s["polarization_aligned"] > 0.95, (seed, s["polarization_aligned"])
        after.append(s["polarization_after_arrival"])
    assert after[0] < 0.3 and after[1] > 0.95, after
