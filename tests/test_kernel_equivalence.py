"""The fused numba kernel and the interface path (KinematicWorld + pssim.learning + percept,
driven step by step through the World API) give identical trajectories and H."""

from __future__ import annotations

import numpy as np
import pytest

from pssim import kernels as K
from pssim.config import AgentConfig, ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.learning import episode_seeds, interface_train_episode
from pssim.policy import Policy
from pssim.rollout import rollout

STEPS = 300


@pytest.mark.parametrize("eta,sigma,agg", [
    (0.5, 0.0, "sum"),   # lazy glow
    (0.3, 0.0, "sum"),   # dense glow
    (0.5, 4.0, "mean"),  # noise, mean aggregation
    (0.2, 4.0, "sum"),
    (0.3, 0.0, "mean"),
])
def test_training_episode_identical(eta, sigma, agg):
    ag = AgentConfig(eta=eta, sigma_deg=sigma, reward_aggregation=agg)
    sc = ScenarioConfig(N=20, steps=STEPS)
    H0 = np.random.default_rng(1).uniform(0.5, 2.0, (9, ag.m))  # a non-uniform start
    H1 = H0.copy()
    r1 = K.train_episode(H1, ag, sc, episode_seeds(11, 2, 3), trace=True)
    pol = Policy.from_agent_config(ag, H=H0.copy())
    trace = []
    stats = interface_train_episode(KinematicWorld(sc), pol, ag, episode_seeds(11, 2, 3), trace=trace)
    P = np.array([p for p, _ in trace])
    Hd = np.array([h for _, h in trace])
    assert np.array_equal(P, r1["trace_positions"])
    assert np.array_equal(Hd, r1["trace_headings"])
    assert np.array_equal(pol.H, H1)
    assert r1["mean_reward"] == pytest.approx(stats.mean_reward, rel=1e-12, abs=1e-12)
    assert r1["final_polarization"] == pytest.approx(stats.final_polarization, rel=1e-12)


def test_seed_sequence_form_equals_tuple_form():
    ag = AgentConfig()
    sc = ScenarioConfig(N=20, steps=50)
    H1 = np.ones((9, 15))
    H2 = np.ones((9, 15))
    K.train_episode(H1, ag, sc, np.random.SeedSequence([5, 0, 1]))
    K.train_episode(H2, ag, sc, episode_seeds(5, 0, 1))
    assert np.array_equal(H1, H2)


@pytest.mark.parametrize("sigma", [0.0, 4.0])
def test_frozen_evaluation_identical_to_rollout(sigma):
    ag = AgentConfig(sigma_deg=sigma)
    sc = ScenarioConfig(N=20, steps=200)
    H = np.random.default_rng(2).uniform(0.1, 3.0, (9, 15))
    e = K.evaluate_episode(H, ag, sc, np.random.SeedSequence(7), trace=True)
    res = rollout(KinematicWorld(sc), Policy.from_agent_config(ag, H=H), seed=np.random.SeedSequence(7),
                  sigma_deg=sigma, record_positions_every=1)
    assert np.array_equal(res.positions[1:], e["trace_positions"])
    assert np.array_equal(res.headings[1:], e["trace_headings"])
    assert np.array_equal(res.state_counts, e["state_counts"])
    assert np.array_equal(res.action_counts, e["action_counts"])
