"""The README's claims about the shipped default policy (pssim/data/default_policy.json).

It is the 5000-episode protocol's run chosen by its fixed rule (docs/results/protocol). If the
file is replaced, these fail until the README's figures are checked again: the conflict states
turn towards the target, every agent arrives in the paper scenario, late and unaligned at t = 100.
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
    assert info["average_entropy"] == pytest.approx(0.396, abs=0.001)
    assert info["average_certainty"] == pytest.approx(0.882, abs=0.001)
    assert info["deterministic_states"] == [0, 2, 3, 4, 6]
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    assert turns[np.argmax(P[2])] == 35.0 and P[2].max() >= 0.99
    assert turns[np.argmax(P[6])] == -35.0 and P[6].max() >= 0.99
    # the weakness the README states: with the target to the right and the neighbours to the
    # right too, it turns left (+10 deg), and with the target right of an aligned group, straight on
    assert turns[np.argmax(P[0])] == 10.0 and turns[np.argmax(P[3])] == 0.0


def test_it_is_the_protocols_rule_choice():
    import json as _json
    from pathlib import Path

    prov = load_policy(None).provenance
    sel = prov["selection"]
    root = Path(__file__).resolve().parents[1] / "docs" / "results" / "protocol"
    summary = _json.loads((root / "protocol.json").read_text())
    assert sel["run"] == summary["shipped"]["run"] and "median" in sel["rule"]
    assert (sel["runs"], sel["episodes"], sel["reading"]) == (30, 5000, "cos_before")
    assert np.array_equal(load_policy(None).H, load_policy(root / "policies" / f"run_{sel['run']:03d}.json").H)


def test_frozen_rollout_arrives_slowly_and_aligns_late(policy):
    """The paper scenario (N = 50, target (3000, 3000), 10,000 steps): every agent arrives, but
    later than the paper's ~4200 steps, and the group is not aligned by t = 100 (README)."""
    scen = load_preset("paper").scenario
    assert scen.N == 50 and tuple(scen.target) == (3000.0, 3000.0)
    for seed in (0, 1):
        s = rollout(KinematicWorld(scen), policy, 10000, seed).summary()
        assert s["success"], (seed, s["arrived_fraction"])
        assert s["first_arrival"] > 4500, (seed, s["first_arrival"])
        assert s["polarization_aligned"] < 0.85, (seed, s["polarization_aligned"])
