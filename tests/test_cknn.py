"""The compiled brute-force kNN (pssim/fast/_cknn.c) on every instruction set this CPU runs,
against the reference pssim.model.knn_indices: the sets, their order, ties, the squared
distances, and every path of the search (unchanged set, ranked candidates, a tie at the k-th
distance, insertion above RANK_MAX candidates; on "avx2", the insertion across 4 agents per
register, its masks over several 64-agent words and its tie resolution). The float32 entry
(pssim_knn_brute_f32, 8 agents per register on "avx2") against a numpy float32 reference."""

from __future__ import annotations

import importlib.util
from types import SimpleNamespace

import numpy as np
import pytest

from pssim.errors import PssimError
from pssim.fast import cknn
from pssim.fast.knn import knn_brute_all, knn, knn_workspace
from pssim.model import knn_indices

ISAS = ["portable"] + (["avx2-rank", "avx2"] if cknn.set_isa("avx2") == "avx2" else [])
cknn.set_isa()


@pytest.fixture(params=ISAS)
def isa(request):
    assert cknn.set_isa(request.param) == request.param
    yield request.param
    cknn.set_isa()


def _step(px, py, nb, warm, d2=None):
    n, k = nb.shape
    ws = knn_workspace(n, k)
    want = d2 is not None
    knn_brute_all(px, py, k, nb, warm, ws[0], d2 if want else np.zeros((1, 1)), want)


def _check(px, py, nb, d2=None):
    ref = knn_indices(np.column_stack([px, py]), nb.shape[1])
    assert np.array_equal(nb, ref)
    if d2 is not None:
        dx, dy = px[nb] - px[:, None], py[nb] - py[:, None]
        assert np.array_equal(d2, dx * dx + dy * dy)


def test_the_instruction_set_switch_is_real():
    assert cknn.set_isa("portable") == "portable"
    best = cknn.set_isa()
    assert best in ("portable", "avx2")
    assert cknn.set_isa("avx2") == best  # AVX2 where the CPU has it, else the portable code
    assert cknn.set_isa("avx2-rank") == ("avx2-rank" if best == "avx2" else "portable")
    cknn.set_isa()


@pytest.mark.parametrize("n, k", [(2, 1), (5, 4), (8, 7), (20, 7), (50, 7), (51, 12), (200, 7), (300, 20)])
def test_a_cold_search_equals_the_model(isa, n, k):
    """Cold: every other agent is a candidate, so N - 1 > 48 takes the insertion selection."""
    rng = np.random.default_rng(n * 31 + k)
    for pos in (rng.uniform(-300, 300, (n, 2)), np.round(rng.normal(0, 2, (n, 2)))):  # the second with ties
        px, py = np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1])
        nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
        _step(px, py, nb, False, d2)
        _check(px, py, nb, d2)
        assert np.array_equal(knn(pos, k, "brute"), knn_indices(pos, k))


@pytest.mark.parametrize("n", [12, 50, 64])
def test_a_warm_search_equals_the_model_along_trajectories(isa, n):
    """Small steps keep most sets, large ones change many, coincident and lattice points tie."""
    rng = np.random.default_rng(n)
    k = 7
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
    kept = changed = 0
    for t in range(80):
        before = nb.copy()
        _step(px, py, nb, t > 0, d2)
        _check(px, py, nb, d2)
        if t:
            same = np.all(nb == before, axis=1)
            kept, changed = kept + same.sum(), changed + (~same).sum()
        step = 0.7 if t % 10 else 0.01
        px, py = px + rng.normal(0, step, n), py + rng.normal(0, step, n)
        if t == 30:
            px[:10], py[:10] = 5.0, 5.0
        if t == 50:
            px, py = np.round(px), np.round(py)  # a lattice: ties at the k-th distance
    assert kept > 0 and changed > 0  # both paths ran


