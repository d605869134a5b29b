"""Learning diagnostics: where the agents spend their steps and what each action would have earned.

Why a row of H converges (or does not) follows from two things the probability table does
not show: how often the agents visit the state, and how much the reward separates the
actions there. :func:`visit_diagnostics` measures both on frozen traced rollouts of the fast
path (:func:`pssim.episode.evaluate_episode`), per percept state and split at each agent's
own arrival:

- **visits** before and after the agent's own arrival. An agent arrives at the first time
  it is within ``scenario.arrival_radius`` of the (possibly moving) target, as in
  :class:`pssim.rollout.RolloutResult` (time 0 is the start state, time t + 1 the state after
  step t). A step t perceived at time t counts as *after* when the agent had arrived at a
  time <= t: an agent that starts inside the radius has every visit after.
- **|target angle|**: the mean absolute angle between the heading and the direction to the
  target at those visits, degrees (the percept's theta_t without noise).
- **reward spread between actions**: for a sample of visits, the one-step reward each of
  the m actions would have earned from that agent's position and heading at that step
  (the reference :func:`pssim.model.learning.rewards` with the agent's w_d, w_o,
  distance_reward and cosine_heading; the counterfactual turn and move of docs/model.md
  section 3). Per state and phase: the mean reward of the best and the worst action per
  visit, their gap, the gap relative to the best, the mean reward of every action, and the
  action that is best most often. A gap that is small against the reward itself means every
  action is reinforced nearly alike, and the row's weights then grow like a Polya urn
  (whichever action happened to be drawn more often early gets drawn more often later).

The counterfactual is one step: with glow damping eta the learning also credits a pair with
(1 - eta) of the next step's reward, (1 - eta)^2 of the one after, and so on, so a row whose
one-step best turn differs from its learned turn (state 0 of the shipped policy) is one whose
credit comes from the steps that follow.

Visits are sampled per (state, phase) group, up to ``sample`` per seed, so that a state
visited 20 times during navigation keeps all 20 beside one visited 90,000 times after
arrival. Everything is numpy over the (steps, N) trace; a 10,000-step N = 50 rollout takes a
fraction of a second plus the rollout itself.
"""

from __future__ import annotations

import time
from typing import Any, Iterable

import numpy as np

from .episode import evaluate_episode, rollout_seeds
from .model import action_turns_deg, action_turns_rad, initial_state
from .model.learning import rewards
from .policy import state_name

PHASES = ("before", "after")

#: visits sampled per (state, phase) group and seed for the counterfactual rewards
DEFAULT_SAMPLE = 1000


def _targets(scenario, steps: int) -> np.ndarray:
    """(steps + 1, 2) target positions at times 0..steps (:func:`pssim.model.target_at`, vectorised)."""
    t = np.arange(steps + 1, dtype=np.float64)
    tx, ty = scenario.target
    vx, vy = scenario.target_velocity
    return np.column_stack([tx + vx * scenario.dt * t, ty + vy * scenario.dt * t])


def arrival_times(positions: np.ndarray, targets: np.ndarray, radius: float) -> np.ndarray:
    """(N,) the first time index at which each agent is within ``radius`` of the target;
    ``len(positions)`` (never) where it does not arrive.

    Args:
        positions: (T + 1, N, 2) positions at times 0..T (the start state first).
        targets: (T + 1, 2) target positions at the same times.
    """
    w = positions - targets[:, None, :]
    inside = w[..., 0] * w[..., 0] + w[..., 1] * w[..., 1] <= float(radius) ** 2
    first = np.argmax(inside, axis=0)
    return np.where(inside.any(axis=0), first, positions.shape[0])


