"""Slow: a short training at the paper preset learns the paper's qualitative result.

Run with ``python -m pytest -m slow``. About a minute on one core.
"""
import pytest

from evaluation.evaluate import aggregate
from pssim.config import load_preset
from pssim.interpret import inspect_policy
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy
from pssim.rollout import rollout
from pssim.training import train


@pytest.mark.slow
def test_paper_preset_learns_alignment_and_target_priority(tmp_path):
    cfg = load_preset("paper").replace(training={"runs": 1, "episodes": 250, "seed": 11, "snapshots": []})
    train(cfg, tmp_path / "t", progress=False)
    pol = Policy.load(tmp_path / "t" / "run_000" / "policy.json")
    info = inspect_policy(pol)
    assert info["average_entropy"] < 1.2  # far below ln 15 = 2.71
    results = [rollout(KinematicWorld(cfg.scenario), pol, 6000, seed=s) for s in range(2)]
    agg = aggregate(results)
    assert agg["success_rate"] == 1.0
    assert agg["polarization_aligned"]["mean"] > 0.9
    # target priority in at least one conflict state; both states followed the target in only some
    # runs after 250 episodes (docs/default_policy_ranking.csv), so that is not asserted
    assert "target" in info["conflicts"].values(), info["conflicts"]
