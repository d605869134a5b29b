"""Behaviour: a hand-set target-seeking H brings the swarm to the target; runs are deterministic."""
import numpy as np

from pssim.config import ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy
from pssim.rollout import rollout


def test_target_seeking_policy_reaches_target(seeking_policy):
    sc = ScenarioConfig(N=20, R0=100.0, target=(600.0, 600.0), steps=1200)
    res = rollout(KinematicWorld(sc), seeking_policy, seed=3)
    s = res.summary()
    assert s["success"], s
    assert s["polarization_aligned"] > 0.9
    assert s["final_centroid_distance"] < 50


def test_uniform_policy_does_not(seeking_policy):
    sc = ScenarioConfig(N=20, R0=100.0, target=(600.0, 600.0), steps=1200)
    s = rollout(KinematicWorld(sc), Policy.uniform(), seed=3).summary()
    assert not s["success"]
    assert s["polarization_aligned"] < 0.6


def test_rollout_deterministic(seeking_policy):
    sc = ScenarioConfig(N=20, steps=200)
    a = rollout(KinematicWorld(sc), seeking_policy, seed=5, record_positions_every=1)
    b = rollout(KinematicWorld(sc), seeking_policy, seed=5, record_positions_every=1)
    c = rollout(KinematicWorld(sc), seeking_policy, seed=6, record_positions_every=1)
    assert np.array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)


def test_noise_and_moving_target(seeking_policy):
    sc = ScenarioConfig(N=20, R0=100.0, target=(600.0, 0.0), target_velocity=(0.0, 0.3), steps=1500)
    s = rollout(KinematicWorld(sc), seeking_policy, seed=1, sigma_deg=5.0).summary()
    assert s["success"]


def test_path_until_arrival(seeking_policy):
    sc = ScenarioConfig(N=10, R0=50.0, target=(400.0, 0.0), steps=800)
    res = rollout(KinematicWorld(sc), seeking_policy, seed=2)
    assert np.all(res.arrival_step > 0)
    # a straight-ish path: at least the start distance minus the radii, well below the whole run
    assert np.all(res.path_to_arrival >= 400 - 50 - sc.arrival_radius - 1e-9)
    assert np.all(res.path_to_arrival < 0.8 * res.path_length)
    assert res.summary()["mean_path_to_arrival"] == np.mean(res.path_to_arrival)