def counterfactual_rewards(prev_positions: np.ndarray, prev_headings: np.ndarray, prev_targets: np.ndarray,
                           agent, scenario) -> np.ndarray:
    """(K, m) the reward every action would have earned in one step from K (position, heading).

    ``prev_targets`` (K, 2) is the target at the step's start; the target then moves by
    ``target_velocity * dt``. Each action turns the heading by its turn and moves v dt along
    it (docs/model.md section 3); the reward is :func:`pssim.model.learning.rewards` with the
    agent's readings (section 7). The reward depends only on positions relative to the
    target, so every sample is computed with the target at the origin (one numpy call for
    all K x m pairs, whatever step each sample comes from).
    """
    p0 = np.asarray(prev_positions, dtype=np.float64) - np.asarray(prev_targets, dtype=np.float64)
    h0 = np.asarray(prev_headings, dtype=np.float64)
    k, m = p0.shape[0], agent.m
    turns = action_turns_rad(m, agent.dtheta_deg)
    c, s = np.cos(turns)[None, :], np.sin(turns)[None, :]
    hx, hy = h0[:, 0:1], h0[:, 1:2]
    nh = np.stack([c * hx - s * hy, s * hx + c * hy], axis=-1)  # (K, m, 2)
    step = float(scenario.v * scenario.dt)
    npos = p0[:, None, :] + step * nh
    moved = np.array(scenario.target_velocity, dtype=np.float64) * float(scenario.dt)
    r = rewards(np.repeat(p0, m, axis=0), np.zeros(2), npos.reshape(-1, 2), nh.reshape(-1, 2), moved,
                agent.w_d, agent.w_o, step, distance=agent.distance_reward, cosine=agent.cosine_heading,
                prev_headings=np.repeat(h0, m, axis=0))
    return r.reshape(k, m)


def traced_rollout(H: np.ndarray, agent, scenario, seed: int, steps: int | None = None) -> dict[str, np.ndarray]:
    """One frozen traced rollout on the fast path with the start state prepended.

    Returns ``positions`` and ``headings`` (T + 1, N, 2) at times 0..T, ``states`` and
    ``actions`` (T, N) of each step, ``targets`` (T + 1, 2) and the record's ``state_counts``.
    The seed is the one of ``pssim evaluate`` (:func:`pssim.episode.rollout_seeds`).
    """
    steps = scenario.steps if steps is None else int(steps)
    ss = rollout_seeds(int(seed))
    pos0, head0 = initial_state(scenario, np.random.default_rng(ss[0]))
    rec = evaluate_episode(H, agent, scenario, ss, steps=steps, trace=True)
    tr = rec.trace
    return {"positions": np.concatenate([pos0[None], tr["positions"]]),
            "headings": np.concatenate([head0[None], tr["headings"]]),
            "states": tr["states"], "actions": tr["actions"], "targets": _targets(scenario, steps),
            "state_counts": rec.state_counts}


def _zeros(m: int) -> dict[str, Any]:
    return {"visits": np.zeros(9, dtype=np.int64), "angle": np.zeros(9), "samples": np.zeros(9, dtype=np.int64),
            "best": np.zeros(9), "worst": np.zeros(9), "gap": np.zeros(9), "by_action": np.zeros((9, m)),
            "best_count": np.zeros((9, m), dtype=np.int64), "policy_rank": np.zeros(9),
            "all_positive": np.zeros(9), "all_negative": np.zeros(9)}


