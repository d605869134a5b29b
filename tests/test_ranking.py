"""The rule that picked the shipped policy (evaluation.evaluate.RANK_RULE), clause by clause.

Each test pits two synthetic candidates against each other: one wins on the clause under
test and loses on every later clause, so ranking by any later clause, or dropping the
clause, or reversing it, puts them in the wrong order. Both input orders are tried, so
a stable sort cannot pass by accident.
"""

import numpy as np
import pytest

from evaluation.evaluate import ALIGNED_AT_100, RANK_RULE, order_candidates, rank_key, rank_policies
from pssim.config import ScenarioConfig
from pssim.policy import Policy, target_seeking_H


def cand(name, success=1.0, pol=0.98, c2="target", c6="target", elo=2.0, **kw):
    return {"policy": name, "success_rate": success, "polarization_aligned": pol, "conflict_2": c2,
            "conflict_6": c6, "elongation_steady": elo, "polarization_steady": 0.0, **kw}


def first(a, b):
    """The winner, checked in both input orders."""
    w1, w2 = order_candidates([a, b])[0], order_candidates([b, a])[0]
    assert w1 is w2, "order depends on the input order"
    return w1["policy"]


def test_success_rate_comes_first():
    # B is better on every later clause, but not every agent arrived in all its seeds
    a = cand("A", success=1.0, pol=0.5, c2="neighbours", c6="neighbours", elo=1.0)
    b = cand("B", success=0.67, pol=0.99, elo=9.0)
    assert first(a, b) == "A"


def test_then_alignment_at_t100():
    a = cand("A", pol=ALIGNED_AT_100, c2="neighbours", c6="straight", elo=1.0)  # exactly at the threshold counts
    b = cand("B", pol=ALIGNED_AT_100 - 0.001, elo=9.0)
    assert first(a, b) == "A"


def test_alignment_is_a_threshold_not_a_ranking():
    # both aligned: the higher polarization does not win by itself, the longer group does
    a = cand("A", pol=0.951, elo=3.0)
    b = cand("B", pol=0.999, elo=2.0)
    assert first(a, b) == "A"


@pytest.mark.parametrize("c2, c6", [("neighbours", "target"), ("target", "neighbours"), ("straight", "straight"),
                                    ("undecided", "target")])
def test_then_both_conflict_states_towards_the_target(c2, c6):
    a = cand("A", elo=1.0, pol=0.96)
    b = cand("B", c2=c2, c6=c6, elo=9.0, pol=0.99)
    assert first(a, b) == "A"


def test_then_the_longest_steady_group():
    a = cand("A", elo=3.0, pol=0.96)
    b = cand("B", elo=2.9, pol=0.99)
    assert first(a, b) == "A"


def test_steady_not_peak_elongation():
    a = cand("A", elo=3.0, elongation_peak=4.0)
    b = cand("B", elo=2.0, elongation_peak=12.0)
    assert first(a, b) == "A"


def test_ties_are_broken_by_polarization_at_t100():
    a = cand("A", elo=2.0, pol=0.99, polarization_steady=0.1)
    b = cand("B", elo=2.0, pol=0.96, polarization_steady=0.9)
    assert first(a, b) == "A"


def test_missing_figures_rank_last_within_their_group():
    a = cand("A", elo=0.5)
    b = cand("B", elo=None)
    assert first(a, b) == "A"
    assert not rank_key(cand("C", pol=None))[1]  # no polarization figure: not aligned


def test_a_full_ordering():
    rows = [cand("not aligned", pol=0.9, elo=9.0), cand("no success", success=0.5, elo=9.0),
            cand("winner", elo=3.0), cand("compact", elo=1.5), cand("neighbours first", c6="neighbours", elo=9.0)]
    for perm in ([0, 1, 2, 3, 4], [4, 3, 2, 1, 0], [2, 0, 4, 1, 3]):
        got = [r["policy"] for r in order_candidates([rows[i] for i in perm])]
        assert got == ["winner", "compact", "neighbours first", "not aligned", "no success"]


def test_rule_text_names_every_clause():
    for word in ("success", "0.95", "conflict", "steady", "ties"):
        assert word in RANK_RULE


def test_rank_policies_orders_real_rollouts_by_the_rule(tmp_path):
    """End to end: a target seeker that arrives outranks a uniform policy that does not."""
    seeker = Policy(target_seeking_H(), k=3, provenance={"run": 0, "episodes": 1})
    uniform = Policy(np.ones((9, 15)), k=3, provenance={"run": 1, "episodes": 1})
    paths = [uniform.save(tmp_path / "uniform.json"), seeker.save(tmp_path / "seeker.json")]
    scen = ScenarioConfig(N=6, R0=10.0, target=(60.0, 0.0), arrival_radius=10.0)
    res = rank_policies(paths, scen, 2, 150, tmp_path / "rank", progress=False, base=tmp_path)
    names = [r["policy"] for r in res["ranking"]]
    assert names == ["seeker.json", "uniform.json"]
    assert res["ranking"][0]["success_rate"] == 1.0 > res["ranking"][1]["success_rate"]
    assert [r["rank"] for r in res["ranking"]] == [1, 2]
    keys = [rank_key(r) for r in res["ranking"]]
    assert keys == sorted(keys, reverse=True)
