"""Reading a learned H: the ECM table with state names, entropy, certainty and decision rules.

The paper's "target-priority mechanism" concerns the two conflict states, where the
neighbours and the target lie on opposite sides: state 2 (neighbours right / target left)
and state 6 (neighbours left / target right). A state "follows the target" when its most
likely action turns towards the target, "follows the neighbours" when it turns towards
the neighbours, and is "straight" when the most likely action is the straight one. A row whose largest
probability is below ``2 / m`` (close to uniform: a state the agents rarely visited) has
no rule: it is "undecided", whatever its argmax happens to be.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .model import action_turns_deg, average_certainty, average_entropy, probability_table, row_entropies
from .policy import Policy, state_name

CONFLICT_STATES = (2, 6)
DETERMINISTIC_P = 0.95


def _side_of_turn(turn: float) -> str:
    return "left" if turn > 0 else "right" if turn < 0 else "straight"


def decision_rules(policy: Policy, threshold: float = DETERMINISTIC_P) -> list[dict[str, Any]]:
    """One rule per state: the most likely action, its turn, probability and what it follows."""
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    ent = row_entropies(policy.H)
    rules = []
    for s in range(9):
        a = int(np.argmax(P[s]))
        turn = float(turns[a])
        side = _side_of_turn(turn)
        sn, st = divmod(s, 3)
        n_side, t_side = ("right", "aligned", "left")[sn], ("right", "aligned", "left")[st]
        follows = []
        if P[s, a] < 2.0 / policy.m:
            follows.append("undecided")
        elif side != "straight":
            if side == t_side:
                follows.append("target")
            if side == n_side:
                follows.append("neighbours")
        elif t_side == "aligned" or n_side == "aligned":
            follows.append("aligned cue")
        rule = {
            "state": s, "name": state_name(s), "action": a, "turn_deg": turn, "p": float(P[s, a]),
            "entropy": float(ent[s]), "deterministic": bool(P[s, a] >= threshold),
            "follows": " and ".join(follows) if follows else "neither",
            "conflict": s in CONFLICT_STATES,
        }
        rules.append(rule)
    return rules


def conflict_verdict(rule: dict[str, Any]) -> str:
    """'target', 'neighbours', 'straight', 'undecided' or 'neither' for a conflict-state rule."""
    if rule["follows"] == "undecided":
        return "undecided"
    if rule["turn_deg"] == 0:
        return "straight"
    return rule["follows"] if rule["follows"] in ("target", "neighbours") else "neither"


def inspect_policy(policy: Policy) -> dict[str, Any]:
    """Everything ``pssim inspect`` reports, as a JSON-ready dict."""
    rules = decision_rules(policy)
    P = probability_table(policy.H)
    return {
        "m": policy.m, "k": policy.k, "dtheta_deg": policy.dtheta_deg, "theta_th_deg": policy.theta_th_deg,
        "actions_turn_deg": [float(x) for x in action_turns_deg(policy.m, policy.dtheta_deg)],
        "probabilities": P.round(6).tolist(),
        "average_entropy": average_entropy(policy.H),
        "max_entropy": float(np.log(policy.m)),
        "average_certainty": average_certainty(policy.H),
        "deterministic_states": [r["state"] for r in rules if r["deterministic"]],
        "rules": rules,
        "conflicts": {str(s): conflict_verdict(rules[s]) for s in CONFLICT_STATES},
        "provenance": policy.provenance,
    }


def policy_diff(a: Policy, b: Policy) -> dict[str, Any]:
    """What changed from policy ``a`` to ``b``, state by state, in turns (degrees), so that
    policies with different action sets (a robot-limited dtheta, say) compare too: the most
    likely turn and its probability, the mean turn E[turn | s], the row entropy, what the rule
    follows; the total-variation distance between the rows where both share one action set."""
    ra, rb = decision_rules(a), decision_rules(b)
    Pa, Pb = a.probabilities(), b.probabilities()
    ta, tb = action_turns_deg(a.m, a.dtheta_deg), action_turns_deg(b.m, b.dtheta_deg)
    same = a.m == b.m and abs(a.dtheta_deg - b.dtheta_deg) < 1e-12
    rows = []
    for s in range(9):
        rows.append({"state": s, "name": state_name(s),
                     "turn_deg": [ra[s]["turn_deg"], rb[s]["turn_deg"]], "p": [ra[s]["p"], rb[s]["p"]],
                     "mean_turn_deg": [float(Pa[s] @ ta), float(Pb[s] @ tb)],
                     "entropy": [ra[s]["entropy"], rb[s]["entropy"]],
                     "follows": [ra[s]["follows"], rb[s]["follows"]],
                     "changed_rule": ra[s]["follows"] != rb[s]["follows"] or
                                     (ra[s]["turn_deg"] > 0) != (rb[s]["turn_deg"] > 0),
                     "total_variation": float(0.5 * np.abs(Pa[s] - Pb[s]).sum()) if same else None})
    return {"a": a.provenance.get("source"), "b": b.provenance.get("source"),
            "max_turn_deg": [float(np.abs(ta).max()), float(np.abs(tb).max())],
            "average_entropy": [average_entropy(a.H), average_entropy(b.H)],
            "deterministic_states": [[r["state"] for r in ra if r["deterministic"]],
                                     [r["state"] for r in rb if r["deterministic"]]],
            "conflicts": [{str(c): conflict_verdict(ra[c]) for c in CONFLICT_STATES},
                          {str(c): conflict_verdict(rb[c]) for c in CONFLICT_STATES}],
            "states": rows}


def format_diff(d: dict[str, Any]) -> str:
    lines = [f"A: {d['a']}", f"B: {d['b']}",
             f"largest turn {d['max_turn_deg'][0]:g} -> {d['max_turn_deg'][1]:g} deg; average entropy "
             f"{d['average_entropy'][0]:.3f} -> {d['average_entropy'][1]:.3f}; deterministic states "
             f"{d['deterministic_states'][0]} -> {d['deterministic_states'][1]}",
             f"conflict states: {d['conflicts'][0]} -> {d['conflicts'][1]}", "",
             f"  {'state':<42s}{'most likely turn (p)':>28s}{'mean turn':>18s}{'entropy':>16s}  follows"]
    for r in d["states"]:
        mark = " *" if r["changed_rule"] else ""
        tv = "" if r["total_variation"] is None else f"  TV {r['total_variation']:.2f}"
        lines.append(f"  {r['state']} {r['name']:<40s}{r['turn_deg'][0]:+6.1f} ({r['p'][0]:.2f}) -> "
                     f"{r['turn_deg'][1]:+6.1f} ({r['p'][1]:.2f}){r['mean_turn_deg'][0]:+8.1f} -> "
                     f"{r['mean_turn_deg'][1]:+6.1f}{r['entropy'][0]:7.2f} -> {r['entropy'][1]:5.2f}  "
                     f"{r['follows'][0]} -> {r['follows'][1]}{mark}{tv}")
    lines.append("  (* the rule changed side or what it follows)")
    return "\n".join(lines)


def format_table(policy: Policy, width: int = 5) -> str:
    """The 9 x m probability table as text, rows named after the states."""
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    name_w = max(len(state_name(s)) for s in range(9)) + 6
    head = " " * name_w + "".join(f"{t:>{width + 1}.0f}" for t in turns)
    lines = ["p(action | state); columns: turn in degrees (+ = left)", head]
    for s in range(9):
        cells = "".join(f"{p:>{width + 1}.2f}" if p >= 0.005 else f"{'.':>{width + 1}}" for p in P[s])
        lines.append(f"{s}  {state_name(s):<{name_w - 3}}{cells}")
    return "\n".join(lines)