def visit_diagnostics(policy, scenario, agent, seeds: int | Iterable[int], steps: int | None = None, *,
                      sample: int = DEFAULT_SAMPLE) -> dict[str, Any]:
    """Per-state visits, target angles and counterfactual reward spread, before / after arrival.

    Args:
        policy: a :class:`pssim.policy.Policy` (its H is frozen; its k, m, dtheta and
            theta_th must be the agent's).
        scenario, agent: :class:`pssim.config.ScenarioConfig` and ``AgentConfig`` (the reward
            readings w_d, w_o, distance_reward, cosine_heading come from ``agent``).
        seeds: rollout seeds, or a count (seeds 0..count-1).
        steps: steps per rollout (default ``scenario.steps``).
        sample: visits per (state, phase) group and seed for the counterfactual rewards.

    Returns:
        A JSON-ready dict: ``states`` (9 rows with ``visits``, ``target_angle_deg`` and
        ``reward`` per phase), ``after_fraction`` (agent-steps after the agent's own arrival),
        ``arrived_fraction``, ``mean_arrival_step`` and the settings.
    """
    t0 = time.perf_counter()
    seeds = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("visit_diagnostics needs at least one seed")
    if (policy.m, policy.k) != (agent.m, agent.k) or abs(policy.dtheta_deg - agent.dtheta_deg) > 1e-12 \
            or abs(policy.theta_th_deg - agent.theta_th_deg) > 1e-12:
        raise ValueError("the agent's k, m, dtheta and theta_th must be the policy's")
    steps = scenario.steps if steps is None else int(steps)
    m, n = agent.m, scenario.N
    H = np.ascontiguousarray(policy.H, dtype=np.float64)
    P = policy.probabilities()
    policy_action = P.argmax(axis=1)
    acc = {ph: _zeros(m) for ph in PHASES}
    arrivals: list[int] = []
    for seed in seeds:
        tr = traced_rollout(H, agent, scenario, seed, steps)
        arrivals += _add_rollout(acc, tr, int(seed), steps, scenario, agent, policy_action, sample)
    turns = action_turns_deg(m, agent.dtheta_deg)
    rows = [_state_row(s, acc, P, policy_action, turns) for s in range(9)]
    total = n * steps * len(seeds)
    n_after = int(acc["after"]["visits"].sum())
    return {
        "seeds": seeds, "steps": steps, "N": n, "agent_steps": total,
        "after_fraction": n_after / total if total else None,
        "arrived_fraction": len(arrivals) / (n * len(seeds)),
        "mean_arrival_step": float(np.mean(arrivals)) if arrivals else None,
        "arrival_radius": float(scenario.arrival_radius), "target": [float(x) for x in scenario.target],
        "target_velocity": [float(x) for x in scenario.target_velocity],
        "rewards": {"w_d": agent.w_d, "w_o": agent.w_o, "distance_reward": agent.distance_reward,
                    "cosine_heading": agent.cosine_heading},
        "sample_per_group_and_seed": int(sample), "actions_turn_deg": [float(x) for x in turns],
        "states": rows, "seconds": time.perf_counter() - t0,
    }


def _add_rollout(acc: dict[str, dict], tr: dict[str, np.ndarray], seed: int, steps: int, scenario, agent,
                 policy_action: np.ndarray, sample: int) -> list[int]:
    """Add one traced rollout's visits, target angles and sampled counterfactual rewards to ``acc``
    (per phase); the arrival steps of the agents that arrived."""
    X, Hd, S, tg = tr["positions"], tr["headings"], tr["states"], tr["targets"]
    arr = arrival_times(X, tg, scenario.arrival_radius)
    after = np.arange(steps)[:, None] >= arr[None, :]  # (T, N): perceived at time t >= own arrival
    w = tg[:steps, None, :] - X[:steps]
    h = Hd[:steps]
    ang = np.abs(np.degrees(np.arctan2(h[..., 0] * w[..., 1] - h[..., 1] * w[..., 0],
                                       h[..., 0] * w[..., 0] + h[..., 1] * w[..., 1])))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5D1A6]))
    flat_s, flat_after, flat_ang = S.ravel(), after.ravel(), ang.ravel()
    for ph, mask in (("before", ~flat_after), ("after", flat_after)):
        a = acc[ph]
        a["visits"] += np.bincount(flat_s[mask], minlength=9)
        a["angle"] += np.bincount(flat_s[mask], weights=flat_ang[mask], minlength=9)
        idx = _sample_visits(mask, flat_s, sample, rng)
        if not len(idx):
            continue
        t, i = np.divmod(idx, scenario.N)
        R = counterfactual_rewards(X[t, i], Hd[t, i], tg[t], agent, scenario)
        _add_rewards(a, flat_s[idx], R, policy_action)
    return [int(x) for x in arr if x <= steps]


def _sample_visits(mask: np.ndarray, flat_s: np.ndarray, sample: int, rng: np.random.Generator) -> np.ndarray:
    """Flat (step, agent) indices of the visits in ``mask``: up to ``sample`` per state, in order."""
    picks = []
    for s in range(9):
        idx = np.flatnonzero(mask & (flat_s == s))
        if len(idx) > sample:
            idx = np.sort(rng.choice(idx, size=sample, replace=False))
        picks.append(idx)
    return np.concatenate(picks)


