"""The compiled percept, draw and move (``pssim_percept_all``, ``pssim_bin_states``, ``pssim_pick_all``,
``pssim_act_all`` and their ``_f32`` entries in pssim/fast/_cknn.c) on every path this CPU runs.

float64: against :mod:`pssim.model` (the equations, docs/model.md sections 2-4), bit for bit. float32:
against the same arithmetic written in numpy float32 (each operation rounded to float32), bit for bit.
The cases that decide a bin or a draw are built in: vectors exactly on the cone's edge, zero vectors
(an agent on the target, neighbour headings that cancel), uniforms 0 and just below 1, rows whose
length is not a multiple of the vector width (m = 1 .. 17), frozen agents (live = 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssim.fast.step import act_all_raw, bin_states, percept_all, pick_all, row_cumsums
from pssim.model import action_turns_rad, bin_vectors, move, percept_states, sample_actions
from pssim.model.percept import knn_indices


def swarm(n, seed, dtype=np.float64):
    """Positions, unit headings, a target; agent 0 on the target, agents 1 and 2 with opposite
    headings sharing their neighbours (so some neighbour sums cancel exactly)."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(0.0, 3.0, (n, 2))
    a = rng.uniform(-np.pi, np.pi, n)
    head = np.c_[np.cos(a), np.sin(a)]
    target = np.array([1.5, -0.5])
    pos[0] = target
    if n > 4:
        head[2] = -head[1]
    return pos.astype(dtype), head.astype(dtype), target.astype(dtype)


def cols(x):
    return np.ascontiguousarray(x[:, 0]), np.ascontiguousarray(x[:, 1])


def f32_states(pos, head, target, nbrs, cos_th):
    """The exact percept's arithmetic in numpy float32."""
    f = np.float32
    u = np.zeros((pos.shape[0], 2), f)
    for s in range(nbrs.shape[1]):  # added in set order, as the kernel adds them
        u = u + head[nbrs[:, s]]
    w = target[None, :] - pos

    def b(r):
        nrm = np.sqrt(r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1])
        al = (head[:, 0] * r[:, 0] + head[:, 1] * r[:, 1] >= f(cos_th) * nrm) | (nrm == 0)
        left = head[:, 0] * r[:, 1] - head[:, 1] * r[:, 0] > 0
        return np.where(al, 1, np.where(left, 2, 0))

    return 3 * b(u) + b(w)


@pytest.mark.parametrize("n,k", [(2, 1), (5, 3), (20, 7), (50, 7), (300, 12), (600, 5)])
@pytest.mark.parametrize("theta_deg", [10.0, 45.0, 90.0])
def test_percept_all_equals_the_model(c_path, n, k, theta_deg):
    pos, head, target = swarm(n, n + k)
    th = math.radians(theta_deg)
    nbrs = np.ascontiguousarray(knn_indices(pos, k), dtype=np.int64)
    out = np.empty(n, np.int64)
    percept_all(*cols(pos), *cols(head), nbrs, float(target[0]), float(target[1]), math.cos(th), th, np.zeros((1, 2)),
                False, out)
    np.testing.assert_array_equal(out, percept_states(pos, head, target, k, th))


@pytest.mark.parametrize("n,k", [(5, 3), (50, 7), (600, 5)])
def test_percept_all_float32_equals_float32_numpy(c_path, n, k):
    pos, head, target = swarm(n, 3 * n + k, np.float32)
    th = math.radians(30.0)
    nbrs = np.ascontiguousarray(knn_indices(pos.astype(np.float64), k), dtype=np.int64)
    out = np.empty(n, np.int64)
    percept_all(*cols(pos), *cols(head), nbrs, target[0], target[1], np.float32(math.cos(th)), np.float32(th),
                np.zeros((1, 2), np.float32), False, out)
    np.testing.assert_array_equal(out, f32_states(pos, head, target, nbrs, math.cos(th)))


