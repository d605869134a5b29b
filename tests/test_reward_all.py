"""The compiled training rewards (``pssim_reward_all``, ``pssim_reward_all_f32`` in pssim/fast/_cknn.c)
against numpy, on every path this CPU runs: bit for bit against the same arithmetic written in numpy
(each operation rounded to the arrays' dtype), and close to :func:`pssim.model.rewards` (the
equation, docs/model.md section 7), including agents on the target (the cosine is 0 there)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pssim.fast.step import reward_all
from pssim.model import rewards

def scene(n, dtype, seed):
    """Old and new positions and headings, the target at t and t + 1; some agents end on the target
    and some start on it (the cosine's 0 cases)."""
    rng = np.random.default_rng(seed)
    t0, t1 = np.array([3.0, -2.0]), np.array([3.25, -1.5])
    old = rng.normal(0.0, 5.0, (n, 2))
    a = rng.uniform(-np.pi, np.pi, n)
    h_old = np.c_[np.cos(a), np.sin(a)]
    turn = rng.uniform(-0.5, 0.5, n)
    h_new = np.c_[np.cos(a + turn), np.sin(a + turn)]
    new = old + 0.7 * h_new
    new[::7] = t1  # on the target after the move
    old[3::11] = t0  # on the target before it
    f = lambda x: np.ascontiguousarray(x, dtype=dtype)  # noqa: E731
    return f(old), f(new), f(h_old), f(h_new), t0.astype(dtype), t1.astype(dtype)


def numpy_rewards(old, new, h_old, h_new, t0, t1, w_d, w_o, step, cos_th, cos_before, sign_dist, cone):
    """The kernel's arithmetic in numpy, in the arrays' dtype: (R, d_now)."""
    T = new.dtype.type
    w_d, w_o, step, cos_th = T(w_d), T(w_o), T(step), T(cos_th)
    d = t0[None, :] - old
    dp = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    dotb = h_old[:, 0] * d[:, 0] + h_old[:, 1] * d[:, 1]
    w = t1[None, :] - new
    dn = np.sqrt(w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1])
    dot = h_new[:, 0] * w[:, 0] + h_new[:, 1] * w[:, 1]
    num, den = (dotb, dp) if cos_before else (dot, dn)
    o = np.divide(num, den, out=np.zeros_like(num), where=den != 0)
    dd = dp - dn
    dterm = w_d * np.sign(dd) if sign_dist else w_d * dd / step
    R = dterm + w_o * o
    if cone:
        R = np.where((dot >= cos_th * dn) | (dn == 0), R, T(0))
    return R.astype(new.dtype), dn, dp, dotb


READINGS = list(itertools.product([False, True], [False, True], [False, True]))  # cos_before, sign, cone


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("n", [1, 5, 20, 50, 67])
def test_reward_all_equals_numpy(c_path, dtype, reading, n):
    cos_before, sign_dist, cone = reading
    old, new, h_old, h_new, t0, t1 = scene(n, dtype, n)
    w_d, w_o, step, cos_th = 0.7, 1.3, 0.7, np.cos(np.radians(10.0))
    want, dn, dp, dotb = numpy_rewards(old, new, h_old, h_new, t0, t1, w_d, w_o, step, cos_th, *reading)
    T = dtype
    live = np.ones(n, np.int64)
    live[1::4] = 0  # removed agents keep their distance
    dprev, R = dp.copy(), np.full(n, np.nan, dtype)
    reward_all(np.ascontiguousarray(new[:, 0]), np.ascontiguousarray(new[:, 1]), np.ascontiguousarray(h_new[:, 0]),
               np.ascontiguousarray(h_new[:, 1]), dprev, dotb.astype(dtype), R, live, T(t1[0]), T(t1[1]), T(w_d),
               T(w_o), T(step), T(cos_th), cos_before, sign_dist, cone)
    np.testing.assert_array_equal(R, want)
    np.testing.assert_array_equal(dprev, np.where(live != 0, dn, dp))


@pytest.mark.parametrize("reading", [(False, False), (True, False), (False, True), (True, True)])
def test_reward_all_is_the_models_equation(reading):
    """float64 rewards within rounding of pssim.model.rewards (which uses hypot and w_d * (D / step))."""
    cos_before, sign_dist = reading
    old, new, h_old, h_new, t0, t1 = scene(40, np.float64, 9)
    w_d, w_o, step = 0.7, 1.3, 0.7
    model = rewards(old, t0, new, h_new, t1, w_d, w_o, step, distance="sign" if sign_dist else "scaled",
                    cosine="before" if cos_before else "after", prev_headings=h_old)
    _, _, dp, dotb = numpy_rewards(old, new, h_old, h_new, t0, t1, w_d, w_o, step, 0.5, *reading, False)
    R = np.empty(40)
    reward_all(np.ascontiguousarray(new[:, 0]), np.ascontiguousarray(new[:, 1]), np.ascontiguousarray(h_new[:, 0]),
               np.ascontiguousarray(h_new[:, 1]), dp.copy(), dotb, R, np.ones(40, np.int64), t1[0], t1[1], w_d, w_o,
               step, 0.5, cos_before, sign_dist, False)
    np.testing.assert_allclose(R, model, rtol=1e-12, atol=1e-12)
    on = np.flatnonzero((new == t1).all(axis=1) if not cos_before else (old == t0).all(axis=1))
    assert on.size  # agents on the target, where the cosine is 0: R is the distance term alone
    dd = dp[on] - np.hypot(*(t1[None, :] - new[on]).T)
    np.testing.assert_allclose(R[on], w_d * (np.sign(dd) if sign_dist else dd / step), rtol=1e-12, atol=1e-12)


def test_short_arrays_are_refused():
    a = np.zeros(4)
    with pytest.raises(ValueError, match="shorter"):
        reward_all(a, a, a, a, a.copy(), a, np.zeros(3), np.ones(4, np.int64), 0.0, 0.0, 1.0, 1.0, 1.0, 0.9,
                   False, False, False)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_cone_includes_its_edge(c_path, dtype):
    """An agent heading straight at the target with cos_th = 1: dot == cos_th * d_now exactly, inside the cone
    (the model's >=), so its reward is kept."""
    z, one = np.zeros(1, dtype), np.ones(1, dtype)
    R, dprev = np.zeros(1, dtype), np.full(1, 4.0, dtype)
    T = dtype
    reward_all(z, z, one, z, dprev, z, R, np.ones(1, np.int64), T(3.0), T(0.0), T(1.0), T(1.0), T(1.0), T(1.0),
               False, False, True)
    assert R[0] == T(2.0)  # (4 - 3) / 1 + cos 1