def _add_rewards(a: dict[str, np.ndarray], st: np.ndarray, R: np.ndarray, policy_action: np.ndarray) -> None:
    """Add the counterfactual rewards ``R`` (K, m) of K sampled visits in states ``st`` to one phase."""
    best, worst = R.max(axis=1), R.min(axis=1)
    a["samples"] += np.bincount(st, minlength=9)
    a["best"] += np.bincount(st, weights=best, minlength=9)
    a["worst"] += np.bincount(st, weights=worst, minlength=9)
    a["gap"] += np.bincount(st, weights=best - worst, minlength=9)
    a["all_positive"] += np.bincount(st, weights=worst > 0, minlength=9)
    a["all_negative"] += np.bincount(st, weights=best < 0, minlength=9)
    np.add.at(a["by_action"], st, R)
    np.add.at(a["best_count"], (st, R.argmax(axis=1)), 1)
    # rank of the policy's most likely action among the m rewards (0 = the best)
    mine = R[np.arange(len(st)), policy_action[st]]
    a["policy_rank"] += np.bincount(st, weights=(R > mine[:, None]).sum(axis=1), minlength=9)


def _state_row(s: int, acc: dict[str, dict], P: np.ndarray, policy_action: np.ndarray,
               turns: np.ndarray) -> dict[str, Any]:
    """One state's row of the result: the policy's turn there, and per phase visits, angle and reward."""
    row: dict[str, Any] = {"state": s, "name": state_name(s), "policy_action": int(policy_action[s]),
                           "policy_turn_deg": float(turns[policy_action[s]]),
                           "policy_p": float(P[s, policy_action[s]]), "visits": {}, "target_angle_deg": {},
                           "reward": {}}
    for ph in PHASES:
        a = acc[ph]
        v, k = int(a["visits"][s]), int(a["samples"][s])
        row["visits"][ph] = v
        row["target_angle_deg"][ph] = float(a["angle"][s] / v) if v else None
        if not k:
            row["reward"][ph] = {"samples": 0}
            continue
        bc = a["best_count"][s]
        ba = int(np.argmax(bc))
        best = float(a["best"][s] / k)
        gap = float(a["gap"][s] / k)
        row["reward"][ph] = {
            "samples": k, "best_mean": best, "worst_mean": float(a["worst"][s] / k), "gap_mean": gap,
            "gap_relative": gap / abs(best) if best else None,
            "all_positive_share": float(a["all_positive"][s] / k),
            "all_negative_share": float(a["all_negative"][s] / k),
            "mean_by_action": [float(x) for x in a["by_action"][s] / k],
            "best_action": ba, "best_turn_deg": float(turns[ba]), "best_action_share": float(bc[ba] / k),
            "policy_action_rank_mean": float(a["policy_rank"][s] / k),
        }
    return row


def row_reading(r: dict[str, Any]) -> str:
    """One line on what a state's row learns from: where its visits are and whether the reward there
    separates the actions (one turn best nearly always), reinforces them all alike (every action's
    reward positive: an urn) or punishes them all."""
    b, a = r["visits"]["before"], r["visits"]["after"]
    if not a + b:
        return "never visited: the row keeps its initial weights"
    ph = "after" if a > b else "before"
    q = r["reward"][ph]
    share = 100 * max(a, b) / (a + b)
    where = f"{share:.0f}% of visits {ph} arrival"
    if not q.get("samples"):
        return where
    best = f"{q['best_turn_deg']:+.0f} ({100 * q['best_action_share']:.0f}%)"
    pol = f"policy {r['policy_turn_deg']:+.0f}"
    if q["all_positive_share"] >= 0.9:
        what = (f"every action rewarded (gap {100 * (q['gap_relative'] or 0):.0f}% of the best): urn-like; "
                f"best {best}")
    elif q["all_negative_share"] >= 0.9:
        what = f"every action punished; least bad {best}"
    elif q["best_action_share"] >= 0.8:
        what = f"the reward singles out {best}"
    else:
        what = f"the best turn varies: {best}"
    what += f"; {pol}"
    return f"{where}: {what}"


def _f(x, fmt: str, none: str = "-") -> str:
    return none if x is None else format(x, fmt)


