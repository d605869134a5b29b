"""The compiled H update (``pssim_h_update``, ``pssim_h_update_f32`` in pssim/fast/_cknn.c) against a
numpy reference of the same equation and order (docs/model.md section 6), on every path this CPU runs.

The reference adds R_i G_i in agent order from 0.0, scales by inv_c, divides by div_n (these in the
glow's dtype), damps and floors H at h_min (strictly greater kept; in float64, H's dtype in either
precision), then the row sums left to right (float64 totals, stored in the glow's dtype): each numpy
operation is rounded as each C operation is (no fused multiply-adds), so the results are equal bit for
bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from pssim.fast.step import h_update

def reference(H, G, R, ns, m, gamma, h_min, div_n, inv_c):
    """(H, cum) after one update, in numpy: the sum, inv_c and div_n in G's dtype, H's additions and
    the row sums' totals in float64 (cum in G's dtype)."""
    f = G.dtype.type
    upd = np.zeros(G.shape[1], G.dtype)
    for i in range(G.shape[0]):
        upd = upd + R[i] * G[i]
    upd = upd[:ns * m]
    if inv_c != 1:
        upd = upd * f(inv_c)
    if div_n != 1:
        upd = upd / f(div_n)
    h = (H[:ns * m] - gamma * (H[:ns * m] - 1.0)) + upd.astype(np.float64)
    h = np.where(h > h_min, h, h_min).astype(np.float64)
    cum = np.empty(ns * m, G.dtype)
    for s in range(ns):
        run = 0.0
        for a in range(m):
            run = run + h[s * m + a]
            cum[s * m + a] = run
    return h, cum


CASES = [  # n agents, m actions (P = 9 m padded to a multiple of 8), gamma, h_min, div_n, inv_c
    (1, 15, 1e-4, 1e-3, 1.0, 1.0),
    (3, 2, 0.0, 1.0, 1.0, 2.0 ** -7),
    (20, 15, 1e-4, 1e-3, 1.0, 2.0 ** -300),
    (50, 15, 1e-4, 1e-3, 50.0, 2.0 ** -20),
    (33, 7, 0.5, 0.9, 33.0, 1.0),
    (64, 29, 1e-3, 1e-3, 1.0, 0.5),
]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("case", CASES)
def test_h_update_equals_the_reference(c_path, dtype, case):
    n, m, gamma, h_min, div_n, inv_c = case
    if dtype is np.float32 and inv_c < 2.0 ** -100:
        inv_c = 2.0 ** -30  # float32's range
    ns = 9
    P = -(-ns * m // 8) * 8
    rng = np.random.default_rng(n * 100 + m)
    G = np.zeros((n, P), dtype)
    G[:, :ns * m] = rng.exponential(1.0, (n, ns * m)) * rng.choice([0.0, 1.0, 2.0 ** 20], (n, ns * m))
    R = rng.normal(0.0, 1.0, n).astype(dtype)
    H = rng.random(ns * m) * 3
    H[::5] = h_min  # entries at the floor, some pushed below it
    want_h, want_cum = reference(H.copy(), G, R, ns, m, gamma, h_min, div_n, inv_c)
    upd, cum = np.empty(P, dtype), np.empty(ns * m, dtype)
    f = dtype
    h_update(H, G, R, upd, cum, ns, m, gamma, h_min, f(div_n), f(inv_c))
    assert H.dtype == np.float64 and cum.dtype == dtype
    np.testing.assert_array_equal(H, want_h)
    np.testing.assert_array_equal(cum, want_cum)
    assert (H >= h_min).all()


def test_float32_glow_adds_to_float64_h(c_path):
    """Late in a paper run H reaches ~3e5, where float32's spacing is 1/32: an update of 0.01 per step
    would vanish in float32 H. With float32 glow H stays float64 and takes every update (this fails
    when the f32 entry rounds H, or the sum, to float32 before the addition)."""
    ns, m, P = 9, 15, 136
    G = np.zeros((2, P), np.float32)
    G[:, :ns * m] = 1.0
    R = np.array([0.004, 0.006], np.float32)
    H = np.full(ns * m, 3.0e5)
    upd, cum = np.empty(P, np.float32), np.empty(ns * m, np.float32)
    for _ in range(100):
        h_update(H, G, R, upd, cum, ns, m, 0.0, 1e-3, np.float32(1.0), np.float32(1.0))
    np.testing.assert_allclose(H, 3.0e5 + 100 * float(np.float32(0.004) + np.float32(0.006)), rtol=0, atol=1e-6)
    assert cum[m - 1] == np.float32(m * H[0])


def test_a_wrong_summation_order_is_seen():
    """The reference's agent order matters at these magnitudes: a reversed sum differs (so the test
    above would see a C sum in another order)."""
    rng = np.random.default_rng(5)
    n, m, ns, P = 50, 15, 9, 136
    G = np.zeros((n, P))
    G[:, :135] = rng.exponential(1.0, (n, 135)) * rng.choice([1.0, 2.0 ** 20], (n, 135))
    R = rng.normal(0.0, 1.0, n)
    H = rng.random(135) * 3
    a, _ = reference(H.copy(), G, R, ns, m, 1e-4, 1e-3, 1.0, 2.0 ** -20)
    b, _ = reference(H.copy(), G[::-1], R[::-1], ns, m, 1e-4, 1e-3, 1.0, 2.0 ** -20)
    assert not np.array_equal(a, b)


def test_short_or_strided_arrays_are_refused():
    G, R, H = np.zeros((4, 8)), np.zeros(4), np.ones(9)
    with pytest.raises(ValueError, match="shorter"):
        h_update(H, G, R[:3], np.empty(8), np.empty(9), 9, 1, 0.0, 1e-3, 1.0, 1.0)
    with pytest.raises(ValueError, match="C-contiguous"):
        h_update(np.ones(18)[::2], G, R, np.empty(8), np.empty(9), 9, 1, 0.0, 1e-3, 1.0, 1.0)
