"""The fast path (pssim.fast via pssim.episode and pssim.rollout) against the reference model.

1. Fixed random numbers: both are fed the same start state, uniforms and noise; every
   decision (state and action of every agent at every step) must be identical, positions
   equal to 1e-9 and H to a relative 1e-12 (the model sums the glow with numpy's tensordot
   and distances with hypot, so H may differ in the last bits; the fast path is otherwise
   the same arithmetic).
2. Statistically over seeds with separate random numbers: 137 figures per episode (mean
   reward, final polarization, the 9 x 15 probability table), fast on 30 seeds against the
   model on 30 others; every Welch z must stay below Z_MAX. Power, checked below: the same
   test flags planted bugs (the glow marking the neighbouring action; the distance reward
   halved); with this size it does not see a 5 deg bias of every turn (z about 3.4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pssim.model.episode as model_episode
from pssim.config import AgentConfig, ScenarioConfig
from pssim.episode import episode_seeds, evaluate_episode, train_episode
from pssim.kinematic import KinematicWorld
from pssim.model import FixedRandom, StreamRandom, elongation, polarization, run_episode
from pssim.policy import Policy
from pssim.rollout import rollout

STEPS = 300
Z_MAX = 4.5  # max |z| over 137 figures: Bonferroni alpha ~ 1e-3 under the null


def _fixed_numbers(sc, sigma_rad, seed):
    rng = np.random.default_rng(seed)
    U = rng.random((STEPS, sc.N))
    NZ = rng.normal(0.0, sigma_rad, (STEPS, sc.N, 2)) if sigma_rad > 0 else None
    return U, NZ


@pytest.mark.parametrize("eta,sigma,agg,target_v,readings", [
    (0.5, 0.0, "sum", (0.0, 0.0), {}),    # lazily scaled glow
    (0.3, 0.0, "sum", (0.0, 0.0), {}),    # dense glow
    (0.5, 4.0, "mean", (0.0, 0.0), {}),   # noise, mean aggregation
    (0.2, 4.0, "sum", (0.0, 0.0), {}),
    (0.5, 0.0, "sum", (0.3, -0.2), {}),   # a moving target
    # the calibration study's other readings of the lost equations (issue 9)
    (0.5, 0.0, "sum", (0.0, 0.0), {"distance_reward": "sign"}),
    (0.5, 0.0, "sum", (0.3, -0.2), {"cosine_heading": "before"}),
    (0.3, 0.0, "mean", (0.0, 0.0), {"gamma_per": "episode", "gamma": 0.01}),
    (0.5, 4.0, "sum", (0.0, 0.0), {"distance_reward": "sign", "cosine_heading": "before", "gamma": 0.0}),
])
def test_identical_decisions_on_fixed_random_numbers(eta, sigma, agg, target_v, readings):
    ag = AgentConfig(eta=eta, sigma_deg=sigma, reward_aggregation=agg, **readings)
    sc = ScenarioConfig(N=20, steps=STEPS, R0=30.0, target=(80.0, 60.0), target_velocity=target_v)
    U, NZ = _fixed_numbers(sc, ag.sigma_rad, 4)
    H0 = np.random.default_rng(1).uniform(0.5, 2.0, (9, ag.m))  # a non-uniform start
    H_fast, H_ref = H0.copy(), H0.copy()
    init = np.random.SeedSequence(77)
    fast = train_episode(H_fast, ag, sc, (init, None, None), random_numbers=(U, NZ), trace=True)
    ref = run_episode(KinematicWorld(sc), H_ref, ag, FixedRandom(init, U, NZ), trace=True)
    assert np.array_equal(fast.trace["states"], ref.trace["states"])
    assert np.array_equal(fast.trace["actions"], ref.trace["actions"])
    assert np.allclose(fast.trace["positions"], ref.trace["positions"], rtol=0, atol=1e-9)
    assert np.allclose(H_fast, H_ref, rtol=1e-12, atol=0)
    assert not np.allclose(H_fast, H0)  # it learned something
    assert fast.mean_reward == pytest.approx(ref.mean_reward, rel=1e-12)
    assert np.array_equal(fast.state_counts, ref.state_counts)


def test_stream_random_numbers_are_the_fast_paths():
    """Seeded runs: the model's StreamRandom draws what the fast path draws (same decisions)."""
    ag = AgentConfig(sigma_deg=3.0)
    sc = ScenarioConfig(N=20, steps=200)
    H1, H2 = np.ones((9, 15)), np.ones((9, 15))
    a = train_episode(H1, ag, sc, episode_seeds(11, 2, 3), trace=True)
    b = run_episode(KinematicWorld(sc), H2, ag, StreamRandom(episode_seeds(11, 2, 3), sc.N, ag.sigma_rad), trace=True)
    assert np.array_equal(a.trace["actions"], b.trace["actions"])
    assert np.allclose(H1, H2, rtol=1e-12)