def test_any_previous_set_only_bounds_the_search(isa):
    """The previous set is a bound, not a guess: random 'previous' sets give the exact sets."""
    rng = np.random.default_rng(9)
    n, k = 50, 7
    for _ in range(20):
        px, py = rng.uniform(0, 100, n), rng.uniform(0, 100, n)
        nb = np.array([rng.choice(np.delete(np.arange(n), i), k, replace=False) for i in range(n)], np.int64)
        _step(px, py, nb, True)
        _check(px, py, nb)


@pytest.mark.parametrize("n, k", [(50, 7), (20, 7), (9, 3), (70, 12), (130, 5)])
def test_every_path_gives_the_same_sets_bit_for_bit(n, k):
    """Step for step along one trajectory, each path from its own previous sets."""
    if len(ISAS) < 2:
        pytest.skip("this CPU runs one instruction set")
    rng = np.random.default_rng(4 + n + k)
    px, py = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    nbs = {i: np.zeros((n, k), np.int64) for i in ISAS}
    d2s = {i: np.zeros((n, k)) for i in ISAS}
    for t in range(200):
        for i in ISAS:
            cknn.set_isa(i)
            _step(px, py, nbs[i], t > 0, d2s[i])
        for i in ISAS[1:]:
            assert np.array_equal(nbs["portable"], nbs[i]) and np.array_equal(d2s["portable"], d2s[i]), (t, i)
        px, py = px + rng.normal(0, 0.5, n), py + rng.normal(0, 0.5, n)
        if t == 100:
            px, py = np.round(px), np.round(py)  # lattice ties from here on, kept by small steps
        if t > 100:
            px, py = np.round(px * 2) / 2, np.round(py * 2) / 2
    cknn.set_isa()


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7, 8, 9, 13, 20, 31, 50, 63, 64, 65, 100, 128, 129, 191, 300])
def test_every_k_up_to_12_equals_the_model(isa, n):
    """Every group size against the 4 lanes (a partial last group), one and several 64-agent
    mask words, every k the across-agents path compiles (1 to 12) and one above it."""
    rng = np.random.default_rng(1000 + n)
    spots = (rng.uniform(-50, 50, (n, 2)), np.round(rng.normal(0, 1.5, (n, 2))), rng.uniform(0, 1e-9, (n, 2)) + 1e6)
    for k in list(range(1, min(n, 13))) + ([13] if n > 13 else []):
        for pos in spots:
            px, py = np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1])
            nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
            _step(px, py, nb, False, d2)
            _check(px, py, nb, d2)


