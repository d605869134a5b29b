"""The weighted Vicsek and DQN baselines (tiny sizes, well under a second each)."""

import math

import numpy as np
import pytest

from pssim.baselines.dqn import (MLP, DQNConfig, DQNController, DQNError, DQNLearner, ReplayBuffer, count_params,
                                 one_hot, train_dqn)
from pssim.baselines.vicsek import VicsekConfigError, VicsekController
from pssim.config import AgentConfig, ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.model import signed_angle
from pssim.rollout import rollout


def _scenario(N=12, **kw):
    return ScenarioConfig(N=N, R0=50.0, target=(300.0, 300.0), steps=50, **kw)


# -- Vicsek -------------------------------------------------------------------------------
def test_vicsek_pure_target_heads_straight_to_target():
    scen = _scenario()
    world = KinematicWorld(scen)
    obs = world.reset(3)
    ctrl = VicsekController(w=1.0, k=3, noise_width_deg=0.0)
    rng = np.random.default_rng(0)
    d0 = np.hypot(*(obs.target[None, :] - obs.positions).T)
    for t in range(5):
        turns, states, actions = ctrl.decide(obs, rng, None)
        world.apply_turns(turns)
        obs = world.step()
        to_target = obs.target[None, :] - obs.positions
        assert np.allclose(signed_angle(obs.headings, to_target), 0.0, atol=1e-9)
    d5 = np.hypot(*(obs.target[None, :] - obs.positions).T)
    assert np.allclose(d0 - d5, 5 * scen.v)  # every step closes exactly v
    assert actions.shape == (scen.N,) and states.min() >= 0 and states.max() <= 8


def test_vicsek_pure_alignment_polarizes():
    scen = ScenarioConfig(N=20, R0=30.0)
    res = rollout(KinematicWorld(scen), VicsekController(w=0.0, k=7, noise_width_deg=0.0), 100, 1)
    assert res.polarization[0] < 0.5
    assert res.polarization[-1] > 0.95


def test_vicsek_clipped_turn_and_noise_seeded():
    scen = _scenario()
    obs = KinematicWorld(scen).reset(0)
    ctrl = VicsekController(w=0.5, k=3, noise_width_deg=20.0, theta_max_deg=35.0)
    t1, _, _ = ctrl.decide(obs, np.random.default_rng(5), None)
    t2, _, _ = ctrl.decide(obs, np.random.default_rng(5), None)
    assert np.array_equal(t1, t2)
    assert np.all(np.abs(t1) <= math.radians(35.0) + 1e-12)
    free, _, _ = VicsekController(w=0.5, k=3, noise_width_deg=0.0).decide(obs, None, None)
    assert np.abs(free).max() > math.radians(35.0)  # random start headings need big turns


def test_vicsek_additive_form_and_validation():
    VicsekController(w=2.0, form="additive")
    for kw in ({"w": 2.0}, {"w": -0.1}, {"form": "x"}, {"noise_width_deg": -1}, {"theta_max_deg": 0}, {"k": 0}):
        with pytest.raises(VicsekConfigError):
            VicsekController(**kw)


# -- DQN ----------------------------------------------------------------------------------
def test_dqn_shapes_and_parameter_count():
    net = MLP((9, 64, 64, 15), np.random.default_rng(0))
    assert net.n_params == count_params(15) == 9 * 64 + 64 + 64 * 64 + 64 + 64 * 15 + 15 == 5775
    assert net.n_params > 5000 > 9 * 15
    x = one_hot(np.array([0, 4, 8]))
    q, acts = net.forward(x, keep=True)
    assert q.shape == (3, 15)
    grads = net.backward(acts, np.ones_like(q))
    assert [g.shape for g in grads] == [p.shape for p in net.params()]


def test_dqn_gradient_check():
    cfg = DQNConfig(hidden=(6, 5), discount=0.7)
    learner = DQNLearner(4, cfg, np.random.default_rng(1))
    learner.target = MLP((9, 6, 5, 4), np.random.default_rng(2))
    rng = np.random.default_rng(3)
    s, a, r, s2 = rng.integers(0, 9, 7), rng.integers(0, 4, 7), rng.normal(size=7), rng.integers(0, 9, 7)
    _, grads = learner.loss_and_grads(s, a, r, s2)
    h = 1e-6
    for p, g in zip(learner.net.params(), grads):
        for idx in list(np.ndindex(p.shape))[:: max(1, p.size // 6)]:
            old = p[idx]
            p[idx] = old + h
            lp, _ = learner.loss_and_grads(s, a, r, s2)
            p[idx] = old - h
            lm, _ = learner.loss_and_grads(s, a, r, s2)
            p[idx] = old
            assert abs((lp - lm) / (2 * h) - g[idx]) < 1e-6 * max(1.0, abs(g[idx]))


def test_dqn_updates_reduce_td_loss():
    cfg = DQNConfig(hidden=(16, 16), lr=3e-3, discount=0.5, target_sync=10_000, grad_clip=0)
    learner = DQNLearner(5, cfg, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    buf = ReplayBuffer(1000)
    s = rng.integers(0, 9, 1000)
    a = rng.integers(0, 5, 1000)
    buf.add(s, a, np.cos(s + a), rng.integers(0, 9, 1000))  # a deterministic reward table
    fixed = buf.sample(np.random.default_rng(2), 256)
    before = learner.loss_and_grads(*fixed)[0]
    for _ in range(300):
        learner.update(*buf.sample(rng, 64))
    after = learner.loss_and_grads(*fixed)[0]
    assert after < 0.3 * before


def test_train_dqn_deterministic_and_controller_roundtrip(tmp_path):
    scen = ScenarioConfig(N=8, R0=30.0, target=(200.0, 0.0))
    agent = AgentConfig(k=3)
    cfg = DQNConfig(episodes=2, steps=30, warmup=32, batch_size=16, target_sync=20)
    c1, log1 = train_dqn(scen, agent, cfg)
    c2, _ = train_dqn(scen, agent, cfg)
    c3, _ = train_dqn(scen, agent, cfg.replace(seed=1))
    assert all(np.array_equal(p, q) for p, q in zip(c1.net.params(), c2.net.params()))
    assert not all(np.array_equal(p, q) for p, q in zip(c1.net.params(), c3.net.params()))
    assert len(log1) == 2 and log1[-1]["updates"] > 0 and np.isfinite(log1[-1]["td_loss"])
    path = c1.save(tmp_path / "dqn.json")
    back = DQNController.load(path)
    assert np.array_equal(back.q_table(), c1.q_table())
    obs = KinematicWorld(scen).reset(0)
    turns, states, actions = back.decide(obs, np.random.default_rng(0), None)
    assert np.array_equal(actions, np.argmax(back.q_table()[states], axis=1))
    soft = DQNController(c1.net, 3, mode="softmax", temperature=0.5)
    assert np.allclose(soft.probabilities().sum(axis=1), 1.0)
    res = rollout(KinematicWorld(scen), soft, 10, 0)
    assert res.action_counts.sum() == 10 * scen.N


def test_dqn_errors(tmp_path):
    with pytest.raises(DQNError):
        DQNConfig(discount=1.0)
    with pytest.raises(DQNError):
        DQNConfig().replace(nope=1)
    bad = tmp_path / "x.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(DQNError):
        DQNController.load(bad)
