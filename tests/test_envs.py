"""pssim.envs: the PettingZoo and Gymnasium views over the point-agent and PyBullet worlds.

The API checkers of both libraries, then what the checkers cannot see: the reward and the
percept are the reference equations on the world's own positions, the seeds give the
rollout's random numbers (an env stepped with the policy's draws is that rollout, step for
step), bad input is one line, and the example trains.
"""

import math
import runpy
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from pssim.config import AgentConfig, ScenarioConfig
from pssim.envs import GYM_ID, DotRenderer, EnvError, SwarmGymEnv, SwarmParallelEnv
from pssim.episode import rollout_seeds
from pssim.kinematic import KinematicWorld
from pssim.model import action_turns_rad, bin_angle, percept_states, rewards, sample_actions, signed_angle
from pssim.policy import Policy, load_policy, target_seeking_H
from pssim.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]
SC = ScenarioConfig(N=6, R0=30.0, target=(60.0, 40.0), steps=25)
# the shipped policy's action set, so that the others can follow it (the env refuses a mismatch)
AG = AgentConfig(k=3, dtheta_deg=load_policy().dtheta_deg, theta_th_deg=load_policy().theta_th_deg)


# -- the libraries' own checks ---------------------------------------------------------------
@pytest.mark.parametrize("angles", [False, True])
def test_parallel_api_test_point_agents(angles):
    env = SwarmParallelEnv(SC, AG, angles=angles, render_mode="rgb_array")
    parallel_api_test(env, num_cycles=40)  # runs past the 25-step truncation
    assert env.agents == []
    env.close()


@pytest.mark.parametrize("angles", [False, True])
def test_gymnasium_check_env_single_agent_view(angles):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*alternative render modes.*")  # no spec without make
        check_env(SwarmGymEnv(SC, AG, angles=angles, render_mode="rgb_array"))


def test_registered_id_passes_check_env_with_its_spec():
    # with a spec the checker also tests reset/step determinism and every declared render mode
    env = gym.make(GYM_ID, scenario=SC, agent=AG)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("angles", [False, True])
