"""Each equation of the reference model (pssim.model, docs/model.md) against hand-computed cases."""
import math

import numpy as np
import pytest

from pssim.config import AgentConfig, ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.model import (aligned_box, average_certainty, average_entropy, bin_angle, bin_vectors, elongation,
                         glow_update, h_update, knn_indices, percept_states, polarization, rewards, row_entropies,
                         sample_actions, wrap_angle)

TH = math.radians(10.0)


def test_bin_angle_threshold():
    eps = 1e-9
    got = bin_angle([-TH - eps, -TH, -TH + eps, 0.0, TH - eps, TH, TH + eps, 3.0, -3.0], TH)
    assert got.tolist() == [0, 1, 1, 1, 1, 1, 2, 2, 0]


def test_wrap():
    assert np.allclose(wrap_angle(np.array([3 * np.pi / 2, -3 * np.pi / 2, np.pi, -np.pi])),
                       [-np.pi / 2, np.pi / 2, np.pi, np.pi])


def _single(h_ang, nbr_ang, target_dir_ang, k=1):
    """Agent 0 at the origin with heading h_ang; one neighbour nearby heading nbr_ang."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [50.0, 50.0]])
    heads = np.array([[math.cos(a), math.sin(a)] for a in (h_ang, nbr_ang, 0.0)])
    target = 1000 * np.array([math.cos(target_dir_ang), math.sin(target_dir_ang)])
    return percept_states(pos, heads, target, k, TH)[0]


@pytest.mark.parametrize("dn,dt,state", [
    (-0.5, 0.0, 3 * 0 + 1),   # neighbours right, target ahead -> 1
    (-0.5, 0.5, 2),           # neighbours right, target left -> conflict state 2
    (0.5, -0.5, 6),           # neighbours left, target right -> conflict state 6
    (0.0, 0.0, 4),
    (0.5, 0.5, 8),
    (0.05, -0.05, 4),         # within +-10 degrees: aligned
    (0.2, -0.2, 6),           # beyond 10 degrees
])
def test_state_index(dn, dt, state):
    h = 0.3
    assert _single(h, h + dn, h + dt) == state


def test_percept_threshold_vs_angles():
    # just inside and just outside the threshold for the target cue
    assert _single(0.0, 0.0, TH - 1e-7) % 3 == 1
    assert _single(0.0, 0.0, TH + 1e-7) % 3 == 2
    assert _single(0.0, 0.0, -TH - 1e-7) % 3 == 0


def test_knn_ties_lower_index():
    pos = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [5, 5]], dtype=float)
    nb = knn_indices(pos, 2)
    assert nb[0].tolist() == [1, 2]  # 1, 2, 3 tie at distance 1: lowest two indices
    assert nb[4].tolist() == [1, 3]


def test_sampling_cumulative():
    H = np.array([[1.0, 2.0, 1.0]] * 9)
    s = np.zeros(6, dtype=np.int64)
    u = np.array([0.0, 0.2499, 0.25, 0.7499, 0.75, 0.99999])
    assert sample_actions(H, s, u).tolist() == [0, 0, 1, 1, 2, 2]


def _learn(G, H, s, act, R, eta=0.5, gamma=0.1, h_min=1e-3, agg="sum"):
    G = glow_update(G, s, act, eta)
    return G, h_update(H, G, R, gamma, h_min, agg)


def test_glow_decay_and_h_update():
    H = np.ones((9, 3))
    G = np.zeros((2, 9, 3))
    s = np.array([0, 0])
    act = np.array([1, 2])
    G, H = _learn(G, H, s, act, np.array([1.0, -0.5]))
    # glow: agent 0 has g[0,1]=1, agent 1 has g[0,2]=1; damping of ones is zero
    assert H[0].tolist() == [1.0, 2.0, 0.5]
    G, H = _learn(G, H, s, act, np.array([0.0, 0.0]))
    # H <- H - 0.1 (H - 1): 2 -> 1.9, 0.5 -> 0.55 ; glow now 0.5 + 1 on the same entries (no reward)
    assert np.allclose(H[0], [1.0, 1.9, 0.55])
    assert np.allclose(G[0, 0], [0, 1.5, 0]) and np.allclose(G[1, 0], [0, 0, 1.5])
    # the reward weights the whole glow: 0.5 * 1.5 = 0.75 on top of the damped 1.9
    G2, H2 = _learn(G, H, s, act, np.array([0.5, 0.0]))
    assert H2[0, 1] == pytest.approx(1.9 - 0.1 * 0.9 + 0.5 * (0.5 * 1.5 + 1))
    # a large negative reward hits the floor
    G, H = _learn(G, H, s, act, np.array([-100.0, 0.0]))
    assert H[0, 1] == pytest.approx(1e-3)


def test_mean_aggregation_divides_by_n():
    for agg, expect in (("sum", 3.0), ("mean", 2.0)):
        _, H = _learn(np.zeros((2, 9, 3)), np.ones((9, 3)), np.array([0, 0]), np.array([1, 1]), np.array([1.0, 1.0]),
                      gamma=0.0, agg=agg)
        assert H[0, 1] == expect
    with pytest.raises(ValueError):
        h_update(np.ones((9, 3)), np.zeros((2, 9, 3)), np.zeros(2), 0.0, 1e-3, "max")


def test_reward_components():
    tgt = np.array([10.0, 0.0])
    prev_p = np.array([[0.0, 0.0], [0.0, 0.0]])
    new_p = np.array([[1.0, 0.0], [0.0, 1.0]])
    heads = np.array([[1.0, 0.0], [0.0, 1.0]])
    R = rewards(prev_p, tgt, new_p, heads, tgt, 0.5, 0.5, 1.0)
    assert R[0] == pytest.approx(0.5 * 1.0 + 0.5 * 1.0)
    d1 = math.hypot(10, 1)
    assert R[1] == pytest.approx(0.5 * (10 - d1) + 0.5 * (-1 * 1 / d1))
    # the distance term is per step length; on the target the cosine term is 0
    R = rewards(np.array([[0.0, -1.0]]), np.array([0.0, 1.0]), np.array([[0.0, 1.0]]), np.array([[0.0, 1.0]]),
                np.array([0.0, 1.0]), 0.0, 1.0, 2.0)
    assert R[0] == 0.0
    R = rewards(np.array([[0.0, 0.0]]), np.array([0.0, 10.0]), np.array([[0.0, 2.0]]), np.array([[0.0, 1.0]]),
                np.array([0.0, 10.0]), 0.5, 0.5, 2.0)
    assert R[0] == pytest.approx(0.5 * 2 / 2 + 0.5 * 1)
    # a moving target: d_prev uses the target before the step, d_now the target after it
    R = rewards(np.array([[0.0, 0.0]]), np.array([10.0, 0.0]), np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]),
                np.array([12.0, 0.0]), 1.0, 0.0, 1.0)
    assert R[0] == pytest.approx(10.0 - 11.0)


def test_reward_readings_sign_and_before():
    tgt = np.array([10.0, 0.0])
    prev_p = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    new_p = np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.0]])
    heads = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    prev_h = np.array([[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]])
    # sign: +1 / -1 / 0 whatever the size of the change (0.5 here, step length 1)
    R = rewards(prev_p, tgt, new_p, heads, tgt, 1.0, 0.0, 1.0, distance="sign")
    assert R.tolist() == [1.0, -1.0, 0.0]
    R = rewards(prev_p, tgt, new_p, heads, tgt, 1.0, 0.0, 1.0)
    assert R.tolist() == pytest.approx([0.5, -0.5, 0.0])
    # before: the heading the agent perceived with and the direction from the old position
    R = rewards(prev_p, tgt, new_p, heads, tgt, 0.0, 1.0, 1.0, cosine="before", prev_headings=prev_h)
    assert R.tolist() == pytest.approx([0.0, 1.0, -1.0])
    R = rewards(prev_p, tgt, new_p, heads, tgt, 0.0, 1.0, 1.0)
    assert R.tolist() == pytest.approx([1.0, -1.0, 0.0])
    with pytest.raises(ValueError):
        rewards(prev_p, tgt, new_p, heads, tgt, 0.0, 1.0, 1.0, cosine="before")
    with pytest.raises(ValueError):
        rewards(prev_p, tgt, new_p, heads, tgt, 0.0, 1.0, 1.0, distance="log")


def test_per_episode_damping_is_applied_once_after_the_episode():
    from pssim.config import AgentConfig, ScenarioConfig
    from pssim.episode import train_episode
    from pssim.model import episode_damping

    H = np.array([[3.0, 1.0, 1e-4]])
    assert episode_damping(H, 0.5, 1e-3).tolist() == [[2.0, 1.0, 0.50005]]
    assert episode_damping(np.array([[1e-4]]), 0.0, 1e-3).tolist() == [[1e-3]]  # the floor
    sc = ScenarioConfig(N=8, R0=10.0, target=(40.0, 0.0), steps=50)
    a_step = AgentConfig(k=3, m=5, gamma=0.0)
    a_ep = AgentConfig(k=3, m=5, gamma=0.2, gamma_per="episode")
    H0, H1 = np.ones((9, 5)), np.ones((9, 5))
    train_episode(H0, a_step, sc, 5)
    train_episode(H1, a_ep, sc, 5)
    # the same trajectory (no damping inside the episode), then one damping step
    assert np.allclose(H1, episode_damping(H0, 0.2, a_ep.h_min), rtol=1e-14, atol=0)
    assert not np.allclose(H0, H1)


def test_bin_vectors_at_the_threshold():
    # r = (3, 4): |r| = 5 exactly, dot = 3: aligned iff 3 >= cos_th * 5
    h = np.array([[1.0, 0.0]])
    th = math.acos(0.6)
    assert bin_vectors(h, np.array([[3.0, 4.0]]), th).tolist() == [int(0.6 * 5 <= 3)]
    assert bin_vectors(h, np.array([[0.0, 0.0]]), th).tolist() == [1]  # a zero vector is aligned
    assert bin_vectors(h, np.array([[-1.0, 0.0]]), th).tolist() == [0]  # behind: right (cross is 0)


def test_action_turn_sign_in_world():
    sc = ScenarioConfig(N=2, R0=1.0)
    w = KinematicWorld(sc)
    obs = w.reset(0)
    w.apply_turns(np.array([math.radians(10), math.radians(-10)]))
    new = w.step()
    for i, sign in ((0, 1), (1, -1)):
        h0, h1 = obs.headings[i], new.headings[i]
        cross = h0[0] * h1[1] - h0[1] * h1[0]
        assert np.sign(cross) == sign  # positive turn = counter-clockwise = left
        assert math.degrees(math.acos(np.clip(h0 @ h1, -1, 1))) == pytest.approx(10)
    assert np.allclose(np.linalg.norm(new.positions - obs.positions, axis=1), 1.0)


def test_polarization():
    assert polarization(np.tile([[0.0, 1.0]], (5, 1))) == pytest.approx(1.0)
    assert polarization(np.array([[1.0, 0.0], [-1.0, 0.0]])) == pytest.approx(0.0, abs=1e-12)


def test_elongation_along_and_across():
    line = np.column_stack([np.arange(10.0), np.zeros(10)])
    line[:, 1] += np.array([0, 1] * 5)  # width 1, length 9
    assert elongation(line, np.array([1.0, 0.0])) == pytest.approx(9.0)
    assert elongation(line, np.array([0.0, 1.0])) == pytest.approx(1 / 9)
    L, W, corners = aligned_box(line, np.array([1.0, 0.0]))
    assert (L, W) == (9.0, 1.0) and corners.shape == (4, 2)


def test_entropy_and_certainty():
    H = np.ones((9, 15))
    assert average_entropy(H) == pytest.approx(math.log(15))
    assert average_certainty(H) == pytest.approx(1 / 15)
    D = np.full((9, 15), 1e-300)
    D[:, 3] = 1.0
    assert average_entropy(D) == pytest.approx(0.0, abs=1e-12)
    assert average_certainty(D) == pytest.approx(1.0)
    assert row_entropies(H).shape == (9,)


def test_rules_of_hand_set_and_near_uniform_rows():
    from pssim.interpret import inspect_policy
    from pssim.policy import Policy

    H = np.ones((9, 15))
    H[2, 14] = 1e6   # conflict state 2: hard left = towards the target
    H[6, 13] = 1e6   # conflict state 6: left = towards the neighbours
    H[1, 7] = 1e6
    info = inspect_policy(Policy(H))
    assert info["conflicts"] == {"2": "target", "6": "neighbours"}
    assert info["rules"][1]["follows"] == "aligned cue" and info["rules"][1]["deterministic"]
    assert info["rules"][4]["follows"] == "undecided"  # a uniform row has no rule
    assert info["deterministic_states"] == [1, 2, 6]
