"""The compiled brute-force kNN (pssim/fast/_cknn.c) on every instruction set this CPU runs,
against the reference pssim.model.knn_indices: the sets, their order, ties, the squared
distances, and every path of the search (unchanged set, ranked candidates, a tie at the k-th
distance, insertion above RANK_MAX candidates)."""

from __future__ import annotations

import importlib.util
from types import SimpleNamespace

import numpy as np
import pytest

from pssim.errors import PssimError
from pssim.fast import cknn
from pssim.fast.knn import _knn_brute_all, knn, knn_workspace
from pssim.model import knn_indices

ISAS = ["portable"] + (["avx2"] if cknn.set_isa("avx2") == "avx2" else [])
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
    _knn_brute_all(px, py, k, nb, warm, ws[0], d2 if want else np.zeros((1, 1)), want)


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


def test_both_instruction_sets_give_the_same_sets_bit_for_bit():
    if len(ISAS) < 2:
        pytest.skip("this CPU runs one instruction set")
    rng = np.random.default_rng(4)
    n, k = 50, 7
    px, py = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    nbs = {i: np.zeros((n, k), np.int64) for i in ISAS}
    d2s = {i: np.zeros((n, k)) for i in ISAS}
    for t in range(200):
        for i in ISAS:
            cknn.set_isa(i)
            _step(px, py, nbs[i], t > 0, d2s[i])
        assert np.array_equal(nbs["portable"], nbs["avx2"]) and np.array_equal(d2s["portable"], d2s["avx2"])
        px, py = px + rng.normal(0, 0.5, n), py + rng.normal(0, 0.5, n)
    cknn.set_isa()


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
        _knn_brute_all(pos[:, 0], pos[:, 1], 3, np.zeros((20, 3), np.int64), False, ws[0], np.zeros((1, 1)), False)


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