def format_diagnostics(d: dict[str, Any]) -> str:
    """The per-state table of :func:`visit_diagnostics` as text."""
    rw = d["rewards"]
    seeds = ", ".join(str(x) for x in d["seeds"]) if len(d["seeds"]) <= 3 else f"{d['seeds'][0]}..{d['seeds'][-1]}"
    lines = [f"learning diagnostics: {len(d['seeds'])} frozen rollout(s) (seed {seeds}) x {d['steps']} steps, "
             f"N = {d['N']}, target ({d['target'][0]:g}, {d['target'][1]:g}), arrival radius {d['arrival_radius']:g}",
             f"  arrived: {100 * d['arrived_fraction']:.0f}% of agents (mean arrival step "
             f"{_f(d['mean_arrival_step'], '.0f')}); {100 * d['after_fraction']:.0f}% of all agent-steps come after "
             "the agent's own arrival",
             "",
             "visits per state, before / after the agent's own arrival, and the mean |target angle| at those visits",
             f"  {'state':<42s}{'before':>9s}{'after':>10s}{'after %':>9s}   {'|target angle| deg':>18s}",
             f"  {'':<42s}{'':>9s}{'':>10s}{'':>9s}   {'before':>8s}{'after':>10s}"]
    for r in d["states"]:
        b, a = r["visits"]["before"], r["visits"]["after"]
        tot = b + a
        share = _f(100 * a / tot if tot else None, "8.0f")
        ang = r["target_angle_deg"]
        lines.append(f"  {r['state']} {r['name']:<40s}{b:>9d}{a:>10d}{share:>9s}   "
                     f"{_f(ang['before'], '8.1f'):>8s}{_f(ang['after'], '10.1f'):>10s}")
    lines += ["",
              "reward spread between actions: the one-step reward each action would have earned from the visited",
              f"  position and heading (w_d {rw['w_d']:g}, w_o {rw['w_o']:g}, distance {rw['distance_reward']}, cosine "
              f"{rw['cosine_heading']}; up to {d['sample_per_group_and_seed']}",
              "  sampled visits per state, phase and seed; one step only: the glow also credits each pair with",
              "  (1 - eta) of the next step's reward, and so on)",
              "  best / worst: mean reward of the best and the worst action per visit; gap = best - worst (gap/best",
              "  where even the worst is positive on average); all > 0: share of visits where every action earns a",
              "  positive reward, so every action is reinforced and the row grows like a Polya urn; best turn: the",
              "  turn that is best most often (share of visits); policy: the row's most likely turn (p)",
              f"  {'state':<8s}{'phase':<8s}{'samples':>8s}{'best':>9s}{'worst':>9s}{'gap':>8s}{'gap/best':>10s}"
              f"{'all > 0':>9s}{'best turn':>16s}{'policy turn (p)':>18s}"]
    for r in d["states"]:
        for j, ph in enumerate(PHASES):
            q = r["reward"][ph]
            head = f"  {r['state'] if j == 0 else '':<8}{ph:<8s}"
            pol = f"{r['policy_turn_deg']:+6.0f} ({r['policy_p']:.2f})" if j == 0 else ""
            if not q["samples"]:
                lines.append(f"{head}{0:>8d}{'(not visited)':>35s}{'':>35s}{pol:>18s}".rstrip())
                continue
            rel = f"{100 * q['gap_relative']:.0f}%" if q["worst_mean"] > 0 else "-"
            lines.append(f"{head}{q['samples']:>8d}{q['best_mean']:>+9.3f}{q['worst_mean']:>+9.3f}{q['gap_mean']:>8.3f}"
                         f"{rel:>10s}{100 * q['all_positive_share']:>8.0f}%"
                         f"{q['best_turn_deg']:>+9.0f} ({100 * q['best_action_share']:3.0f}%)"
                         f"{pol:>18s}".rstrip())
    lines += ["", "what each row learns from, in the phase with most of its visits (best: the turn best most often, "
              "share of visits):"]
    for r in d["states"]:
        lines.append(f"  {r['state']} {r['name']:<40s} {row_reading(r)}")
    conf = [d["states"][s] for s in (2, 6)]
    lines += ["", "conflict states: " + "; ".join(
        f"state {r['state']} visited {r['visits']['before']} times before and {r['visits']['after']} after arrival"
        for r in conf)]
    lines.append(f"({d['seconds']:.1f} s)")
    return "\n".join(lines)
