"""Queue and circling measures (docs/model.md section 15): the longitudinal order (reference
against hand-built configurations, fast path against the reference), its summary windows and
the circling figures on hand-made series, the target seeker, and the queue experiment.

Each window test plants values so that moving a window edge by one step changes the answer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssim.baselines import SeekerController
from pssim.baselines.seeker import SeekerConfigError
from pssim.config import AgentConfig, ScenarioConfig
from pssim.fast.knn import GRID_THRESHOLD
from pssim.fast.measure import order_step
from pssim.kinematic import KinematicWorld
from pssim.model import longitudinal_order
from pssim.policy import Policy
from pssim.rollout import RolloutResult, centroid_turns, rollout
from pssim.world import Observation


def _fast(p, h, target=(0.0, 0.0), grid=None):
    p = np.ascontiguousarray(p, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    out = np.empty(2)
    nn = np.empty((p.shape[0], 1), dtype=np.int64)
    order_step(p, h, float(target[0]), float(target[1]), p.shape[0] > GRID_THRESHOLD if grid is None else grid,
               nn, out)
    return out


def _cloud(n, seed, spread=100.0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-spread, spread, (n, 2))
    a = rng.uniform(-math.pi, math.pi, n)
    return p, np.column_stack([np.cos(a), np.sin(a)])


# -- the reference on hand-built configurations ------------------------------------------------
@pytest.mark.parametrize("angle", [0.0, 0.7, -2.0])
def test_a_single_file_gives_one(angle):
    e = np.array([math.cos(angle), math.sin(angle)])
    p = np.arange(10)[:, None] * 3.0 * e  # agents 3 apart on one line, all heading along it
    h = np.tile(e, (10, 1))
    assert longitudinal_order(p, h) == pytest.approx(1.0, abs=1e-12)
    h[::2] *= -1  # heading backwards along the file is still longitudinal
    assert longitudinal_order(p, h) == pytest.approx(1.0, abs=1e-12)


def test_a_line_abreast_gives_zero():
    p = np.column_stack([np.zeros(10), np.arange(10) * 3.0])  # a line along y
    h = np.tile([1.0, 0.0], (10, 1))  # all heading along x: across the line
    assert longitudinal_order(p, h) == pytest.approx(0.0, abs=1e-12)


def test_hand_computed_value_uses_the_nearest_neighbour_only():
    # agent 0 at the origin heading +x; nearest is agent 1 at 45 deg (distance 1), agent 2 straight
    # ahead further away (distance 2): |cos 45| = 0.7071 for agent 0 (1.0 if the wrong neighbour)
    p = np.array([[0.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5)], [2.0, 0.0]])
    h = np.tile([1.0, 0.0], (3, 1))
    # agent 1's nearest is agent 0 (distance 1 vs 1.47): |cos 45|; agent 2's nearest is agent 1:
    r = p[1] - p[2]
    expect = (2 * math.sqrt(0.5) + abs(r[0]) / math.hypot(*r)) / 3
    assert longitudinal_order(p, h) == pytest.approx(expect, abs=1e-12)


def test_ties_go_to_the_lower_index():
    # agent 0 has two nearest neighbours at distance 1: agent 1 beside it (cos 0) and agent 2
    # ahead (cos 1); the lower index (agent 1) counts, so agent 0 contributes 0, not 1
    p = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    h = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    # agent 1: nearest agent 0 (distance 1, straight behind: 1); agent 2: nearest agent 0
    # (distance 1, beside: 0)
    assert longitudinal_order(p, h) == pytest.approx(1 / 3, abs=1e-12)
    assert _fast(p, h)[0] == pytest.approx(1 / 3, abs=1e-12)


def test_undefined_terms_are_left_out_and_none_left_is_nan():
    p = np.array([[0.0, 0.0], [0.0, 0.0], [10.0, 0.0], [12.0, 0.0]])  # 0 and 1 coincide
    h = np.tile([1.0, 0.0], (4, 1))
    assert longitudinal_order(p, h) == pytest.approx(1.0)  # agents 2 and 3 only (N' = 2)
    h[2] = 0.0  # a zero heading: only agent 3 is left
    assert longitudinal_order(p, h) == pytest.approx(1.0)
    assert math.isnan(longitudinal_order(p[:1], h[:1]))
    assert math.isnan(_fast(p[:1], h[:1])[0])
    assert _fast(p, h)[0] == pytest.approx(1.0)


def test_an_isotropic_cloud_gives_two_over_pi():
    vals = [longitudinal_order(*_cloud(400, s)) for s in range(10)]
    # 4000 terms of |cos u|, u uniform: sd 0.308 each, so the mean's sd is about 0.005
    assert np.mean(vals) == pytest.approx(2 / math.pi, abs=0.02)
    # a polarised cloud (every heading +x) is isotropic in the neighbour direction as well
    p, _ = _cloud(400, 99)
    assert longitudinal_order(p, np.tile([1.0, 0.0], (400, 1))) == pytest.approx(2 / math.pi, abs=0.05)


# -- the fast path against the reference ------------------------------------------------------
@pytest.mark.parametrize("n,seed", [(2, 0), (7, 1), (50, 2), (200, 3)])
def test_fast_order_equals_the_model_on_random_states(n, seed):
    p, h = _cloud(n, seed)
    h *= np.random.default_rng(seed).uniform(0.5, 2.0, (n, 1))  # headings need not be unit
    out = _fast(p, h, target=(30.0, -40.0))
    assert out[0] == pytest.approx(longitudinal_order(p, h), rel=0, abs=1e-12)
    assert out[1] == pytest.approx(np.hypot(p[:, 0] - 30.0, p[:, 1] + 40.0).mean(), rel=1e-12)


def test_grid_and_brute_force_give_the_same_order():
    p, h = _cloud(GRID_THRESHOLD + 100, 5)
    ref = longitudinal_order(p, h)
    assert _fast(p, h, grid=True)[0] == pytest.approx(ref, abs=1e-12)
    assert _fast(p, h, grid=False)[0] == pytest.approx(ref, abs=1e-12)


def test_rollout_records_the_models_order_centroid_and_target_distance():
    sc = ScenarioConfig(N=30, steps=150, R0=40.0, target=(200.0, 0.0), arrival_radius=30.0)
    H = np.random.default_rng(3).uniform(0.1, 3.0, (9, 15))
    res = rollout(KinematicWorld(sc), Policy.from_agent_config(AgentConfig(), H=H), seed=5, record_positions_every=1)
    ref = [longitudinal_order(p, h) for p, h in zip(res.positions, res.headings)]
    assert res.longitudinal_order.shape == (151,)
    assert np.allclose(res.longitudinal_order, ref, rtol=0, atol=1e-12)
    assert np.allclose(res.centroid, res.positions.mean(axis=1), rtol=0, atol=1e-9)
    dist = np.hypot(res.positions[..., 0] - 200.0, res.positions[..., 1]).mean(axis=1)
    assert np.allclose(res.target_distance_mean, dist, rtol=1e-12)
    s = res.summary()
    lo, hi = s["steady_window"]
    assert s["longitudinal_order_steady"] == pytest.approx(np.mean(ref[lo:hi + 1]), rel=1e-12)
    assert s["longitudinal_order_mean"] == pytest.approx(np.mean(ref), rel=1e-12)


# -- summary windows on hand-made series --------------------------------------------------------
def make(steps=100, align=10, arrivals=(50, 60), order=None, centroid=None, tdist=None):
    n = len(arrivals)
    return RolloutResult(
        seed=7, t=np.arange(steps + 1), polarization=np.full(steps + 1, 0.5), elongation=np.ones(steps + 1),
        centroid_distance=np.linspace(100.0, 0.0, steps + 1), arrival_step=np.asarray(arrivals, dtype=np.int64),
        path_length=np.full(n, 10.0), state_counts=np.zeros(9, np.int64), action_counts=np.zeros(15, np.int64),
        align_step=align, longitudinal_order=None if order is None else np.asarray(order, float),
        centroid=None if centroid is None else np.asarray(centroid, float),
        target_distance_mean=None if tdist is None else np.asarray(tdist, float))


def test_order_steady_is_the_mean_over_the_elongation_steady_window():
    # first arrival 50 -> window [10, 40]: 1.0 inside, 0 outside; one step more or less on
    # either side changes the mean (30/31 or 31/32 instead of 1)
    order = np.zeros(101)
    order[10:41] = 1.0
    s = make(arrivals=(60, 50), order=order).summary()
    assert s["steady_window"] == [10, 40]
    assert s["longitudinal_order_steady"] == 1.0
    assert s["longitudinal_order_mean"] == pytest.approx(31 / 101)


@pytest.mark.parametrize("edge", [9, 41])
def test_order_one_step_outside_the_steady_window_does_not_count(edge):
    order = np.full(101, 0.5)
    order[edge] = 100.0
    assert make(arrivals=(50,), order=order).summary()["longitudinal_order_steady"] == 0.5


def test_order_steady_without_arrival_runs_to_the_end_and_nan_is_left_out():
    order = np.full(101, 0.25)
    order[100] = 0.75  # the last step is in the window
    order[0] = np.nan
    s = make(arrivals=(-1,), order=order).summary()
    assert s["longitudinal_order_steady"] == pytest.approx((90 * 0.25 + 0.75) / 91)
    assert s["longitudinal_order_mean"] == pytest.approx((99 * 0.25 + 0.75) / 100)


def test_order_steady_is_none_when_the_steady_window_is_empty():
    s = make(arrivals=(5, 8), order=np.ones(101)).summary()
    assert s["longitudinal_order_steady"] is None and s["longitudinal_order_mean"] == 1.0


def test_no_series_gives_none():
    s = make().summary()
    for k in ("longitudinal_order_steady", "longitudinal_order_mean", "circling_turn_rate", "circling_turn_rate_abs",
              "circling_handedness", "ring_radius"):
        assert s[k] is None


def _circle(steps, omega, start, r=50.0):
    """centroid on a circle: angle omega * (t - start) from step ``start`` on, fixed before"""
    t = np.arange(steps + 1)
    ang = omega * np.clip(t - start, 0, None)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def test_turn_rate_of_a_centroid_on_a_circle():
    # from the last arrival (60) the centroid runs counter-clockwise at 0.05 rad per step
    s = make(arrivals=(50, 60), centroid=_circle(100, 0.05, 60)).summary()
    assert s["circling_turn_rate"] == pytest.approx(0.05, rel=1e-9)
    assert s["circling_handedness"] == 1.0
    s = make(arrivals=(50, 60), centroid=_circle(100, -0.05, 60)).summary()
    assert s["circling_turn_rate"] == pytest.approx(-0.05, rel=1e-9)
    assert s["circling_turn_rate_abs"] == pytest.approx(0.05, rel=1e-9)
    assert s["circling_handedness"] == -1.0


def _kinked(kink_at, steps=100, first=(0.0, 1.0), then=(1.0, 0.0)):
    """centroid moving along ``first`` one unit per step up to step kink_at, then along ``then``:
    d(t) = first for t <= kink_at, d(t) = then after, so the only turn is at t = kink_at + 1"""
    d = np.array([first if t <= kink_at else then for t in range(1, steps + 1)], dtype=float)
    return np.r_[np.zeros((1, 2)), np.cumsum(d, axis=0)]


def test_turn_window_uses_only_centroids_from_the_last_arrival_on():
    # d(60) = +y, d(61) = +x: the -90 deg turn from d(60) to d(61) needs c(59), outside the window
    # [60, 100], so the turn rate is 0; a window one step earlier ([59, 100]) counts it
    c = _kinked(60)
    s = make(arrivals=(50, 60), centroid=c).summary()
    assert s["circling_turn_rate"] == 0.0 and s["circling_handedness"] == 0.0
    s = make(arrivals=(50, 59), centroid=c).summary()
    assert s["circling_turn_rate"] == pytest.approx(-(math.pi / 2) / 40)  # turns at t = 61..100
    assert s["circling_handedness"] == pytest.approx(-1 / 40)


def test_turn_window_includes_the_last_step():
    s = make(arrivals=(50, 60), centroid=_kinked(99, first=(1.0, 0.0), then=(0.0, 1.0))).summary()
    assert s["circling_turn_rate"] == pytest.approx((math.pi / 2) / 39)  # turns at t = 62..100


def test_first_arrival_is_used_when_not_everyone_arrived():
    s = make(arrivals=(40, -1), centroid=_circle(100, 0.02, 40), tdist=np.r_[np.full(40, 99.0), np.full(61, 3.0)]
             ).summary()
    assert s["circling_turn_rate"] == pytest.approx(0.02, rel=1e-9)
    assert s["ring_radius"] == 3.0


def test_ring_radius_is_the_mean_target_distance_from_the_last_arrival_to_the_end():
    tdist = np.full(101, 5.0)
    tdist[59] = 1000.0  # one step before the window
    tdist[100] = 7.0  # the last step counts
    s = make(arrivals=(50, 60), tdist=tdist).summary()
    assert s["ring_radius"] == pytest.approx((40 * 5.0 + 7.0) / 41)


def test_circling_is_none_without_arrival_or_when_arrival_is_the_last_step():
    kw = dict(centroid=_circle(100, 0.05, 0), tdist=np.ones(101))
    for arr in ((-1, -1), (100, 100)):
        s = make(arrivals=arr, **kw).summary()
        assert s["circling_turn_rate"] is None and s["ring_radius"] is None and s["circling_handedness"] is None
        assert s["circling_turn_rate_abs"] is None


def test_centroid_turns_skip_zero_displacements():
    c = np.array([[0, 0], [1, 0], [1, 0], [1, 1], [2, 1], [2, 1]], dtype=float)  # stops twice
    # displacements +x, 0, +y, +x, 0: only the +y -> +x turn (-90 deg) has both nonzero
    assert np.allclose(centroid_turns(c), [-math.pi / 2])
    zigzag = np.array([[0, 0], [1, 0], [2, 1], [3, 1], [4, 2], [5, 2]], dtype=float)
    assert np.allclose(centroid_turns(zigzag), [math.pi / 4, -math.pi / 4, math.pi / 4, -math.pi / 4])
    assert centroid_turns(c[:2]).size == 0


def test_handedness_is_the_share_of_ccw_minus_cw_turns():
    # displacements at 0, 45, 90, 45, 45 deg (integer vectors, exact): turns +45, +45, -45, 0
    # (the zero turn counts in n only)
    d = np.array([[1, 0], [1, 1], [0, 1], [1, 1], [1, 1]], dtype=float)
    c = np.r_[np.zeros((96, 2)), np.cumsum(d, axis=0)]  # c(95) = 0; d(96..100) in the window [95, 100]
    s = make(arrivals=(95, 95), centroid=c).summary()
    assert s["circling_handedness"] == pytest.approx(0.25)  # (2 - 1) / 4
    assert s["circling_turn_rate"] == pytest.approx(math.radians(45) / 4)


# -- the target seeker ---------------------------------------------------------------------------
def _obs(p, h, target=(100.0, 0.0)):
    p = np.asarray(p, float)
    return Observation(t=0, positions=p, headings=np.asarray(h, float), speeds=np.ones(len(p)),
                       target=np.asarray(target, float))


def test_seeker_turns_towards_the_target_by_at_most_theta_max():
    ang = np.radians([0.0, 10.0, -20.0, 34.0, 90.0, -120.0, 179.0])
    h = np.column_stack([np.cos(ang), np.sin(ang)])
    p = np.zeros((7, 2))  # the target lies along +x from every agent: the turn wanted is -ang
    turns, states, actions = SeekerController().decide(_obs(p, h), np.random.default_rng(0), None)
    assert np.allclose(turns, np.clip(-ang, -math.radians(35), math.radians(35)), atol=1e-12)
    assert states.dtype == np.int64 and actions.tolist() == [0] * 7
    turns5 = SeekerController(theta_max_deg=5).decide(_obs(p, h), None, None)[0]
    assert np.allclose(turns5, np.clip(-ang, -math.radians(5), math.radians(5)), atol=1e-12)


def test_seeker_ignores_its_neighbours():
    rng = np.random.default_rng(1)
    p = rng.uniform(-20, 20, (12, 2))
    h = np.tile([0.0, 1.0], (12, 1))
    t1 = SeekerController().decide(_obs(p, h), None, None)[0]
    h2 = h.copy()
    h2[1:] = [[-1.0, 0.0]]  # everyone else turned round: agent 0's turn is unchanged
    p2 = p.copy()
    p2[1:] += 7.0
    assert SeekerController().decide(_obs(p2, h2), None, None)[0][0] == t1[0]


def test_seeker_sensory_noise_rotates_the_target_direction():
    p, h = np.zeros((2, 2)), np.tile([1.0, 0.0], (2, 1))
    noise = np.array([[0.5, 0.1], [0.0, -0.2]])
    turns = SeekerController().decide(_obs(p, h), None, noise)[0]
    assert np.allclose(turns, [0.1, -0.2])


@pytest.mark.parametrize("kw", [dict(theta_max_deg=0), dict(theta_max_deg=200), dict(theta_max_deg=float("nan")),
                                dict(noise_width_deg=-1), dict(k=0)])
def test_seeker_rejects_bad_parameters(kw):
    with pytest.raises(SeekerConfigError):
        SeekerController(**kw)


def test_seeker_converges_on_the_target_in_a_rollout():
    sc = ScenarioConfig(N=20, steps=400, R0=30.0, target=(150.0, 100.0), arrival_radius=20.0)
    res = rollout(KinematicWorld(sc), SeekerController(k=7), seed=3)
    s = res.summary()
    assert s["success"] and s["polarization_aligned"] > 0.95


def test_seeker_crosses_processes_as_plain_data():
    import json

    from evaluation.experiments.sweep import build_controller, controller_spec

    c = SeekerController(theta_max_deg=20.0, noise_width_deg=6.0, k=3, theta_th_deg=12.0)
    back = build_controller(json.loads(json.dumps(controller_spec(c))))
    assert isinstance(back, SeekerController) and back.describe() == c.describe() and back.theta_th_deg == 12.0
    rng = np.random.default_rng(4)
    obs = _obs(rng.uniform(-10, 10, (8, 2)), np.tile([0.0, 1.0], (8, 1)))
    t1, s1, _ = c.decide(obs, np.random.default_rng(1), None)
    t2, s2, _ = back.decide(obs, np.random.default_rng(1), None)
    assert np.array_equal(t1, t2) and np.array_equal(s1, s2)
    assert not np.allclose(t1, SeekerController(theta_max_deg=20.0, k=3).decide(obs, None, None)[0])  # noise on