@pytest.mark.parametrize("n", [5, 16, 49, 50, 64, 65, 144])
def test_lattices_and_coincident_points_tie_to_the_lower_index(isa, n):
    """Square and hexagonal-ish lattices (every distance ties), all agents on one point, pairs of
    coincident points, and a shuffled lattice (ties in no index order): the lower index wins."""
    side = int(np.ceil(np.sqrt(n)))
    g = np.array([(i % side, i // side) for i in range(n)], float)
    rng = np.random.default_rng(n)
    cases = [g, g * 0.5 + np.array([[0.5 * (i // side % 2), 0.0] for i in range(n)]), np.zeros((n, 2)),
             np.repeat(rng.uniform(0, 5, ((n + 1) // 2, 2)), 2, axis=0)[:n], g[rng.permutation(n)]]
    for pos in cases:
        px, py = np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1])
        for k in (1, 2, 4, 7, 8, 12):
            if k >= n:
                continue
            nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
            _step(px, py, nb, False, d2)
            _check(px, py, nb, d2)
            nb2 = nb.copy()
            _step(px, py, nb2, True, d2)  # warm from the exact sets: unchanged
            _check(px, py, nb2, d2)


def test_nan_positions_give_indices_in_range_not_a_crash(isa):
    rng = np.random.default_rng(2)
    n, k = 30, 7
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    px[3] = np.nan
    nb = np.full((n, k), -1, np.int64)
    for warm in (False, True):
        _step(px, py, nb, warm)
        assert nb.min() >= 0 and nb.max() < n


def test_non_contiguous_coordinates_are_refused_in_one_line():
    pos = np.random.default_rng(0).uniform(0, 1, (20, 2))
    ws = knn_workspace(20, 3)
    with pytest.raises(ValueError, match="C-contiguous"):
        knn_brute_all(pos[:, 0], pos[:, 1], 3, np.zeros((20, 3), np.int64), False, ws[0], np.zeros((1, 1)), False)


def test_a_missing_build_says_how_to_fix_it(monkeypatch):
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(PssimError, match="not built.*pip install"):
        cknn._library_path()


def test_a_stale_build_is_refused_with_the_fix():
    class OtherVersion:  # stands in for the C function of a library built from other sources
        restype = None

        def __call__(self):
            return cknn.VERSION + 1

    with pytest.raises(PssimError, match="out of date.*pip install"):
        cknn._check_version(SimpleNamespace(pssim_knn_version=OtherVersion()))
    cknn._check_version(cknn._lib)  # the library this checkout built


def _episode_on_every_path(ag, sc) -> np.ndarray:
    """One training episode from H = 1 on every kNN path: H, positions and headings equal to the
    portable path's bit for bit (asserted); the portable path's traced positions."""
    from pssim.episode import train_episode

    out = {}
    for i in ISAS:
        cknn.set_isa(i)
        H = np.ones((9, ag.m))
        rec = train_episode(H, ag, sc, np.random.SeedSequence([1, 0, 0]), trace=True)
        out[i] = (H, rec.positions, rec.headings, rec.trace["positions"])
    cknn.set_isa()
    for i in ISAS[1:]:
        for a, b in zip(out["portable"], out[i]):
            assert np.array_equal(a, b), i
    return out["portable"][3]


@pytest.mark.parametrize("n", [20, 50])
def test_a_training_episode_is_the_same_on_every_path(n):
    """The fused training episode (pssim.fast.episode) on each path: the same H, positions and
    headings bit for bit, and the same neighbour sets step for step (trace replayed)."""
    from pssim.config import AgentConfig, ScenarioConfig

    ag, sc = AgentConfig(), ScenarioConfig(N=n, steps=1500)
    tp = _episode_on_every_path(ag, sc)
    for i in ISAS:  # the kNN alone along that trajectory, warm, against the model every 50 steps
        cknn.set_isa(i)
        nb = np.zeros((n, ag.k), np.int64)
        for t in range(0, tp.shape[0]):
            px, py = np.ascontiguousarray(tp[t, :, 0]), np.ascontiguousarray(tp[t, :, 1])
            _step(px, py, nb, t > 0)
            if t % 50 == 0 or t > tp.shape[0] - 20:
                _check(px, py, nb)
    cknn.set_isa()


def test_the_bench_times_every_path_on_the_same_work():
    from pssim.bench import knn_path_rates

    res = knn_path_rates(20, 200, 1, paths=ISAS)
    assert res["same_H"] is True and set(res["paths"]) == set(ISAS)
    assert all(v["knn_ns_per_agent_step"] > 0 and v["train_agent_steps_per_s"] > 0 for v in res["paths"].values())
    assert cknn.set_isa() == ISAS[-1]  # the best path again afterwards


# ---- float32 positions (pssim_knn_brute_f32: float32 distances; on AVX2 8 agents per register) ----


def _ref32(px, py, k):
    """The reference on float32 positions: (indices, squared distances) by the float32 distance
    dx*dx + dy*dy (numpy float32: each operation rounded to float32), ties to the lower index."""
    n = px.shape[0]
    dx, dy = px[None, :] - px[:, None], py[None, :] - py[:, None]
    d2 = dx * dx + dy * dy
    assert d2.dtype == np.float32
    d2[np.arange(n), np.arange(n)] = np.inf
    nb = np.sort(np.argsort(d2, axis=1, kind="stable")[:, :k], axis=1)
    return nb, d2[np.arange(n)[:, None], nb].astype(np.float64)


def _step32(px, py, nb, warm, d2):
    n, k = nb.shape
    assert px.dtype == py.dtype == np.float32
    knn_brute_all(px, py, k, nb, warm, knn_workspace(n, k, np.float32)[0], d2, True)


def _check32(px, py, nb, d2):
    ref, rd2 = _ref32(px, py, nb.shape[1])
    assert np.array_equal(nb, ref) and np.array_equal(d2, rd2)


def _f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


@pytest.mark.parametrize("n", [2, 3, 5, 8, 9, 15, 16, 17, 20, 31, 32, 33, 50, 64, 65, 100, 256, 257, 300])
def test_float32_cold_and_warm_searches_equal_the_float32_reference(isa, n):
    """Partial last groups of 8, 1 to 9 mask words of 32 agents, above VERT_NMAX the portable
    search; random, rounded (ties) and clustered points; warm steps keep and change sets."""
    rng = np.random.default_rng(100 + n)
    for k in sorted({1, 3, 7, 12, n - 1} & set(range(1, min(n, 13)))):
        for case in range(3):
            pos = [rng.uniform(-300, 300, (n, 2)), np.round(rng.normal(0, 2, (n, 2))),
                   rng.normal(0, 1, (n, 2)) * 1e-3 + 50][case]
            px, py = _f32(pos[:, 0]), _f32(pos[:, 1])
            nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
            for t in range(4):
                _step32(px, py, nb, t > 0, d2)
                _check32(px, py, nb, d2)
                px, py = _f32(px + rng.normal(0, 0.3, n)), _f32(py + rng.normal(0, 0.3, n))
                if case == 1:
                    px, py = _f32(np.round(px)), _f32(np.round(py))


def _float32_changes_the_set():
    """Agent 0 at the origin, agent 1 at (1, 0) and agent 2 a float32 point whose exact squared
    distance is below 1 but rounds to 1.0f: float64 picks 2, float32 ties and picks 1."""
    rng = np.random.default_rng(5)
    a = _f32(rng.uniform(0.1, 0.99, 200000))
    b = np.sqrt(1.0 - a.astype(np.float64) ** 2).astype(np.float32)
    d32 = a * a + b * b
    d64 = a.astype(np.float64) ** 2 + b.astype(np.float64) ** 2
    q = np.flatnonzero((d32 == np.float32(1.0)) & (d64 < 1.0))[0]
    return _f32([0.0, 1.0, a[q], 9.0, -9.0]), _f32([0.0, 0.0, b[q], 9.0, -9.0])


def test_float32_distances_not_float64_ones_pick_the_set(isa):
    """The case the float64 kernel on the same positions gets differently: the float32 entry
    follows the float32 distances (a kernel computing in float64 fails here)."""
    px, py = _float32_changes_the_set()
    assert knn_indices(np.column_stack([px, py]).astype(np.float64), 1)[0, 0] == 2
    nb, d2 = np.zeros((5, 1), np.int64), np.zeros((5, 1))
    for warm in (False, True):
        _step32(px, py, nb, warm, d2)
        _check32(px, py, nb, d2)
        assert nb[0, 0] == 1 and d2[0, 0] == 1.0


@pytest.mark.parametrize("n", [9, 16, 50, 65])
def test_float32_lattices_and_coincident_points_tie_to_the_lower_index(isa, n):
    side = int(np.ceil(np.sqrt(n)))
    g = np.array([(i % side, i // side) for i in range(n)], float)
    rng = np.random.default_rng(n)
    for pos in (g, np.zeros((n, 2)), np.repeat(rng.uniform(0, 5, ((n + 1) // 2, 2)), 2, axis=0)[:n],
                g[rng.permutation(n)]):
        px, py = _f32(pos[:, 0]), _f32(pos[:, 1])
        for k in (1, 4, 7, 12):
            if k < n:
                nb, d2 = np.zeros((n, k), np.int64), np.zeros((n, k))
                _step32(px, py, nb, False, d2)
                _check32(px, py, nb, d2)
                _step32(px, py, nb, True, d2)
                _check32(px, py, nb, d2)


def test_float32_random_previous_sets_only_bound_the_search(isa):
    rng = np.random.default_rng(19)
    n, k = 50, 7
    for _ in range(10):
        px, py = _f32(rng.uniform(0, 100, n)), _f32(rng.uniform(0, 100, n))
        nb = np.array([rng.choice(np.delete(np.arange(n), i), k, replace=False) for i in range(n)], np.int64)
        d2 = np.zeros((n, k))
        _step32(px, py, nb, True, d2)
        _check32(px, py, nb, d2)


@pytest.mark.parametrize("n, k", [(50, 7), (20, 7), (33, 12)])
def test_float32_every_path_gives_the_same_sets_along_a_trajectory(n, k):
    """Each path from its own previous sets, step for step, lattice ties in the second half;
    both kept and changed sets occur."""
    if len(ISAS) < 2:
        pytest.skip("this CPU runs one instruction set")
    rng = np.random.default_rng(40 + n + k)
    px, py = _f32(rng.uniform(0, 30, n)), _f32(rng.uniform(0, 30, n))
    nbs = {i: np.zeros((n, k), np.int64) for i in ISAS}
    d2s = {i: np.zeros((n, k)) for i in ISAS}
    kept = changed = 0
    for t in range(120):
        before = nbs["avx2"].copy()
        for i in ISAS:
            cknn.set_isa(i)
            _step32(px, py, nbs[i], t > 0, d2s[i])
        for i in ISAS[1:]:
            assert np.array_equal(nbs["portable"], nbs[i]) and np.array_equal(d2s["portable"], d2s[i]), (t, i)
        if t:
            same = np.all(nbs["avx2"] == before, axis=1)
            kept, changed = kept + int(same.sum()), changed + int((~same).sum())
        px, py = _f32(px + rng.normal(0, 0.4, n)), _f32(py + rng.normal(0, 0.4, n))
        if t >= 60:
            px, py = _f32(np.round(px * 2) / 2), _f32(np.round(py * 2) / 2)
    cknn.set_isa()
    assert kept > 0 and changed > 0


def test_float32_nan_positions_give_indices_in_range_not_a_crash(isa):
    rng = np.random.default_rng(2)
    n, k = 30, 7
    px, py = _f32(rng.uniform(0, 10, n)), _f32(rng.uniform(0, 10, n))
    px[3] = np.nan
    nb = np.full((n, k), -1, np.int64)
    for warm in (False, True):
        _step32(px, py, nb, warm, np.zeros((n, k)))
        assert nb.min() >= 0 and nb.max() < n


@pytest.mark.parametrize("n", [20, 50])
def test_a_float32_training_episode_is_the_same_on_every_path(n):
    """The float32 training episode on each path: the same H, positions and headings, and the
    trajectory's sets (replayed warm in float32) are the float32 reference's."""
    from pssim.config import AgentConfig, ScenarioConfig

    ag, sc = AgentConfig(precision="float32"), ScenarioConfig(N=n, steps=600)
    tp = _episode_on_every_path(ag, sc)
    assert np.array_equal(tp, tp.astype(np.float32))
    nb, d2 = np.zeros((n, ag.k), np.int64), np.zeros((n, ag.k))
    for t in range(tp.shape[0]):
        px, py = _f32(tp[t, :, 0]), _f32(tp[t, :, 1])
        _step32(px, py, nb, t > 0, d2)
        if t % 25 == 0:
            _check32(px, py, nb, d2)
