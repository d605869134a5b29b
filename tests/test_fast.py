"""The fast path's primitives (pssim.fast) against the reference model and hand-computed cases.

These call the very kernels production runs (kNN, percept, action draw, glow, H update);
whole episodes against the model are in test_fast_equivalence.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssim.config import AgentConfig, ScenarioConfig
from pssim.episode import evaluate_episode, train_episode
from pssim.fast.knn import knn_brute_all, knn_grid_all, knn, knn_workspace
from pssim.fast.step import bin_noisy, h_update, percept_all, pick_all, row_cumsums, wrap_angle
from pssim.model import glow_update, knn_indices, percept_states, sample_actions
from pssim.model import h_update as model_h_update


# -- kNN ------------------------------------------------------------------------------------
def test_knn_ties_go_to_lower_index():
    # agent 0 at the origin; 1..4 all at distance 1; 5 at distance 2
    pos = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [2, 0]], float)
    for method in ("brute", "grid"):
        assert list(knn(pos, 2, method)[0]) == [1, 2]
        assert list(knn(pos, 4, method)[0]) == [1, 2, 3, 4]
        # agent 5 at (2, 0): 1 (d2=1), 0 (d2=4), then 2 and 4 tie at d2=5 -> 2 wins
        assert list(knn(pos, 3, method)[5]) == [0, 1, 2]


def test_knn_excludes_self_and_coincident_points():
    pos = np.zeros((5, 2))  # all coincident: every distance 0, ties by index
    for method in ("brute", "grid"):
        nb = knn(pos, 2, method)
        assert list(nb[0]) == [1, 2] and list(nb[1]) == [0, 2] and list(nb[4]) == [0, 1]


@pytest.mark.parametrize("n", [10, 50, 1000])
def test_grid_and_brute_equal_the_model_random(n):
    pos = np.random.default_rng(n).uniform(-300, 300, (n, 2))
    ref = knn_indices(pos, 7)
    assert np.array_equal(knn(pos, 7, "brute"), ref)
    assert np.array_equal(knn(pos, 7, "grid"), ref)


def test_grid_and_brute_equal_the_model_clustered_and_lattice():
    rng = np.random.default_rng(1)
    clusters = np.concatenate([rng.normal(c, 0.5, (200, 2)) for c in ([0, 0], [3000, 3000], [50, -20])])
    line = np.column_stack([np.linspace(0, 100, 300), np.zeros(300)])
    gx, gy = np.meshgrid(np.arange(20.0), np.arange(20.0))
    lattice = np.column_stack([gx.ravel(), gy.ravel()])  # many exact ties
    for pos in (clusters, line, lattice, np.concatenate([clusters, lattice])):
        for k in (1, 7, 12):
            ref = knn_indices(pos, k)
            assert np.array_equal(knn(pos, k, "brute"), ref)
            assert np.array_equal(knn(pos, k, "grid"), ref)


def test_the_knn_squared_distances_are_the_range_tests_own_along_a_trajectory():
    """With want_d2 both methods hand out each neighbour's squared distance, bit for bit the
    ``dx*dx + dy*dy`` a range test computes, on every path of the warm search (set unchanged,
    rank selection, insertion, exact ties); the sets stay the model's."""
    rng = np.random.default_rng(5)
    n, k = 40, 7
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    nb = {g: np.zeros((n, k), np.int64) for g in (False, True)}
    d2 = {g: np.full((n, k), np.nan) for g in (False, True)}
    ws = {g: knn_workspace(n, k) for g in (False, True)}
    for t in range(60):
        ref = knn_indices(np.column_stack([px, py]), k)
        row, bd, bi, cell_of, items, start_buf, xs, ys = ws[False]
        knn_brute_all(px, py, k, nb[False], t > 0, row, d2[False], True)
        row, bd, bi, cell_of, items, start_buf, xs, ys = ws[True]
        knn_grid_all(px, py, k, nb[True], t > 0, bd, bi, cell_of, items, start_buf, xs, ys, d2[True], True)
        for g in (False, True):
            assert np.array_equal(nb[g], ref)
            j = nb[g]
            dx, dy = px[j] - px[:, None], py[j] - py[:, None]
            assert np.array_equal(d2[g], dx * dx + dy * dy)
        step = 0.7 if t % 10 else 0.01  # small steps keep most sets (the unchanged path)
        px = px + rng.normal(0, step, n)
        py = py + rng.normal(0, step, n)
        if t == 30:
            px[:10] = 5.0
            py[:10] = 5.0
    j, dd = knn(np.column_stack([px, py]), k, d2=True)  # the wrapper the World path senses with
    dx, dy = px[j] - px[:, None], py[j] - py[:, None]
    assert np.array_equal(dd, dx * dx + dy * dy)