def test_the_cone_edge_and_zero_vectors_bin_as_the_model_does(c_path):
    """Vectors exactly on the cone's edge (h.r == cos_th |r| in float64) are aligned, as are zero vectors."""
    th = math.radians(45.0)
    c, s = math.cos(th), math.sin(th)
    h = np.array([[1.0, 0.0]] * 6)
    r = np.array([[c, s], [c, -s], [0.0, 0.0], [c, s * 1.0000001], [-1.0, 1e-300], [-1.0, -1e-300]]) * 4.0
    want = bin_vectors(h, r, th)
    assert list(want) == [1, 1, 1, 2, 2, 0]
    out = np.empty(6, np.int64)
    hx, hy = cols(h)
    rx, ry = cols(r)
    bin_states(hx, hy, rx, ry, rx, ry, math.cos(th), out)
    np.testing.assert_array_equal(out, 3 * want + want)


def test_bin_states_reads_a_ring_slot_with_its_stride(c_path):
    """bin_states on the (N, 6) rows of a latency ring (stride 6) equals it on separate arrays."""
    rng = np.random.default_rng(4)
    ring = rng.normal(size=(3, 40, 6))
    ring[1, ::5, 2:4] = 0.0  # zero neighbour vectors
    th = math.radians(20.0)
    a, b = np.empty(40, np.int64), np.empty(40, np.int64)
    r = ring[1]
    bin_states(r[:, 0], r[:, 1], r[:, 2], r[:, 3], r[:, 4], r[:, 5], math.cos(th), a)
    sep = [np.ascontiguousarray(r[:, j]) for j in range(6)]
    bin_states(*sep, math.cos(th), b)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, 3 * bin_vectors(r[:, 0:2], r[:, 2:4], th) + bin_vectors(r[:, 0:2], r[:, 4:6], th))
    with pytest.raises(ValueError, match="one positive stride"):
        bin_states(r[:, 0], sep[1], r[:, 2], r[:, 3], r[:, 4], r[:, 5], math.cos(th), a)


