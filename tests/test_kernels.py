"""Unit tests of the numba primitives in pssim.kernels against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssim import kernels as K
from pssim.config import AgentConfig, ScenarioConfig
from pssim.percept import knn_indices_numpy, percept_states_numpy


# -- kNN ------------------------------------------------------------------------------------
def test_knn_ties_go_to_lower_index():
    # agent 0 at the origin; 1..4 all at distance 1; 5 at distance 2
    pos = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [2, 0]], float)
    for method in ("brute", "grid"):
        nb = K.knn(pos, 2, method)
        assert list(nb[0]) == [1, 2]
        nb3 = K.knn(pos, 4, method)
        assert list(nb3[0]) == [1, 2, 3, 4]
        # agent 5 at (2, 0): 1 (d2=1), 0 (d2=4), then 2 and 4 tie at d2=5 -> 2 wins
        assert list(K.knn(pos, 3, method)[5]) == [0, 1, 2]


def test_knn_excludes_self_and_coincident_points():
    pos = np.zeros((5, 2))  # all coincident: every distance 0, ties by index
    for method in ("brute", "grid"):
        nb = K.knn(pos, 2, method)
        assert list(nb[0]) == [1, 2]
        assert list(nb[1]) == [0, 2]
        assert list(nb[4]) == [0, 1]


def _sets_equal(pos, k):
    a = K.knn(pos, k, "brute")
    b = K.knn(pos, k, "grid")
    return np.array_equal(a, b), a


@pytest.mark.parametrize("n", [10, 50, 1000])
def test_grid_equals_brute_random(n):
    rng = np.random.default_rng(n)
    pos = rng.uniform(-300, 300, (n, 2))
    ok, a = _sets_equal(pos, 7)
    assert ok
    assert np.array_equal(a, knn_indices_numpy(pos, 7))


def test_grid_equals_brute_clustered_and_lattice():
    rng = np.random.default_rng(1)
    # tight clusters far apart, a line, and an integer lattice (many exact ties)
    clusters = np.concatenate([rng.normal(c, 0.5, (200, 2)) for c in ([0, 0], [3000, 3000], [50, -20])])
    line = np.column_stack([np.linspace(0, 100, 300), np.zeros(300)])
    gx, gy = np.meshgrid(np.arange(20.0), np.arange(20.0))
    lattice = np.column_stack([gx.ravel(), gy.ravel()])
    for pos in (clusters, line, lattice, np.concatenate([clusters, lattice])):
        for k in (1, 7, 12):
            ok, a = _sets_equal(pos, k)
            assert ok
            assert np.array_equal(a, knn_indices_numpy(pos, k))


def test_warm_knn_equals_cold_along_a_trajectory():
    """The fused loop's neighbour search (bounded by last step's set) is exact."""
    rng = np.random.default_rng(3)
    n, k = 40, 7
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    nb = np.zeros((n, k), np.int64)
    nbg = np.zeros((n, k), np.int64)
    ws = (np.empty(n), np.empty(n + 1), np.empty(n + 1, np.int64), np.empty(k), np.empty(k, np.int64))
    for t in range(60):
        K._knn_brute_all(px, py, k, nb, t > 0, *ws)
        K._knn_grid_all(px, py, k, nbg, t > 0, np.empty(n + 1), np.empty(n + 1, np.int64), np.empty(k),
                        np.empty(k, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
                        np.empty(4 * n + 17, np.int64), np.empty(n), np.empty(n))
        ref = knn_indices_numpy(np.column_stack([px, py]), k)
        assert np.array_equal(nb, ref)
        assert np.array_equal(nbg, ref)
        px = px + rng.normal(0, 0.7, n)
        py = py + rng.normal(0, 0.7, n)
        if t == 30:
            px[:10] = 5.0  # coincident points: exact ties
            py[:10] = 5.0


# -- percept ----------------------------------------------------------------------------------
def _percept_one(h, r, th_deg, noise=None):
    """State of agent 0 with heading h whose single neighbour (k=1) has heading r and
    whose target direction is r too (agent 0 at the origin, target far along r)."""
    h = np.asarray(h, float)
    r = np.asarray(r, float)
    pos = np.array([[0.0, 0.0], [100.0, 100.0]])
    head = np.array([h, r])
    tgt = 1000.0 * r
    nz = None if noise is None else np.array([[noise, noise], [0.0, 0.0]])
    s = K.percept_states(pos, head, tgt, 1, math.radians(th_deg), nz)
    return int(s[0])


def test_percept_bins_at_and_around_threshold():
    th = 10.0
    h = (1.0, 0.0)
    # exactly at the threshold (dot == cos_th * |r| up to rounding of the construction)
    assert _percept_one(h, (1.0, 0.0), th) == 4  # aligned/aligned
    assert _percept_one(h, (math.cos(math.radians(9.9)), math.sin(math.radians(9.9))), th) == 4
    assert _percept_one(h, (math.cos(math.radians(10.1)), math.sin(math.radians(10.1))), th) == 8  # left/left
    assert _percept_one(h, (math.cos(math.radians(-10.1)), math.sin(math.radians(-10.1))), th) == 0
    assert _percept_one(h, (math.cos(math.radians(-9.9)), math.sin(math.radians(-9.9))), th) == 4
    # the comparison is d >= cos_th * |r|: a vector with dot exactly cos_th*|r| is aligned
    # r = (3, 4): |r| = 5 exactly, dot = 3: aligned iff 3 >= cos_th * 5
    assert K.bin_vector(1.0, 0.0, 3.0, 4.0, 0.6) == 1
    assert K.bin_vector(1.0, 0.0, 3.0, 4.0, np.nextafter(0.6, 1.0)) == 2
    assert K.bin_vector(1.0, 0.0, 3.0, -4.0, np.nextafter(0.6, 1.0)) == 0
    assert K.bin_vector(1.0, 0.0, 3.0, -4.0, 0.6) == 1
    # a zero reference vector is aligned
    assert K.bin_vector(0.6, 0.8, 0.0, 0.0, 0.98) == 1
    # behind: 180 degrees is "right" (cross == 0, not > 0)
    assert K.bin_vector(1.0, 0.0, -1.0, 0.0, 0.98) == 0


def test_percept_noisy_bins_and_wrap():
    th = math.radians(10.0)
    assert K.bin_noisy(1.0, 0.0, 1.0, 0.0, 0.0, th) == 1
    assert K.bin_noisy(1.0, 0.0, 1.0, 0.0, th * 1.01, th) == 2
    assert K.bin_noisy(1.0, 0.0, 1.0, 0.0, -th * 1.01, th) == 0
    assert K.bin_noisy(1.0, 0.0, 1.0, 0.0, th, th) == 1
    # reference behind (angle pi) plus noise wraps to the right side
    assert K.bin_noisy(1.0, 0.0, -1.0, 1e-12, 0.3, th) == 0
    assert K.wrap_angle_scalar(math.pi) == math.pi
    assert K.wrap_angle_scalar(-math.pi) == math.pi
    assert abs(K.wrap_angle_scalar(3 * math.pi / 2) + math.pi / 2) < 1e-12


def test_percept_matches_numpy_reference_without_noise():
    rng = np.random.default_rng(0)
    for n in (5, 20, 60):
        pos = rng.uniform(-50, 50, (n, 2))
        ang = rng.uniform(-np.pi, np.pi, n)
        head = np.column_stack([np.cos(ang), np.sin(ang)])
        tgt = np.array([30.0, -20.0])
        a = K.percept_states(pos, head, tgt, 4, math.radians(10.0))
        b = percept_states_numpy(pos, head, tgt, 4, math.radians(10.0))
        assert np.array_equal(a, b)


# -- sampling, motion, reward, learning ---------------------------------------------------------
def test_sampling_picks_the_right_action():
    H = np.ones((9, 4))
    H[3] = [1.0, 2.0, 3.0, 4.0]  # cum 1, 3, 6, 10
    states = np.full(8, 3, np.int64)
    u = np.array([0.0, 0.0999, 0.1, 0.2999, 0.3, 0.5999, 0.6, 0.99999])
    out = np.empty(8, np.int64)
    K.sample_actions_kernel(H, states, u, out)
    # x = 10u: first a with cum[a] > x
    assert list(out) == [0, 0, 1, 1, 2, 2, 3, 3]
    from pssim.learning import sample_actions
    rng = np.random.default_rng(5)
    H2 = rng.uniform(0.001, 5.0, (9, 15))
    st = rng.integers(0, 9, 1000)
    uu = rng.random(1000)
    o2 = np.empty(1000, np.int64)
    K.sample_actions_kernel(H2, st, uu, o2)
    assert np.array_equal(o2, sample_actions(H2, st, uu))


def test_rotate_move_and_reward():
    px, py = np.array([0.0]), np.array([0.0])
    hx, hy = np.array([1.0]), np.array([0.0])
    cos_a, sin_a = K.action_cos_sin(3, 90.0)  # turns -90, 0, +90
    K.rotate_move(px, py, hx, hy, np.array([2]), cos_a, sin_a, 2.0)
    assert abs(hx[0]) < 1e-15 and hy[0] == 1.0
    assert abs(px[0]) < 1e-15 and py[0] == 2.0
    out = np.empty(1)
    # target at (0, 10): d_prev = 10, d_now = 8, cos = 1 -> 0.5 * 2/2 + 0.5 * 1 = 1.0
    K.rewards_kernel(np.array([0.0]), np.array([0.0]), 0.0, 10.0, px, py, hx, hy, 0.0, 10.0, 0.5, 0.5, 2.0, out)
    assert out[0] == pytest.approx(1.0)
    # at the target: o = 0
    K.rewards_kernel(np.array([0.0]), np.array([-1.0]), 0.0, 1.0, np.array([0.0]), np.array([1.0]),
                     np.array([0.0]), np.array([1.0]), 0.0, 1.0, 0.0, 1.0, 1.0, out)
    assert out[0] == 0.0


def test_glow_decay_and_h_update_with_damping_and_floor():
    H = np.ones((9, 3))
    G = np.zeros((2, 9, 3))
    s = np.array([0, 0], np.int64)
    a = np.array([1, 2], np.int64)
    K.glow_h_update(H, G, s, a, np.array([1.0, -2.0]), 0.5, 0.1, 0.01, False)
    assert G[0, 0, 1] == 1.0 and G[1, 0, 2] == 1.0
    assert H[0, 1] == 2.0  # (1 - 0.1*0) + 1
    assert H[0, 2] == 0.01  # 1 - 2 = -1 -> floor
    K.glow_h_update(H, G, np.array([4, 0], np.int64), np.array([0, 2], np.int64), np.array([0.0, 0.0]),
                    0.5, 0.1, 0.01, False)
    assert G[0, 0, 1] == 0.5 and G[0, 4, 0] == 1.0 and G[1, 0, 2] == 1.5
    assert H[0, 1] == 2.0 - 0.1 * 1.0  # damping towards 1
    assert H[0, 2] == pytest.approx(0.01 - 0.1 * (0.01 - 1.0))
    # mean aggregation divides the summed update by N
    H = np.ones((9, 3))
    G = np.zeros((2, 9, 3))
    K.glow_h_update(H, G, s, np.array([1, 1], np.int64), np.array([1.0, 3.0]), 0.5, 0.0, 0.01, True)
    assert H[0, 1] == 3.0


def test_lazy_glow_equals_dense_bitwise_over_thousands_of_steps():
    ag = AgentConfig(eta=0.5)
    sc = ScenarioConfig(N=12, steps=3000)
    H1 = np.ones((9, ag.m))
    H2 = np.ones((9, ag.m))
    r1 = K.train_episode(H1, ag, sc, np.random.SeedSequence(7), glow="lazy", trace=True)
    r2 = K.train_episode(H2, ag, sc, np.random.SeedSequence(7), glow="dense", trace=True)
    assert r1["glow"] == "lazy" and r2["glow"] == "dense"
    assert np.array_equal(H1, H2)
    assert np.array_equal(r1["trace_positions"], r2["trace_positions"])
    assert np.array_equal(r1["trace_headings"], r2["trace_headings"])


def test_lazy_glow_refused_when_not_exact():
    with pytest.raises(ValueError):
        K.train_episode(np.ones((9, 15)), AgentConfig(eta=0.3, k=3), ScenarioConfig(N=5, steps=2),
                        np.random.SeedSequence(0), glow="lazy")
    r = K.train_episode(np.ones((9, 15)), AgentConfig(eta=0.3, k=3), ScenarioConfig(N=5, steps=2),
                        np.random.SeedSequence(0))
    assert r["glow"] == "dense"


def test_chunked_draws_equal_per_step_draws():
    a = np.random.default_rng(np.random.SeedSequence(3))
    b = np.random.default_rng(np.random.SeedSequence(3))
    big = a.random((7, 5))
    assert np.array_equal(big, np.array([b.random(5) for _ in range(7)]))
    a = np.random.default_rng(np.random.SeedSequence(4))
    b = np.random.default_rng(np.random.SeedSequence(4))
    big = a.normal(0.0, 0.05, size=(9, 6, 2))
    assert np.array_equal(big, np.array([b.normal(0.0, 0.05, size=(6, 2)) for _ in range(9)]))


def test_brute_and_grid_episodes_identical():
    ag = AgentConfig()
    sc = ScenarioConfig(N=60, steps=200)
    H1 = np.ones((9, 15))
    H2 = np.ones((9, 15))
    r1 = K.train_episode(H1, ag, sc, np.random.SeedSequence(2), knn_method="brute")
    r2 = K.train_episode(H2, ag, sc, np.random.SeedSequence(2), knn_method="grid")
    assert np.array_equal(H1, H2)
    assert np.array_equal(r1["positions"], r2["positions"])
    e1 = K.evaluate_episode(H1, ag, sc, np.random.SeedSequence(9), knn_method="brute")
    e2 = K.evaluate_episode(H1, ag, sc, np.random.SeedSequence(9), knn_method="grid")
    assert np.array_equal(e1["positions"], e2["positions"])


def test_train_episode_stats():
    ag = AgentConfig()
    sc = ScenarioConfig(N=20, steps=300)
    H = np.ones((9, 15))
    r = K.train_episode(H, ag, sc, np.random.SeedSequence(0))
    assert 0.0 <= r["final_polarization"] <= 1.0
    assert np.isfinite(r["mean_reward"]) and np.isfinite(r["final_mean_distance"])
    assert r["state_counts"].sum() == 20 * 300 and r["action_counts"].sum() == 20 * 300
    assert np.all(H >= ag.h_min) and not np.array_equal(H, np.ones((9, 15)))