def test_warm_knn_equals_the_model_along_a_trajectory():
    """The episode's neighbour search (bounded by last step's set) is exact, by both methods."""
    rng = np.random.default_rng(3)
    n, k = 40, 7
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    nb = {g: np.zeros((n, k), np.int64) for g in (False, True)}
    ws = {g: knn_workspace(n, k) for g in (False, True)}
    for t in range(60):
        ref = knn_indices(np.column_stack([px, py]), k)
        row, bd, bi, cell_of, items, start_buf, xs, ys = ws[False]
        knn_brute_all(px, py, k, nb[False], t > 0, row, np.zeros((1, 1)), False)
        row, bd, bi, cell_of, items, start_buf, xs, ys = ws[True]
        knn_grid_all(px, py, k, nb[True], t > 0, bd, bi, cell_of, items, start_buf, xs, ys,
                      np.zeros((1, 1)), False)
        for g in (False, True):
            assert np.array_equal(nb[g], ref)
        px = px + rng.normal(0, 0.7, n)
        py = py + rng.normal(0, 0.7, n)
        if t == 30:
            px[:10] = 5.0  # coincident points: exact ties
            py[:10] = 5.0


def test_knn_rejects_bad_k():
    with pytest.raises(ValueError):
        knn(np.zeros((3, 2)), 3)


# -- percept ----------------------------------------------------------------------------------
def _fast_states(pos, head, tgt, k, th, noise=None):
    n = pos.shape[0]
    out = np.empty(n, np.int64)
    nz = np.zeros((1, 2)) if noise is None else np.ascontiguousarray(noise)
    percept_all(np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1]), np.ascontiguousarray(head[:, 0]),
                np.ascontiguousarray(head[:, 1]), knn(pos, k), float(tgt[0]), float(tgt[1]), math.cos(th), th, nz,
                noise is not None, out)
    return out


@pytest.mark.parametrize("noisy", [False, True])
def test_percept_equals_the_model(noisy):
    rng = np.random.default_rng(0)
    th = math.radians(10.0)
    for n in (5, 20, 60):
        pos = rng.uniform(-50, 50, (n, 2))
        ang = rng.uniform(-np.pi, np.pi, n)
        head = np.column_stack([np.cos(ang), np.sin(ang)])
        tgt = np.array([30.0, -20.0])
        noise = rng.normal(0, 0.2, (n, 2)) if noisy else None
        assert np.array_equal(_fast_states(pos, head, tgt, 4, th, noise), percept_states(pos, head, tgt, 4, th, noise))


def test_percept_bins_at_the_threshold():
    th = math.radians(10.0)
    pos = np.array([[0.0, 0.0], [100.0, 100.0]])
    for deg, state in ((0.0, 4), (9.9, 4), (10.1, 8), (-10.1, 0), (-9.9, 4)):
        r = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        head = np.array([[1.0, 0.0], r])
        assert _fast_states(pos, head, 1000.0 * r, 1, th)[0] == state


def test_noisy_bins_and_wrap():
    th = math.radians(10.0)
    assert bin_noisy(1.0, 0.0, 1.0, 0.0, 0.0, th) == 1
    assert bin_noisy(1.0, 0.0, 1.0, 0.0, th * 1.01, th) == 2
    assert bin_noisy(1.0, 0.0, 1.0, 0.0, -th * 1.01, th) == 0
    assert bin_noisy(1.0, 0.0, 1.0, 0.0, th, th) == 1
    assert bin_noisy(1.0, 0.0, -1.0, 1e-12, 0.3, th) == 0  # behind plus noise wraps to the right
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert abs(wrap_angle(3 * math.pi / 2) + math.pi / 2) < 1e-12


# -- sampling and learning ---------------------------------------------------------------------
def _fast_actions(H, states, u):
    ns, m = H.shape
    cum = np.empty(ns * m)
    row_cumsums(H.reshape(-1), cum, ns, m)
    acts = np.empty(len(states), np.int64)
    pick_all(cum, np.asarray(states, np.int64), np.asarray(u, np.float64), m, acts)
    return acts


def test_sampling_picks_the_right_action_and_equals_the_model():
    H = np.ones((9, 4))
    H[3] = [1.0, 2.0, 3.0, 4.0]  # cum 1, 3, 6, 10
    u = np.array([0.0, 0.0999, 0.1, 0.2999, 0.3, 0.5999, 0.6, 0.99999])
    states = np.full(8, 3, np.int64)
    assert list(_fast_actions(H, states, u)) == [0, 0, 1, 1, 2, 2, 3, 3]
    rng = np.random.default_rng(5)
    H2 = rng.uniform(0.001, 5.0, (9, 15))
    st, uu = rng.integers(0, 9, 1000), rng.random(1000)
    assert np.array_equal(_fast_actions(H2, st, uu), sample_actions(H2, st, uu))


@pytest.mark.parametrize("agg", ["sum", "mean"])
def test_h_update_equals_the_model(agg):
    rng = np.random.default_rng(2)
    n, m = 7, 5
    G = rng.uniform(0, 2, (n, 9, m))
    R = rng.normal(0, 1, n)
    H = rng.uniform(0.01, 3, (9, m))
    want = model_h_update(H, G, R, 0.01, 0.05, agg)
    Gp = np.zeros((n, 48))
    Gp[:, :45] = G.reshape(n, -1)
    Hf = H.reshape(-1).copy()
    cum = np.empty(45)
    h_update(Hf, Gp, R, np.empty(48), cum, 9, m, 0.01, 0.05, float(n) if agg == "mean" else 1.0, 1.0)
    assert np.allclose(Hf.reshape(9, m), want, rtol=1e-14, atol=0)
    assert np.allclose(cum.reshape(9, m), np.cumsum(want, axis=1), rtol=1e-14)
    assert Hf.min() >= 0.05


