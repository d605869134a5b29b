"""Tabular Q-learning of one agent among agents that follow the shipped PS policy.

The Gymnasium view of pssim (``pssim.envs.SwarmGymEnv``): agent 0 learns a 9 x m Q-table
over the percept states with epsilon-greedy exploration, the other N - 1 agents draw their
actions from the shipped H. At the end the greedy policy is shown per state (the turn it
picks, in degrees) and evaluated against a uniformly random agent 0 on fresh seeds.

    python examples/train_tabular_env.py --n 10 --episodes 5 --steps 300
    python examples/train_tabular_env.py --world pybullet --n 5 --episodes 2 --steps 200

Everything is seeded from ``--seed`` through numpy SeedSequence: the same command gives the
same table.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from pssim.config import AgentConfig, ScenarioConfig
from pssim.envs import SwarmGymEnv
from pssim.model import action_turns_deg
from pssim.policy import state_name


def make_env(world: str, n: int, steps: int, sigma_deg: float):
    from pssim.policy import load_policy

    others = load_policy()  # the others follow the shipped policy: the learner gets its action set
    agent = AgentConfig(k=min(others.k, n - 1), m=others.m, dtheta_deg=others.dtheta_deg,
                        theta_th_deg=others.theta_th_deg, sigma_deg=sigma_deg)
    if world == "pybullet":
        from robots.envs import pybullet_gym_env

        return pybullet_gym_env("epuck", n, steps=steps, agent=agent)
    # the paper's units with a start disc sized for a small group
    return SwarmGymEnv(ScenarioConfig(N=n, R0=100.0, steps=steps), agent)


def run_episode(env, seed, choose) -> float:
    s, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        a = choose(int(s))
        s, r, terminated, truncated, _ = env.step(a)
        total += r
        done = terminated or truncated
    return total / env.task.steps


def train(env, episodes: int, seed: int, alpha: float = 0.1, discount: float = 0.9,
          eps_start: float = 1.0, eps_end: float = 0.05) -> tuple[np.ndarray, list[dict]]:
    ss = np.random.SeedSequence(seed)
    env_ss, explore_ss = ss.spawn(2)
    rng = np.random.default_rng(explore_ss)
    m = env.action_space.n
    Q = np.zeros((9, m))
    total_steps = episodes * env.task.steps
    log, k = [], 0
    for ep, ep_ss in enumerate(env_ss.spawn(episodes)):
        s, _ = env.reset(seed=ep_ss)
        s, ret, done = int(s), 0.0, False
        while not done:
            eps = eps_start + (eps_end - eps_start) * min(1.0, k / max(1, total_steps // 2))
            a = int(rng.integers(m)) if rng.random() < eps else int(np.argmax(Q[s]))
            s2, r, terminated, truncated, _ = env.step(a)
            s2 = int(s2)
            target = r if terminated else r + discount * Q[s2].max()  # truncation bootstraps
            Q[s, a] += alpha * (target - Q[s, a])
            s, ret, done, k = s2, ret + r, terminated or truncated, k + 1
        log.append({"episode": ep, "mean_reward": ret / env.task.steps, "epsilon": eps})
    return Q, log


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", choices=("kinematic", "pybullet"), default="kinematic")
    ap.add_argument("--n", type=int, default=10, help="agents (default 10)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300, help="steps per episode")
    ap.add_argument("--eval-seeds", type=int, default=3)
    ap.add_argument("--sigma", type=float, default=0.0, help="sensory noise, degrees")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    env = make_env(args.world, args.n, args.steps, args.sigma)
    try:
        Q, log = train(env, args.episodes, args.seed)
        turns = action_turns_deg(env.action_space.n, env.task.agent.dtheta_deg)
        greedy = Q.argmax(axis=1)
        eval_ss = np.random.SeedSequence([args.seed, 1]).spawn(args.eval_seeds)
        rnd = np.random.default_rng(np.random.SeedSequence([args.seed, 2]))
        learned = float(np.mean([run_episode(env, s, lambda st: int(greedy[st])) for s in eval_ss]))
        random = float(np.mean([run_episode(env, s, lambda st: int(rnd.integers(env.action_space.n)))
                                for s in eval_ss]))
    finally:
        env.close()
    out = {"world": args.world, "n": args.n, "episodes": args.episodes, "steps": args.steps, "log": log,
           "greedy_turn_deg": [float(turns[a]) for a in greedy], "Q": Q.tolist(),
           "eval_mean_reward": {"greedy": learned, "random": random}}
    if args.json:
        print(json.dumps(out))
        return out
    for row in log:
        print(f"episode {row['episode']}: mean reward {row['mean_reward']:+.3f} (epsilon {row['epsilon']:.2f})")
    print("greedy turn per state:")
    for s in range(9):
        seen = " (never updated)" if not np.any(Q[s]) else ""
        print(f"  {s}: {state_name(s):34s} {turns[greedy[s]]:+6.1f} deg{seen}")
    print(f"mean reward per step on {args.eval_seeds} fresh seeds: greedy {learned:+.3f}, random {random:+.3f}")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