@pytest.mark.parametrize("m", list(range(1, 18)))
def test_pick_all_equals_the_model(c_path, m):
    rng = np.random.default_rng(m)
    H = rng.uniform(0.001, 5.0, (9, m))
    H[4, : m // 2] = 1e-3  # small leading entries
    n = 2000
    states = rng.integers(0, 9, n).astype(np.int64)
    u = rng.random(n)
    u[:9] = 0.0
    u[9:18] = np.nextafter(1.0, 0.0)
    cum = np.empty(9 * m)
    row_cumsums(H.reshape(-1), cum, 9, m)
    acts = np.empty(n, np.int64)
    pick_all(cum, states, u, m, acts)
    np.testing.assert_array_equal(acts, sample_actions(H, states, u))


@pytest.mark.parametrize("m", [1, 7, 8, 9, 15, 16, 17])
def test_pick_all_float32_equals_float32_numpy(c_path, m):
    rng = np.random.default_rng(100 + m)
    H = rng.uniform(0.001, 5.0, (9, m)).astype(np.float32)
    cum = np.cumsum(H, axis=1, dtype=np.float32)  # left to right in float32, as row_cumsums adds
    n = 1000
    states = rng.integers(0, 9, n).astype(np.int64)
    u = rng.random(n, dtype=np.float32)
    acts = np.empty(n, np.int64)
    pick_all(np.ascontiguousarray(cum.reshape(-1)), states, u, m, acts)
    x = u * cum[states, m - 1]
    want = np.minimum((cum[states] <= x[:, None]).sum(axis=1), m - 1)
    np.testing.assert_array_equal(acts, want)


def test_pick_all_refuses_a_state_outside_the_table():
    cum = np.arange(1.0, 10.0 * 3 - 2.0)[:27]
    with pytest.raises(ValueError, match="outside 0..8"):
        pick_all(cum, np.array([0, 9], np.int64), np.zeros(2), 3, np.empty(2, np.int64))
    with pytest.raises(ValueError, match="C-contiguous"):
        pick_all(cum, np.zeros(4, np.int64)[::2], np.zeros(2), 3, np.empty(2, np.int64))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("do_percept", [True, False])
@pytest.mark.parametrize("cos_before", [False, True])
def test_act_all_is_percept_draw_count_and_move(c_path, dtype, do_percept, cos_before):
    """One step of act_all_raw equals the reference's percept, draw, counts and move (float64 bit
    for bit; float32 against the same in float32 numpy), with frozen agents kept where they are."""
    n, k, m = 50, 7, 15
    pos, head, target = swarm(n, 7, dtype)
    th = math.radians(25.0)
    nbrs = np.ascontiguousarray(knn_indices(pos.astype(np.float64), k), dtype=np.int64)
    rng = np.random.default_rng(8)
    H = rng.uniform(0.01, 3.0, (9, m)).astype(dtype)
    cum = np.empty(9 * m, dtype)
    row_cumsums(H.reshape(-1), cum, 9, m)
    u = rng.random(n).astype(dtype)
    turns = action_turns_rad(m, 8.0)
    cos_a, sin_a = np.cos(turns).astype(dtype), np.sin(turns).astype(dtype)
    live = np.ones(n, np.int64)
    live[5::9] = 0
    step = dtype(0.35)
    if dtype is np.float64:
        want_states = percept_states(pos, head, target, k, th)
    else:
        want_states = f32_states(pos, head, target, nbrs, math.cos(th))
    states = np.empty(n, np.int64) if do_percept else want_states.astype(np.int64)
    want_acts = sample_actions(H.astype(np.float64), want_states, u.astype(np.float64)) if dtype is np.float64 else None
    px, py = cols(pos)
    hx, hy = cols(head)
    acts, dotb = np.empty(n, np.int64), np.zeros(n, dtype)
    sc, ac = np.zeros(9, np.int64), np.zeros(m, np.int64)
    act_all_raw(nbrs, px, py, hx, hy, target[0], target[1], dtype(math.cos(th)), do_percept, states, cum, u, cos_a,
                sin_a, live, acts, sc, ac, dotb, step, cos_before)
    np.testing.assert_array_equal(states, want_states)
    if want_acts is None:  # float32: the draw in float32 numpy
        c2 = cum.reshape(9, m)
        x = u * c2[want_states, m - 1]
        want_acts = np.minimum((c2[want_states] <= x[:, None]).sum(axis=1), m - 1)
    on = live != 0
    np.testing.assert_array_equal(acts[on], want_acts[on])
    assert (acts[~on] == 0).all()
    np.testing.assert_array_equal(sc, np.bincount(want_states[on], minlength=9))
    np.testing.assert_array_equal(ac, np.bincount(want_acts[on], minlength=m))
    if dtype is np.float64:
        new_p, new_h = move(pos, head, turns[want_acts], float(step))
    else:  # the kernel's rotation by the table's cos and sin, in float32
        c, s = cos_a[want_acts], sin_a[want_acts]
        new_h = np.c_[c * head[:, 0] - s * head[:, 1], s * head[:, 0] + c * head[:, 1]]
        new_p = np.c_[pos[:, 0] + step * new_h[:, 0], pos[:, 1] + step * new_h[:, 1]]
    new_p[~on], new_h[~on] = pos[~on], head[~on]
    np.testing.assert_array_equal(np.c_[px, py], new_p)
    np.testing.assert_array_equal(np.c_[hx, hy], new_h)
    if cos_before:
        d = target[None, :] - pos
        np.testing.assert_array_equal(dotb, head[:, 0] * d[:, 0] + head[:, 1] * d[:, 1])
    else:
        assert (dotb == 0).all()


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("m", [2, 3, 4, 5, 8, 9, 15, 16, 17])
def test_pick_all_breaks_an_exact_tie_upwards(c_path, dtype, m):
    """u * total equal to a running sum (all in powers of two: exact) picks the next action, the
    model's 'smallest a with cum[a] > u * total', at every position of the row (each vector lane
    and the scalar tail)."""
    H = np.ones((9, m), dtype)
    total = float(m)
    for a in range(m - 1):  # a tie at cum[a] = a + 1
        u = dtype((a + 1) / total)
        if float(u) * total != a + 1:  # not exact in this dtype: no tie to test
            continue
        states = np.arange(9, dtype=np.int64)
        cum = np.ascontiguousarray(np.cumsum(H, axis=1, dtype=dtype).reshape(-1))
        acts = np.empty(9, np.int64)
        pick_all(cum, states, np.full(9, u, dtype), m, acts)
        assert (acts == a + 1).all(), (m, a, acts)
        if dtype is np.float64:
            np.testing.assert_array_equal(acts, sample_actions(H, states, np.full(9, u)))


def _loop_args(n=12, k=3, m=5, steps=4):
    from pssim.fast.knn import knn_workspace

    rng = np.random.default_rng(0)
    a = {"px": rng.random(n), "py": rng.random(n), "hx": rng.random(n), "hy": rng.random(n),
         "nbrs": np.zeros((n, k), np.int64), "U": rng.random((steps, n)), "nsteps": steps, "cos_a": np.ones(m),
         "sin_a": np.zeros(m), "scount": np.zeros(9, np.int64), "acount": np.zeros(m, np.int64), "ns": 9,
         "row": knn_workspace(n, k)[0], "nd2": np.zeros((1, 1)), "want_d2": False, "use_grid": False}
    return a


def test_the_fused_loops_check_their_arrays_once():
    """check_loop_arrays passes the arrays the loops are given and refuses each precondition the
    unchecked passes rely on."""
    from pssim.fast.step import check_loop_arrays

    check_loop_arrays(**_loop_args())
    bad = [("px", np.random.default_rng(1).random(24)[::2], "C-contiguous"),
           ("U", np.random.default_rng(1).random((4, 24))[:, ::2], "C-contiguous"),
           ("hy", np.zeros(11), "shape"), ("U", np.zeros((3, 12)), "shape"), ("U", np.zeros((4, 11)), "shape"),
           ("sin_a", np.zeros(4), "shape"), ("scount", np.zeros(8, np.int64), "shape"), ("ns", 8, "shape"),
           ("row", np.zeros(10), "shape"), ("want_d2", True, "shape")]
    for key, value, what in bad:
        args = _loop_args()
        args[key] = value
        with pytest.raises(ValueError, match=what):
            check_loop_arrays(**args)
    args = _loop_args()
    args["row"], args["use_grid"] = np.zeros(10), True  # the grid does not use the brute force's workspace
    check_loop_arrays(**args)


def test_the_public_passes_refuse_bad_arrays():
    from pssim.fast.step import reward_all

    n = 6
    z = np.zeros(n)
    nb = np.zeros((n, 2), np.int64)
    out = np.empty(n, np.int64)
    with pytest.raises(ValueError, match="C-contiguous"):
        percept_all(np.zeros(2 * n)[::2], z, z, z, nb, 0.0, 0.0, 0.5, 1.0, np.zeros((1, 2)), False, out)
    with pytest.raises(ValueError, match="shorter"):
        percept_all(z, z[:4], z, z, nb, 0.0, 0.0, 0.5, 1.0, np.zeros((1, 2)), False, out)
    live = np.ones(n, np.int64)
    with pytest.raises(ValueError, match="C-contiguous"):
        reward_all(z, z, z, z, z.copy(), z, np.zeros(2 * n)[::2], live, 0.0, 0.0, 1.0, 1.0, 1.0, 0.5, False, False,
                   False)
    with pytest.raises(ValueError, match="shorter"):
        reward_all(z, z, z, z, z.copy(), z[:3], z.copy(), live, 0.0, 0.0, 1.0, 1.0, 1.0, 0.5, False, False, False)