@pytest.mark.parametrize("sigma", [0.0, 4.0])
def test_frozen_rollout_and_fused_frozen_episode_agree(sigma):
    ag = AgentConfig(sigma_deg=sigma)
    sc = ScenarioConfig(N=20, steps=200)
    H = np.random.default_rng(2).uniform(0.1, 3.0, (9, 15))
    e = evaluate_episode(H, ag, sc, np.random.SeedSequence(7), trace=True)
    res = rollout(KinematicWorld(sc), Policy.from_agent_config(ag, H=H), seed=np.random.SeedSequence(7),
                  sigma_deg=sigma, record_positions_every=1)
    assert np.allclose(res.positions[1:], e.trace["positions"], rtol=0, atol=1e-9)
    assert np.array_equal(res.state_counts, e.state_counts)
    assert np.array_equal(res.action_counts, e.action_counts)


def test_rollout_metrics_equal_the_model():
    """rollout's per-step polarization and elongation (pssim.fast.measure) are the model's."""
    ag = AgentConfig()
    sc = ScenarioConfig(N=30, steps=150, R0=40.0, target=(200.0, 0.0), arrival_radius=30.0)
    H = np.random.default_rng(3).uniform(0.1, 3.0, (9, 15))
    res = rollout(KinematicWorld(sc), Policy.from_agent_config(ag, H=H), seed=5, record_positions_every=1)
    P, Hd = res.positions, res.headings
    pol = [polarization(h) for h in Hd]
    c = P.mean(axis=1)
    elo = [elongation(P[0], Hd[0].mean(axis=0))]
    elo += [elongation(P[i], c[i] - c[i - 1]) for i in range(1, len(P))]
    assert np.allclose(res.polarization, pol, rtol=1e-12, atol=1e-12)
    assert np.allclose(res.elongation, elo, rtol=1e-9)
    dist = np.hypot(*(np.array(sc.target)[None, :] - c).T)
    assert np.allclose(res.centroid_distance, dist, rtol=1e-12)
    path = np.hypot(*np.diff(P, axis=0).transpose(2, 0, 1)).sum(axis=0)
    assert np.allclose(res.path_length, path, rtol=1e-12)


# -- statistical agreement over seeds -----------------------------------------------------------
SC_STAT = ScenarioConfig(N=20, steps=300)


def _figures(H, rec):
    P = H / H.sum(axis=1, keepdims=True)
    return np.concatenate([[rec.mean_reward, rec.final_polarization], P.ravel()])


def _fast_figures(seeds):
    out = []
    for s in seeds:
        H = np.ones((9, 15))
        out.append(_figures(H, train_episode(H, AgentConfig(), SC_STAT, episode_seeds(s, 0, 0))))
    return np.array(out)


def _model_figures(seeds):
    out = []
    for s in seeds:
        H = np.ones((9, 15))
        rec = run_episode(KinematicWorld(SC_STAT), H, AgentConfig(), StreamRandom(episode_seeds(s, 0, 0), 20, 0.0))
        out.append(_figures(H, rec))
    return np.array(out)


def _max_z(a, b):
    se = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
    diff = np.abs(a.mean(axis=0) - b.mean(axis=0))
    return float(np.max(np.where(se > 0, diff / np.where(se > 0, se, 1.0), np.where(diff > 0, np.inf, 0.0))))


@pytest.fixture(scope="module")
def fast_figures():
    return _fast_figures(range(30))


def test_fast_and_model_agree_in_distribution_over_seeds(fast_figures):
    assert _max_z(fast_figures, _model_figures(range(1000, 1030))) < Z_MAX


@pytest.mark.parametrize("bug", ["glow marks the next action", "distance reward halved"])
def test_the_statistical_check_sees_planted_bugs(fast_figures, monkeypatch, bug):
    if bug == "glow marks the next action":
        orig = model_episode.glow_update
        monkeypatch.setattr(model_episode, "glow_update", lambda G, s, a, eta: orig(G, s, np.minimum(a + 1, 14), eta))
    else:
        orig = model_episode.agent_rewards
        monkeypatch.setattr(model_episode, "agent_rewards", lambda agent, old, new, step: orig(agent, old, new, 2 * step))
    assert _max_z(fast_figures, _model_figures(range(1000, 1030))) > Z_MAX


def test_deterministic_policy_turns_match_between_worlds():
    """A hand-set rule (always the largest left turn) turns every agent by theta_max in both."""
    ag = AgentConfig()
    sc = ScenarioConfig(N=10, steps=5)
    H = np.full((9, 15), 1e-3)
    H[:, 14] = 1.0e9
    e = evaluate_episode(H, ag, sc, 3, trace=True)
    assert np.all(e.trace["actions"] == 14)
    h0 = e.trace["headings"][0]
    h1 = e.trace["headings"][1]
    turn = np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], (h0 * h1).sum(axis=1))
    assert np.allclose(turn, math.radians(35.0))