def test_parallel_env_has_pettingzoos_global_state(angles):
    """Issue 26, defect 5: ``state()`` (PettingZoo's global state) and its ``state_space``, checked by
    parallel_api_test and PettingZoo's state_test (which also drives the AEC view of the env)."""
    from pettingzoo.test import state_test
    from pettingzoo.utils.conversions import parallel_to_aec

    env = SwarmParallelEnv(SC, AG, angles=angles)
    parallel_api_test(env, num_cycles=40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "state space is infinite", "state is not NumPy" and the like
        state_test(parallel_to_aec(SwarmParallelEnv(SC, AG, angles=angles)), SwarmParallelEnv(SC, AG, angles=angles),
                   num_cycles=30)
    env.reset(seed=3)
    obs = env.task.observation
    s = env.state()
    n = SC.N
    assert s.dtype == np.float32 and s.shape == (4 * n + 2,) == env.state_space.shape and s in env.state_space
    assert s[:2 * n] == pytest.approx(obs.positions.ravel(), rel=1e-6)
    assert s[2 * n:4 * n] == pytest.approx(obs.headings.ravel(), abs=1e-6)
    assert s[4 * n:] == pytest.approx(np.asarray(obs.target), rel=1e-6)
    env.step({a: 0 for a in env.agents})
    assert not np.array_equal(env.state(), s)  # it follows the world
    with pytest.raises(EnvError, match="reset"):
        SwarmParallelEnv(SC, AG).state()
    env.close()


def test_both_gym_ids_are_registered_with_a_spec_and_their_episode_length():
    import inspect

    from robots.envs import pybullet_gym_env

    from pssim.envs import GYM_MAX_EPISODE_STEPS, PYBULLET_GYM_ID, PYBULLET_GYM_MAX_EPISODE_STEPS

    assert gym.spec(GYM_ID).max_episode_steps == GYM_MAX_EPISODE_STEPS == ScenarioConfig().steps
    assert gym.spec(PYBULLET_GYM_ID).max_episode_steps == PYBULLET_GYM_MAX_EPISODE_STEPS
    assert PYBULLET_GYM_MAX_EPISODE_STEPS == inspect.signature(pybullet_gym_env).parameters["steps"].default
    env = gym.make(PYBULLET_GYM_ID, n=3, steps=6, render_mode="rgb_array")
    assert env.spec.id == PYBULLET_GYM_ID and env.spec.max_episode_steps == PYBULLET_GYM_MAX_EPISODE_STEPS
    assert isinstance(env.unwrapped, SwarmGymEnv) and env.unwrapped.task.steps == 6
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # with a spec: no "no spec" warning, and the checks that need one run
        check_env(env.unwrapped)
    env.reset(seed=0)
    truncated, steps = False, 0
    while not truncated:
        _, _, _, truncated, _ = env.step(7)
        steps += 1
    assert steps == 6  # the env's own episode length (the scenario's), within the registered limit
    env.close()


# -- reward, percept and seeds are the reference model's --------------------------------------
def test_reward_and_percept_equal_the_reference_on_the_same_positions():
    agent = AgentConfig(k=3, w_d=0.7, w_o=0.3, sigma_deg=15.0)
    env = SwarmParallelEnv(SC, agent, angles=True)
    obs, _ = env.reset(seed=11)
    noise_rng = np.random.default_rng(rollout_seeds(11)[2])  # the noise stream of this seed
    rng = np.random.default_rng(5)
    turns = action_turns_rad(agent.m, agent.dtheta_deg)
    for _ in range(10):
        before = env.task.observation
        noise = noise_rng.normal(0.0, agent.sigma_rad, size=(SC.N, 2))
        states = percept_states(before.positions, before.headings, before.target, agent.k, agent.theta_th_rad, noise)
        assert [int(obs[a]["state"]) for a in env.agents] == states.tolist()
        # the raw angles bin to the same states (with noise the percept bins exactly these angles)
        ang = np.array([obs[a]["angles"] for a in env.agents], dtype=np.float64)
        assert np.all(np.abs(ang) <= np.pi + 1e-6)
        assert bin_angle(ang[:, 0], agent.theta_th_rad).tolist() == (states // 3).tolist()
        acts = rng.integers(0, agent.m, SC.N)
        obs, rew, term, trunc, _ = env.step({a: int(acts[i]) for i, a in enumerate(env.agents)})
        after = env.task.observation
        # the turn was applied as the action says (point agents: heading rotated by turns[a])
        got = signed_angle(before.headings, after.headings)
        assert got == pytest.approx(turns[acts], abs=1e-12)
        want = rewards(before.positions, before.target, after.positions, after.headings, after.target,
                       agent.w_d, agent.w_o, SC.v * SC.dt)
        assert np.array(list(rew.values())) == pytest.approx(want, abs=0, rel=0)
        assert not any(term.values()) and not any(trunc.values())


def test_noise_free_angles_are_the_signed_angles_to_neighbours_and_target():
    env = SwarmParallelEnv(SC, AG, angles=True)
    obs, _ = env.reset(seed=2)
    o = env.task.observation
    w = o.target[None, :] - o.positions
    theta_t = np.array([obs[a]["angles"][1] for a in env.agents], dtype=np.float64)
    assert theta_t == pytest.approx(signed_angle(o.headings, w), abs=1e-6)  # float32 observations
    states = np.array([int(obs[a]["state"]) for a in env.agents])
    assert states.tolist() == percept_states(o.positions, o.headings, o.target, AG.k, AG.theta_th_rad).tolist()


def test_parallel_env_driven_by_the_policy_draws_is_the_rollout():
    policy = load_policy()
    sc = ScenarioConfig(N=10, R0=40.0, target=(100.0, -50.0), steps=60)
    env = SwarmParallelEnv(sc, AgentConfig(k=policy.k, dtheta_deg=policy.dtheta_deg, theta_th_deg=policy.theta_th_deg))
    act_rng = np.random.default_rng(rollout_seeds(7)[1])
    obs, _ = env.reset(seed=7)
    for _ in range(sc.steps):
        states = np.array([int(obs[a]) for a in env.possible_agents])
        acts = sample_actions(policy.H, states, act_rng.random(sc.N))
        obs, *_ = env.step({a: int(acts[i]) for i, a in enumerate(env.possible_agents)})
    ref = rollout(KinematicWorld(sc), policy, seed=7, record_positions_every=sc.steps)
    assert env.task.observation.positions == pytest.approx(ref.positions[-1], abs=1e-9)
    assert env.agents == []


def test_gym_view_others_follow_h_with_the_rollout_stream():
    policy = load_policy()
    sc = ScenarioConfig(N=10, R0=40.0, target=(100.0, -50.0), steps=60)
    env = SwarmGymEnv(sc, AgentConfig(k=policy.k, dtheta_deg=policy.dtheta_deg, theta_th_deg=policy.theta_th_deg), policy=policy, learner=3)
    act_rng = np.random.default_rng(rollout_seeds(4)[1])
    s, _ = env.reset(seed=4)
    truncated = False
    while not truncated:
        u = act_rng.random(sc.N)  # the same draws the env makes: agent 3 picks what H would
        a = int(sample_actions(policy.H, np.array([s]), u[3:4])[0])
        s, r, terminated, truncated, info = env.step(a)
        assert not terminated
    ref = rollout(KinematicWorld(sc), policy, seed=4, record_positions_every=sc.steps)
    assert env.task.observation.positions == pytest.approx(ref.positions[-1], abs=1e-9)
    assert info["t"] == sc.steps


def test_seeding_same_seed_same_episode_and_unseeded_resets_continue():
    env = SwarmParallelEnv(SC, AgentConfig(k=3, sigma_deg=10.0))
    env.reset(seed=3)
    p0 = env.task.observation.positions
    env.reset()
    p1 = env.task.observation.positions
    env.reset(seed=3)
    assert np.array_equal(env.task.observation.positions, p0)
    env.reset()
    assert np.array_equal(env.task.observation.positions, p1)
    assert not np.array_equal(p0, p1)
    env.reset(seed=np.random.SeedSequence(3))  # a SeedSequence is the same root as its integer
    assert np.array_equal(env.task.observation.positions, p0)


def test_a_given_world_and_a_factory():
    world = KinematicWorld(SC)
    env = SwarmParallelEnv(agent=AG, world=world)
    assert env.task.world is world and len(env.possible_agents) == SC.N
    env.close()
    built = []
    env = SwarmParallelEnv(agent=AG, world=lambda: built.append(KinematicWorld(SC)) or built[-1])
    assert env.task.world is built[0]


# -- rendering ---------------------------------------------------------------------------------
def test_dot_renderer_draws_agents_and_target():
    env = SwarmParallelEnv(SC, AG, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (320, 320, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert (20, 70, 150) in colours and (220, 40, 40) in colours
    plain = SwarmParallelEnv(SC, AG)
    plain.reset(seed=0)
    assert plain.render() is None


def test_the_evaluation_topdown_renderer_plugs_in():
    from evaluation.render.topdown import TopDownRenderer

    td = TopDownRenderer(160, 120, view="follow")
    env = SwarmGymEnv(SC, AG, render_mode="rgb_array", renderer=lambda o: td.render(o)[:, :, ::-1])
    env.reset(seed=1)
    env.step(7)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.flags["C_CONTIGUOUS"]
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3


def test_dot_renderer_marks_a_far_target_on_the_edge():
    from pssim.world import Observation

    o = Observation(0, np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 0.0], [0.0, 1.0]]), np.ones(2),
                    np.array([1e6, 0.0]))
    frame = DotRenderer(100, 80)(o)
    red = np.argwhere(np.all(frame == (220, 40, 40), axis=2))
    assert red.size and red[:, 1].max() >= 90  # at the right edge


# -- bad input: one line ---------------------------------------------------------------------------
@pytest.mark.parametrize("make, match", [
    (lambda: SwarmParallelEnv(SC, AgentConfig(k=6)), "agent.k = 6 must be smaller"),
    (lambda: SwarmParallelEnv(SC, AG, render_mode="human"), "render_mode must be None or one of rgb_array"),
    (lambda: SwarmParallelEnv(SC, AG, world="kinematic"), "world must be a pssim.world.World"),
    (lambda: SwarmParallelEnv(SC, AG, world=lambda: 3), "factory returned int"),
    (lambda: SwarmParallelEnv(ScenarioConfig(N=7), AG, world=KinematicWorld(SC)), "scenario differs"),
    (lambda: SwarmGymEnv(SC, AgentConfig(k=3, m=5, dtheta_deg=AG.dtheta_deg)), "policy has m = 15 actions, the env agent.m = 5"),
    (lambda: SwarmGymEnv(SC, AgentConfig(k=3, dtheta_deg=2.0)), "multiples of 8.26965 deg"),
    (lambda: SwarmGymEnv(SC, AG, policy=np.zeros((9, 15))), "positive numbers"),
    (lambda: SwarmGymEnv(SC, AG, learner=6), r"learner must be an agent index in 0..5"),
])
def test_bad_options_are_one_line(make, match):
    with pytest.raises(EnvError, match=match) as exc:
        make()
    assert "\n" not in str(exc.value)


def test_bad_calls_are_one_line():
    env = SwarmParallelEnv(SC, AG, render_mode="rgb_array")
    for call, match in ((lambda: env.step({}), "call reset"), (lambda: env.render(), "call reset"),
                        (lambda: env.reset(seed=-1), "non-negative integer"),
                        (lambda: env.observation_space("agent_9"), "unknown agent 'agent_9'")):
        with pytest.raises(EnvError, match=match):
            call()
    env.reset(seed=0)
    acts = {a: 7 for a in env.agents}
    with pytest.raises(EnvError, match=r"missing \['agent_5'\]"):
        env.step({a: 7 for a in env.agents[:-1]})
    with pytest.raises(EnvError, match="action 15 of agent 2 is outside 0..14"):
        env.step({**acts, "agent_2": 15})
    with pytest.raises(EnvError, match="one integer index"):
        env.step({**acts, "agent_0": 1.5})
    gym_env = SwarmGymEnv(SC, AG, render_mode="rgb_array", renderer=lambda o: np.zeros((4, 4)))
    with pytest.raises(EnvError, match="non-negative integer or a numpy SeedSequence, got -2"):
        gym_env.reset(seed=-2)
    assert gym_env.reset(seed=np.int64(0))[0] == gym_env.reset(seed=0)[0]
    with pytest.raises(EnvError, match=r"\(H, W, 3\) uint8"):
        gym_env.render()
    with pytest.raises(EnvError, match="one integer index in 0..14"):
        gym_env.step(-1)
    for _ in range(SC.steps):
        gym_env.step(7)
    with pytest.raises(EnvError, match="episode ended after 25 steps"):
        gym_env.step(7)


def test_a_target_seeking_learner_earns_more_than_a_turning_one():
    """The reward has the paper's sign: heading for the target pays, circling away does not."""
    H = target_seeking_H(15)
    env = SwarmGymEnv(SC, AG, policy=Policy(H, dtheta_deg=AG.dtheta_deg, theta_th_deg=AG.theta_th_deg))
    means = {}
    for name, choose in (("seek", lambda s: int(np.argmax(H[s]))), ("circle", lambda s: 14)):
        s, _ = env.reset(seed=9)
        total = 0.0
        for _ in range(SC.steps):
            s, r, *_ = env.step(choose(int(s)))
            total += r
        means[name] = total / SC.steps
    assert means["seek"] > 0.5 > means["circle"]


# -- PyBullet ------------------------------------------------------------------------------------
def test_pybullet_parallel_env_passes_the_api_test_and_rewards_the_robots_poses():
    from robots.envs import pybullet_parallel_env
    from robots.world import PyBulletWorld

    env = pybullet_parallel_env("epuck", n=3, steps=6)
    assert isinstance(env.task.world, PyBulletWorld) and env.task.agent.k == 2
    parallel_api_test(env, num_cycles=8)
    obs, _ = env.reset(seed=1)
    before = env.task.observation
    _, rew, _, _, _ = env.step({a: 10 for a in env.agents})
    after = env.task.observation
    sc = env.task.scenario
    want = rewards(before.positions, before.target, after.positions, after.headings, after.target, 0.5, 0.5,
                   sc.v * sc.dt)
    assert np.array(list(rew.values())) == pytest.approx(want, abs=0, rel=0)
    assert np.all(np.abs(after.positions - before.positions) > 0)  # the robots moved under physics
    env.close()
    assert env.task.world.client == -1  # the env owns the world it built and disconnected it
    env.close()  # closing twice is harmless


def test_pybullet_gym_env_passes_check_env():
    from robots.envs import pybullet_gym_env

    env = pybullet_gym_env("epuck", n=3, steps=6, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*alternative render modes.*")
        check_env(env)
    s, _ = env.reset(seed=0)
    for _ in range(3):
        s, r, terminated, truncated, _ = env.step(7)
    assert math.isfinite(r) and not terminated and not truncated
    assert env.render().shape == (320, 320, 3)
    env.close()


# -- the example -----------------------------------------------------------------------------------
def test_example_trains_and_is_deterministic(capsys):
    main = runpy.run_path(str(ROOT / "examples" / "train_tabular_env.py"))["main"]
    args = ["--n", "6", "--episodes", "2", "--steps", "40", "--eval-seeds", "1"]
    out = main(args)
    printed = capsys.readouterr().out
    assert "episode 1: mean reward" in printed and "greedy turn per state" in printed
    Q = np.array(out["Q"])
    assert Q.shape == (9, 15) and np.any(Q != 0)
    assert len(out["log"]) == 2 and out["log"][1]["epsilon"] < out["log"][0]["epsilon"]
    assert np.array_equal(np.array(main(args + ["--json"])["Q"]), Q)  # one seed, one table


@pytest.mark.parametrize("n, sigma_deg", [(300, 0.0), (1000, 0.0), (450, 10.0)])
def test_a_large_swarm_env_is_the_reference_percept_and_the_rollout(n, sigma_deg):
    """The env's fast percept (compiled kNN, warm; the grid above 400 agents) against the
    reference percept_states on the same positions and noise, and the env driven by the
    policy's draws against the rollout (the World interface and the default path)."""
    policy = load_policy()
    sc = ScenarioConfig(N=n, steps=40)
    agent = AgentConfig(k=policy.k, dtheta_deg=policy.dtheta_deg, theta_th_deg=policy.theta_th_deg, sigma_deg=sigma_deg)
    env = SwarmParallelEnv(sc, agent)
    seed = 3
    _, act_ss, noise_ss = rollout_seeds(seed)
    act_rng, noise_rng = np.random.default_rng(act_ss), np.random.default_rng(noise_ss)
    obs, _ = env.reset(seed=seed)
    for t in range(sc.steps):
        states = np.array([obs[a] for a in env.possible_agents])
        if t % 8 == 0 or t == sc.steps - 1:
            o = env.task.observation
            noise = noise_rng.normal(0.0, agent.sigma_rad, size=(n, 2)) if sigma_deg else None
            ref = percept_states(o.positions, o.headings, o.target, agent.k, agent.theta_th_rad, noise)
            assert np.array_equal(states, ref), t
        elif sigma_deg:
            noise_rng.normal(0.0, agent.sigma_rad, size=(n, 2))  # keep the noise stream in step
        acts = sample_actions(policy.H, states, act_rng.random(n))
        obs, *_ = env.step(dict(zip(env.possible_agents, acts)))
    for path in ("world", "auto"):
        ref = rollout(KinematicWorld(sc), policy, seed=seed, sigma_deg=sigma_deg, record_positions_every=sc.steps,
                      path=path)
        assert np.array_equal(env.task.observation.positions, ref.positions[-1]), path


@pytest.mark.parametrize("bad", [True, np.bool_(False), 1.0, np.array([1]), "3", None])
def test_actions_that_are_not_one_integer_are_refused_on_the_fast_check_too(bad):
    env = SwarmParallelEnv(SC, AG)
    env.reset(seed=0)
    acts = {a: np.int64(7) for a in env.agents}  # numpy integers take the one-pass check
    with pytest.raises(EnvError, match="action of agent_1 must be one integer index"):
        env.step({**acts, "agent_1": bad})
    with pytest.raises(EnvError, match="action of agent_1 must be one integer index"):
        env.step({**acts, "agent_1": 2 ** 70})
    obs, rew, *_ = env.step({**acts, "agent_1": np.array(3)})  # a 0-d integer array is one index
    assert isinstance(obs["agent_0"], np.int64) and isinstance(rew["agent_0"], float)


def test_the_env_bench_ends_where_the_rollout_does():
    from pssim.bench import env_rates

    res = env_rates(450, 5, 1)
    assert res["same_positions"] is True and res["env_agent_steps_per_s"] > 0


@pytest.mark.parametrize("distance", ["scaled", "sign"])
@pytest.mark.parametrize("cosine", ["after", "before"])
def test_compiled_task_reward_is_the_reference_bit_for_bit(distance, cosine):
    """The env's reward (pssim.envs.task._task_rewards, compiled) equals pssim.model.agent_rewards
    exactly, every reading, with agents on the target (cosine 0) and not moved (sign 0)."""
    from pssim.envs.task import _task_rewards
    from pssim.model import agent_rewards
    from pssim.world import Observation

    rng = np.random.default_rng(2 * ("scaled", "sign").index(distance) + ("after", "before").index(cosine))
    agent = AgentConfig(w_d=0.7, w_o=0.3, distance_reward=distance, cosine_heading=cosine)
    for _ in range(20):
        n = int(rng.integers(1, 300))
        p0 = rng.normal(0, 40, (n, 2))
        ang = rng.uniform(-np.pi, np.pi, n)
        h1 = np.column_stack([np.cos(ang), np.sin(ang)])
        p1 = p0 + 0.5 * h1
        t0, t1 = rng.normal(0, 10, 2), rng.normal(0, 10, 2)
        p1[:3] = t1  # on the target after the step
        p0[3:5] = t0  # on it before
        p1[5:7] = p0[5:7] + (t1 - t0)  # the same distance after (the sign term's 0)
        old = Observation(0, p0, np.roll(h1, 1, axis=0), np.zeros(n), t0)
        new = Observation(1, p1, h1, np.zeros(n), t1)
        got = _task_rewards(agent, old, new, 0.5)
        want = agent_rewards(agent, old, new, 0.5)
        assert got.dtype == want.dtype and np.array_equal(got, want)


def test_actions_in_any_key_order_act_the_same_and_dicts_are_in_agent_order():
    """A dict of actions in reversed key order gives what the same actions in agent order give
    (the step's fast path reads an agent-ordered dict's values directly); the returned dicts list
    the agents in possible_agents order (the env's documented promise)."""
    runs = []
    for reverse in (False, True):
        env = SwarmParallelEnv(SC, AG)
        obs, _ = env.reset(seed=4)
        assert list(obs) == env.possible_agents
        acts = np.random.default_rng(1).integers(0, AG.m, (5, SC.N))
        for a in acts:
            pairs = list(zip(env.possible_agents, a.tolist()))
            obs, rew, term, trunc, info = env.step(dict(pairs[::-1] if reverse else pairs))
            assert list(obs) == list(rew) == list(term) == list(trunc) == list(info) == env.possible_agents
        runs.append(env.task.observation.positions.copy())
        with pytest.raises(EnvError, match="missing"):
            env.step(dict(pairs[1:]))
    assert np.array_equal(runs[0], runs[1])
