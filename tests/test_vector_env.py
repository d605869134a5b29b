"""SwarmVectorEnv (issue 26, item 2): B swarms x N agents as arrays in one env, stepped on the fast
path, equal to B separate SwarmParallelEnvs on the same seeds, at millions of agent-steps per second."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

import gymnasium  # noqa: E402,F401  (declared in the rl extra)
import pettingzoo  # noqa: E402,F401

from pssim.config import AgentConfig, ScenarioConfig  # noqa: E402
from pssim.envs import EnvError, SwarmParallelEnv, SwarmVectorEnv  # noqa: E402
from pssim.envs.vector import TARGET_RATE  # noqa: E402


def _separate(scenario, agent, seeds):
    envs = [SwarmParallelEnv(scenario, agent) for _ in seeds]
    obs = [env.reset(seed=s)[0] for env, s in zip(envs, seeds)]
    return envs, obs


def _as_array(obs_dict, n):
    return np.array([obs_dict[f"agent_{i}"] for i in range(n)])


CASES = {
    "paper": (ScenarioConfig(N=20, steps=6), AgentConfig(k=4)),
    "moving target, cosine after, sign": (
        ScenarioConfig(N=12, steps=5, target=(30.0, -20.0), target_velocity=(0.3, 0.2)),
        AgentConfig(k=3, m=5, cosine_heading="after", distance_reward="sign", w_d=0.7, w_o=0.3)),
    "sensory noise": (ScenarioConfig(N=15, steps=4), AgentConfig(k=5, sigma_deg=20.0)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_swarm_equals_a_separate_env_on_its_seed_across_autoresets(case):
    scenario, agent = CASES[case]
    B, n = 5, scenario.N
    vec = SwarmVectorEnv(B, scenario, agent)
    vobs, _ = vec.reset(seed=100)
    assert vobs.shape == (B, n) and vobs.dtype == np.int64 and vec.observation_space.contains(vobs)
    envs, sobs = _separate(scenario, agent, [100 + b for b in range(B)])
    for b in range(B):
        assert np.array_equal(vobs[b], _as_array(sobs[b], n))
    rng = np.random.default_rng(1)
    truncated_seen = resets_seen = 0
    for step in range(2 * scenario.steps + 3):  # through two autoresets
        actions = rng.integers(0, agent.m, size=(B, n))
        vobs, vr, vterm, vtrunc, _ = vec.step(actions)
        assert vr.shape == (B, n) and vterm.shape == vtrunc.shape == (B,)
        for b, env in enumerate(envs):
            if not env.agents:  # the separate env's episode ended: NEXT_STEP autoreset is its reset()
                o, _ = env.reset()
                r = np.zeros(n)
                term = trunc = False
                resets_seen += 1
            else:
                o, rd, td, trd, _ = env.step({f"agent_{i}": int(actions[b, i]) for i in range(n)})
                r = np.array([rd[f"agent_{i}"] for i in range(n)])
                term, trunc = any(td.values()), all(trd.values())
            assert np.array_equal(vobs[b], _as_array(o, n)), (step, b)
            assert np.array_equal(vr[b], r), (step, b, np.abs(vr[b] - r).max())
            assert bool(vterm[b]) is term and bool(vtrunc[b]) is trunc, (step, b)
            truncated_seen += trunc
        positions = np.stack([envs[b].task.observation.positions for b in range(B)])
        np.testing.assert_array_equal(vec.positions, positions)
    assert truncated_seen == 2 * B and resets_seen == 2 * B


def test_a_list_of_seeds_and_the_spaces():
    sc, ag = ScenarioConfig(N=10, steps=3), AgentConfig(k=3, m=7)
    vec = SwarmVectorEnv(3, sc, ag)
    a, _ = vec.reset(seed=[5, 9, 5])
    assert np.array_equal(a[0], a[2]) and not np.array_equal(vec.positions[0], vec.positions[1])
    assert vec.single_action_space.shape == (10,) and vec.action_space.shape == (3, 10)
    assert vec.action_space.contains(vec.action_space.sample())
    with pytest.raises(EnvError, match="outside 0..6"):
        vec.step(np.full((3, 10), 7))
    with pytest.raises(EnvError, match=r"\(3, 10\)"):
        vec.step(np.zeros((3, 9), dtype=int))
    with pytest.raises(EnvError, match="3 seeds"):
        vec.reset(seed=[1, 2])
    with pytest.raises(EnvError, match="reset"):
        SwarmVectorEnv(2, sc, ag).step(np.zeros((2, 10), dtype=int))


def _rate(B=64, N=50, steps=200) -> float:
    vec = SwarmVectorEnv(B, ScenarioConfig(N=N), AgentConfig())
    vec.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, vec.m, size=(steps, B, N))
    for i in range(10):  # compiled and warm
        vec.step(acts[i])
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for i in range(steps):
            vec.step(acts[i])
        best = max(best, steps * B * N / (time.perf_counter() - t0))
    return best


def test_the_vector_env_steps_millions_of_agent_steps_per_second():
    """A floor that a pure-Python loop per swarm would miss even on a loaded machine; the 5 M
    agent-steps/s of the issue is the slow test below (or PSSIM_TIME_TESTS=1), run paused."""
    assert _rate(steps=50) > 1e6


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("CI_SHARED_CPU") == "1", reason="timing on a shared CPU")
def test_the_vector_env_reaches_5_m_agent_steps_per_second_at_64_x_50():
    assert _rate() >= TARGET_RATE