def test_lazy_glow_equals_dense_bitwise_over_thousands_of_steps():
    ag = AgentConfig(eta=0.5)
    sc = ScenarioConfig(N=12, steps=3000)
    H1, H2 = np.ones((9, ag.m)), np.ones((9, ag.m))
    r1 = train_episode(H1, ag, sc, np.random.SeedSequence(7), glow="lazy", trace=True)
    r2 = train_episode(H2, ag, sc, np.random.SeedSequence(7), glow="dense", trace=True)
    assert np.array_equal(H1, H2)
    assert np.array_equal(r1.trace["positions"], r2.trace["positions"])


def test_lazy_glow_refused_when_not_exact():
    with pytest.raises(ValueError):
        train_episode(np.ones((9, 15)), AgentConfig(eta=0.3, k=3), ScenarioConfig(N=5, steps=2), 0, glow="lazy")


def test_glow_update_model_marks_after_damping():
    G = glow_update(np.ones((1, 9, 2)), np.array([3]), np.array([1]), 0.25)
    assert G[0, 3, 1] == 0.75 + 1 and G[0, 0, 0] == 0.75


@pytest.mark.parametrize("chunk", [7, 20, 512])
def test_chunked_draws_equal_per_step_draws(monkeypatch, chunk):
    """pssim.episode draws its uniforms and noise a chunk of steps at a time and runs the fused
    loop chunk by chunk: the episode equals the one fed the per-step draws of the model's
    StreamRandom (one uniform per agent from the actions seed, then (N, 2) noise from the noise
    seed, step by step), across chunk boundaries and with a moving target (issue 27: this test
    used to check only numpy's generator)."""
    import pssim.episode as ep

    monkeypatch.setattr(ep, "CHUNK_STEPS", chunk)
    ag = AgentConfig(sigma_deg=3.0, k=3, m=5, eta=0.3)
    sc = ScenarioConfig(N=6, steps=20, R0=10.0, target=(30.0, 5.0), target_velocity=(0.3, -0.1))
    seeds = ep.episode_seeds(5, 1, 2)
    act, noise = np.random.default_rng(seeds[1]), np.random.default_rng(seeds[2])
    U, NZ = [], []
    for _ in range(sc.steps):
        NZ.append(noise.normal(0.0, ag.sigma_rad, size=(sc.N, 2)))
        U.append(act.random(sc.N))
    H1, H2 = np.ones((9, ag.m)), np.ones((9, ag.m))
    a = train_episode(H1, ag, sc, seeds, trace=True)
    b = train_episode(H2, ag, sc, (seeds[0], None, None), random_numbers=(np.array(U), np.array(NZ)), trace=True)
    assert np.array_equal(a.trace["actions"], b.trace["actions"]) and np.array_equal(a.positions, b.positions)
    assert np.array_equal(H1, H2) and not np.array_equal(H1, np.ones((9, ag.m)))
    e1 = evaluate_episode(H1, ag, sc, seeds, trace=True)
    e2 = evaluate_episode(H1, ag, sc, (seeds[0], None, None), random_numbers=(np.array(U), np.array(NZ)), trace=True)
    assert np.array_equal(e1.trace["states"], e2.trace["states"]) and np.array_equal(e1.positions, e2.positions)


def test_brute_and_grid_episodes_identical():
    ag = AgentConfig()
    sc = ScenarioConfig(N=60, steps=200)
    H1, H2 = np.ones((9, 15)), np.ones((9, 15))
    r1 = train_episode(H1, ag, sc, 2, knn_method="brute")
    r2 = train_episode(H2, ag, sc, 2, knn_method="grid")
    assert np.array_equal(H1, H2) and np.array_equal(r1.positions, r2.positions)
    e1 = evaluate_episode(H1, ag, sc, 9, knn_method="brute")
    e2 = evaluate_episode(H1, ag, sc, 9, knn_method="grid")
    assert np.array_equal(e1.positions, e2.positions)


def test_train_episode_record():
    ag = AgentConfig()
    sc = ScenarioConfig(N=20, steps=300)
    H = np.ones((9, 15))
    r = train_episode(H, ag, sc, 0)
    assert 0.0 <= r.final_polarization <= 1.0
    assert np.isfinite(r.mean_reward) and np.isfinite(r.final_mean_distance)
    assert r.state_counts.sum() == 20 * 300 and r.action_counts.sum() == 20 * 300
    assert np.all(H >= ag.h_min) and not np.array_equal(H, np.ones((9, 15)))
    with pytest.raises(ValueError):
        train_episode(np.ones((9, 15), dtype=np.float32), ag, sc, 0)  # H must be updatable in place
