"""The fused frozen rollout (pssim.fast.rollout) against the World-interface rollout, and the dispatch.

``rollout(..., path="fast")`` and ``rollout(..., path="world")`` on the same world, policy and
seed must give the same RolloutResult: every per-step series, arrival, path, count and recorded
position bit for bit, and so the same summary. Cases: several seeds, sensory noise, a moving
target, N above the kNN grid threshold, chunk boundaries of the random draws, no steps at all.
Decisions are compared step by step too: the World path's states and actions (an observer)
against the fast path's actions read back from its headings and its states recomputed by the
reference model from its positions.

The dispatch (:func:`pssim.rollout.fast_path_refusal`): the fast path exactly for a PS policy
in a plain KinematicWorld with no perception model, arena, actuation, faults, unknown option
or observers; and evaluate, rank and
the experiments' (and so the reproduction suite's) rollout jobs take it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssim.baselines.vicsek import VicsekController
from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.fast.knn import GRID_THRESHOLD
from pssim.kinematic import KinematicWorld
from pssim.model import percept_states
from pssim.perception import make_perception
from pssim.policy import Policy, load_policy
from pssim.rollout import PSController, RolloutResult, fast_path_refusal, rollout

SERIES = ("t", "polarization", "elongation", "centroid_distance", "arrival_step", "path_length", "state_counts",
          "action_counts", "path_to_arrival", "longitudinal_order", "centroid", "target_distance_mean",
          "positions", "headings", "position_steps")


def _random_policy(seed: int = 3) -> Policy:
    return Policy(np.random.default_rng(seed).uniform(0.1, 3.0, (9, 15)))


def both(sc: ScenarioConfig, policy, seed, **kw) -> tuple[RolloutResult, RolloutResult]:
    world = rollout(KinematicWorld(sc), policy, seed=seed, path="world", **kw)
    fast = rollout(KinematicWorld(sc), policy, seed=seed, path="fast", **kw)
    assert (world.path, fast.path) == ("world", "fast")
    return world, fast


def _same_summary(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        both_nan = isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)
        if not (both_nan or (type(x) is type(y) and x == y)):
            return False
    return True


def assert_equal_results(world: RolloutResult, fast: RolloutResult) -> None:
    for name in SERIES:
        a, b = getattr(world, name), getattr(fast, name)
        if a is None or b is None:
            assert a is None and b is None, name
            continue
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert np.array_equal(a, b, equal_nan=True), f"{name} differs"  # bit for bit (to the last ulp)
    assert world.seed == fast.seed and world.align_step == fast.align_step and world.extra == fast.extra
    assert _same_summary(world.summary(), fast.summary())


# -- equal results ----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_paths_are_equal_with_the_shipped_policy(seed):
    sc = ScenarioConfig(N=50, steps=1300)  # three chunks of random draws (512 steps each)
    world, fast = both(sc, load_policy(), seed, record_positions_every=10)
    assert_equal_results(world, fast)


@pytest.mark.parametrize("sigma_deg", [4.0, 20.0])
def test_paths_are_equal_with_sensory_noise(sigma_deg):
    sc = ScenarioConfig(N=30, steps=700, R0=40.0, target=(200.0, 0.0), arrival_radius=30.0)
    assert_equal_results(*both(sc, _random_policy(), 5, sigma_deg=sigma_deg, record_positions_every=1))


def test_paths_are_equal_with_a_moving_target():
    sc = ScenarioConfig(N=20, steps=900, R0=40.0, target=(150.0, 20.0), target_velocity=(0.3, -0.2),
                        arrival_radius=25.0)
    world, fast = both(sc, load_policy(), 2, sigma_deg=3.0, record_positions_every=3)
    assert_equal_results(world, fast)
    assert (world.arrival_step >= 0).any()  # the arrivals themselves are compared, not only "never"


def test_paths_are_equal_above_the_grid_threshold():
    n = GRID_THRESHOLD + 50
    sc = ScenarioConfig(N=n, R0=300.0 * math.sqrt(n / 50), steps=40)
    assert_equal_results(*both(sc, _random_policy(1), 4, sigma_deg=2.0, record_positions_every=13))


def test_paths_are_equal_with_a_seed_sequence_a_controller_and_no_steps():
    sc = ScenarioConfig(N=12, steps=50, R0=20.0)
    ctrl = PSController(_random_policy())
    # a SeedSequence is spawned from (its children count moves on): a fresh one for each path
    world = rollout(KinematicWorld(sc), ctrl, seed=np.random.SeedSequence([9, 1]), path="world", record_positions_every=5)
    fast = rollout(KinematicWorld(sc), ctrl, seed=np.random.SeedSequence([9, 1]), path="fast", record_positions_every=5)
    assert_equal_results(world, fast)
    assert world.seed is None and fast.path == "fast"
    assert_equal_results(*both(sc, _random_policy(), 3, steps=0, record_positions_every=1))


def test_the_comparison_sees_a_different_run():
    """The equality check is not vacuous: another seed, or another noise level, differs."""
    sc = ScenarioConfig(N=20, steps=200, R0=30.0)
    a = rollout(KinematicWorld(sc), _random_policy(), seed=1, path="world")
    b = rollout(KinematicWorld(sc), _random_policy(), seed=2, path="fast")
    c = rollout(KinematicWorld(sc), _random_policy(), seed=1, sigma_deg=5.0, path="fast")
    for other in (b, c):
        with pytest.raises(AssertionError):
            assert_equal_results(a, other)


def test_decisions_are_identical_step_by_step():
    """The World path's states and actions at every step (an observer) against the fast path's:
    actions read back from its headings, states from its positions by the reference model."""
    sc = ScenarioConfig(N=25, steps=400, R0=40.0, target=(200.0, 0.0), arrival_radius=30.0)
    pol = _random_policy(8)

    class Decisions:
        def __init__(self):
            self.states, self.actions = [], []

        def on_step(self, world, obs, states, actions):
            self.states.append(states.copy())
            self.actions.append(actions.copy())

    rec = Decisions()
    world = rollout(KinematicWorld(sc), pol, seed=6, observers=[rec], record_positions_every=1)
    fast = rollout(KinematicWorld(sc), pol, seed=6, record_positions_every=1)
    assert (world.path, fast.path) == ("world", "fast")
    P, Hd = fast.positions, fast.headings
    h0, h1 = Hd[:-1], Hd[1:]
    turn = np.arctan2(h0[..., 0] * h1[..., 1] - h0[..., 1] * h1[..., 0], (h0 * h1).sum(axis=-1))
    actions = np.argmin(np.abs(turn[..., None] - pol.turns_rad[None, None, :]), axis=-1)
    assert np.array_equal(actions, np.array(rec.actions))
    states = [percept_states(P[t], Hd[t], np.array(sc.target, dtype=float), pol.k, math.radians(pol.theta_th_deg))
              for t in range(sc.steps)]
    assert np.array_equal(np.array(states), np.array(rec.states))
    assert_equal_results(world, fast)


def test_progress_counts_every_step_on_both_paths():
    sc = ScenarioConfig(N=10, steps=1100, R0=20.0)
    counts = {}
    for path in ("world", "fast"):
        seen = []
        rollout(KinematicWorld(sc), _random_policy(), seed=0, path=path, progress=seen.append)
        counts[path] = sum(seen)
    assert counts == {"world": 1100, "fast": 1100}


# -- the dispatch -----------------------------------------------------------------------------
SC = ScenarioConfig(N=12, steps=30, R0=20.0, target=(100.0, 0.0))


class _SubWorld(KinematicWorld):
    pass


def _refusal_cases():
    pol = _random_policy()
    arena = ArenaConfig(wall="circle", wall_radius_m=500.0)
    return {
        "arena": (KinematicWorld(SC, arena=arena), pol, ()),
        "observers": (KinematicWorld(SC), pol, [object()]),
        "vicsek": (KinematicWorld(SC), VicsekController(w=0.5, k=3), ()),
        "world subclass": (_SubWorld(SC), pol, ()),
        "actuation": (KinematicWorld(SC, actuation=ActuationConfig(final_speed_frac=0.5)), pol, ()),
        "faults": (KinematicWorld(SC, faults=FaultConfig(stop_share=0.5, stop_time_s=1.0)), pol, ()),
        "unknown world option": (_with_attribute(KinematicWorld(SC), "wind", (1.0, 0.0)), pol, ()),
    }


def _with_attribute(world, name, value):
    setattr(world, name, value)  # an option added to KinematicWorld after the fused rollout was written
    return world


def test_the_fast_path_is_taken_exactly_when_equivalent():
    pol = _random_policy()
    assert fast_path_refusal(KinematicWorld(SC), pol) is None
    assert fast_path_refusal(KinematicWorld(SC), PSController(pol)) is None
    # the defaults of perception and arena are the paper's: no model, no arena, fast
    plain = KinematicWorld(SC, perception=make_perception(PerceptionConfig(), pol.k), arena=ArenaConfig(),
                           actuation=ActuationConfig(), faults=FaultConfig(), track_m=0.05)
    assert rollout(plain, pol, seed=0).path == "fast"
    assert rollout(KinematicWorld(SC), pol, seed=0, sigma_deg=5.0, record_positions_every=2).path == "fast"
    # perception models are on the fast path too (tests/test_perception.py: equal to the World path)
    for per in (PerceptionConfig(target_bearing_noise_deg=5.0), PerceptionConfig(latency_steps=2),
                PerceptionConfig(model="range_bearing", range_m=10.0, packet_loss=0.2)):
        assert fast_path_refusal(KinematicWorld(SC, perception=make_perception(per, pol.k)), pol) is None
    for name, (world, ctrl, obs) in _refusal_cases().items():
        assert fast_path_refusal(world, ctrl, obs) is not None, name
        with pytest.raises(ValueError, match="no fast path"):
            rollout(world, ctrl, seed=0, observers=obs, path="fast")
        if name != "observers":  # a bare object() is no recorder
            assert rollout(world, ctrl, seed=0, observers=obs).path == "world", name


def test_bad_path_and_recording_arguments_are_refused():
    with pytest.raises(ValueError, match="path"):
        rollout(KinematicWorld(SC), _random_policy(), seed=0, path="gpu")
    with pytest.raises(ValueError, match="record_positions_every"):
        rollout(KinematicWorld(SC), _random_policy(), seed=0, record_positions_every=-1)
    too_big_k = Policy(np.ones((9, 15)), k=12)
    for path in ("world", "fast"):
        with pytest.raises(ValueError, match="does not fit"):
            rollout(KinematicWorld(SC), too_big_k, seed=0, path=path)


def test_evaluate_rank_and_experiment_jobs_take_the_fast_path():
    from evaluation.evaluate import _one
    from evaluation.experiments.sweep import controller_spec, rollout_job

    pol = _random_policy()
    job = (pol.to_dict(), SC.to_dict(), 30, 4, 2.0, 5)  # evaluate's and rank's job (rank: every = 0)
    res = _one(job)
    assert res.path == "fast"
    ref = rollout(KinematicWorld(SC), pol, 30, 4, sigma_deg=2.0, record_positions_every=5, path="world")
    assert_equal_results(ref, res)
    perc = PerceptionConfig(target_bearing_noise_deg=5.0).to_dict()
    assert _one(job + (perc, ArenaConfig().to_dict())).path == "fast"  # perception models: fused too
    walls = ArenaConfig(wall="circle", wall_radius_m=500.0).to_dict()
    assert _one(job + (PerceptionConfig().to_dict(), walls)).path == "world"
    spec = {"scenario": SC.to_dict(), "steps": 30, "seed": 4, "sigma_deg": 2.0}
    assert rollout_job({**spec, "controller": controller_spec(pol)}).path == "fast"
    assert rollout_job({**spec, "controller": controller_spec(VicsekController(w=0.5, k=3))}).path == "world"


def test_nearest_from_the_knn_sets_is_order_steps_nearest_with_ties():
    """The fused rollout reads the longitudinal order's nearest neighbour from its k-nearest sets;
    on a square lattice (four nearest at exactly equal distances) it is order_step's: the lower index."""
    from pssim.fast.knn import knn
    from pssim.fast.measure import order_step
    from pssim.fast.rollout import _nearest_of_sets

    g = np.arange(8, dtype=float)
    p = np.ascontiguousarray(np.array([(x, y) for y in g for x in g])[::-1])  # descending index order in space
    h = np.tile([1.0, 0.0], (p.shape[0], 1))
    ref = np.empty((p.shape[0], 1), dtype=np.int64)
    order_step(p, h, 0.0, 0.0, False, ref, np.empty(2))
    for k in (1, 4, 7):
        nn = np.full((p.shape[0], 1), -1, dtype=np.int64)
        _nearest_of_sets(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), knn(p, k), nn)
        assert np.array_equal(nn, ref), k


def test_bench_reports_the_evaluate_path_beside_the_kernel():
    from pssim.bench import evaluate_path_rates

    row = evaluate_path_rates(12, 40, 1)
    for key in ("kernel_frozen_agent_steps_per_s", "evaluate_agent_steps_per_s", "world_agent_steps_per_s",
                "evaluate_over_kernel", "world_over_kernel"):
        assert row[key] > 0, key
    # with one repetition the median of the per-run time ratios kernel / evaluate is that one
    # ratio, which is the rate ratio evaluate / kernel to rounding (issue 27: rel=1.0 accepted any
    # value in [0, 2x], an inverted or mislabelled ratio included)
    for ratio, rate in (("evaluate_over_kernel", "evaluate_agent_steps_per_s"),
                        ("world_over_kernel", "world_agent_steps_per_s")):
        assert row[ratio] == pytest.approx(row[rate] / row["kernel_frozen_agent_steps_per_s"], rel=1e-12), ratio
    assert (row["N"], row["steps"], row["reps"]) == (12, 40, 1)
