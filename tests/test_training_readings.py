"""The training readings of docs/model.md section 6.1 (issue 21): episode termination, what an
arrived agent does, a reward baseline, a shared glow. Each is checked on the fast path against
the reference model on fixed random numbers (identical decisions of every agent still in the
world, H to 1e-12), and each is shown to change what is learned (so a reading the kernel
ignored would fail)."""

from __future__ import annotations

import numpy as np
import pytest

from pssim.config import AgentConfig, ConfigError, ScenarioConfig
from pssim.episode import train_episode
from pssim.kinematic import KinematicWorld
from pssim.model import FixedRandom, run_episode

STEPS = 400
# a target close enough that agents arrive within STEPS
SC = ScenarioConfig(N=16, steps=STEPS, R0=20.0, target=(60.0, 40.0), arrival_radius=8.0)


def _numbers(n, seed=4):
    return np.random.default_rng(seed).random((STEPS, n))


def _both(ag, sc=SC, seed=77):
    U = _numbers(sc.N)
    H0 = np.random.default_rng(1).uniform(0.5, 2.0, (9, ag.m))
    Hf, Hr = H0.copy(), H0.copy()
    init = np.random.SeedSequence(seed)
    fast = train_episode(Hf, ag, sc, (init, None, None), random_numbers=(U, None), trace=True)
    ref = run_episode(KinematicWorld(sc), Hr, ag, FixedRandom(init, U, None), trace=True)
    return H0, Hf, Hr, fast, ref


READINGS = [
    {"after_arrival": "stop"},
    {"after_arrival": "remove"},
    {"episode_end": "first_arrival"},
    {"episode_end": "last_arrival"},
    {"after_arrival": "stop", "episode_end": "last_arrival"},
    {"reward_baseline": "running_mean"},
    {"reward_baseline": "running_mean", "baseline_rate": 0.3, "after_arrival": "stop"},
    {"reward_baseline": "cone"},
    {"glow": "shared"},
    {"glow": "shared", "reward_aggregation": "mean", "eta": 0.3},
    {"glow": "shared", "after_arrival": "remove", "reward_baseline": "running_mean"},
    {"after_arrival": "remove", "eta": 0.3, "reward_baseline": "cone", "episode_end": "last_arrival"},
]


@pytest.mark.parametrize("readings", READINGS, ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()))
def test_fast_path_equals_the_model(readings):
    ag = AgentConfig(**readings)
    H0, Hf, Hr, fast, ref = _both(ag)
    assert fast.steps == ref.steps
    st_f, st_r = fast.trace["states"], ref.trace["states"]
    assert st_f.shape == st_r.shape
    if readings.get("after_arrival") == "remove":
        # removed agents are out of the world: compare the agents still in it at each step
        d2 = ((ref.trace["positions"] - np.array(SC.target)) ** 2).sum(axis=2)
        gone = np.maximum.accumulate(d2 <= SC.arrival_radius ** 2, axis=0)
        present = np.vstack([np.zeros((1, SC.N), bool), gone[:-1]]) == 0
        assert (~present).any()  # somebody was removed
        assert np.array_equal(st_f[present], st_r[present])
        assert np.array_equal(fast.trace["actions"][present], ref.trace["actions"][present])
    else:
        assert np.array_equal(st_f, st_r)
        assert np.array_equal(fast.trace["actions"], ref.trace["actions"])
        assert np.allclose(fast.trace["positions"], ref.trace["positions"], rtol=0, atol=1e-9)
    assert np.allclose(Hf, Hr, rtol=1e-12, atol=0)
    assert not np.allclose(Hf, H0)
    assert np.array_equal(fast.state_counts, ref.state_counts)
    assert fast.mean_reward == pytest.approx(ref.mean_reward, rel=1e-12)
    assert fast.final_polarization == pytest.approx(ref.final_polarization, rel=1e-9)


@pytest.mark.parametrize("readings", READINGS, ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()))
def test_each_reading_changes_what_is_learned(readings):
    _, H_default, _, _, _ = _both(AgentConfig())
    _, H_reading, _, _, _ = _both(AgentConfig(**readings))
    assert not np.allclose(H_default, H_reading, rtol=1e-9, atol=0)


def test_episode_ends_where_the_reading_says():
    _, _, _, full, _ = _both(AgentConfig())
    _, _, _, first, _ = _both(AgentConfig(episode_end="first_arrival"))
    _, _, _, last, _ = _both(AgentConfig(episode_end="last_arrival"))
    assert full.steps == STEPS
    d2 = ((full.trace["positions"] - np.array(SC.target)) ** 2).sum(axis=2) <= SC.arrival_radius ** 2
    first_step = int(np.argmax(d2.any(axis=1))) + 1
    all_step = int(np.argmax(np.maximum.accumulate(d2, axis=0).all(axis=1))) + 1
    assert d2.any(axis=1).any() and np.maximum.accumulate(d2, axis=0).all(axis=1).any()
    assert first.steps == first_step < last.steps == all_step < STEPS


def test_stopped_agents_add_nothing():
    """With "stop", an episode in which every agent starts inside the arrival radius (they
    arrive at the first step) learns only from that first step."""
    sc = ScenarioConfig(N=10, steps=50, R0=2.0, target=(0.0, 0.0), arrival_radius=50.0)
    U = np.random.default_rng(0).random((50, 10))
    H1 = np.ones((9, 15))
    train_episode(H1, AgentConfig(after_arrival="stop", gamma=0.0), sc, (np.random.SeedSequence(1), None, None),
                  random_numbers=(U, None))
    H2 = np.ones((9, 15))
    train_episode(H2, AgentConfig(after_arrival="stop", gamma=0.0),
                  ScenarioConfig(N=10, steps=1, R0=2.0, target=(0.0, 0.0), arrival_radius=50.0),
                  (np.random.SeedSequence(1), None, None), random_numbers=(U[:1], None))
    assert np.array_equal(H1, H2)


def test_readings_are_validated():
    for bad in ({"after_arrival": "vanish"}, {"episode_end": "never"}, {"reward_baseline": "x"},
                {"glow": "group"}, {"baseline_rate": 0.0}, {"baseline_rate": True}):
        with pytest.raises(ConfigError):
            AgentConfig(**bad)


def test_removal_refuses_a_perception_model():
    from pssim.config import PerceptionConfig

    pc = PerceptionConfig(model="range_bearing", range_m=50.0)
    with pytest.raises(ValueError, match="exact percept"):
        train_episode(np.ones((9, 15)), AgentConfig(after_arrival="remove"), SC, 0, perception=pc)
