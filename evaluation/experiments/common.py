"""What every experiment shares: its error, argument checks, the base config, policy figures."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config, ScenarioConfig, load_preset
from pssim.errors import PssimError
from pssim.fileio import prepare_output_dir
from pssim.interpret import inspect_policy
from pssim.policy import Policy, load_policy

#: what an experiment writes into its folder (``--force`` on a pssim folder removes these, nothing else)
OWNED = ("per_seed.csv", "table.csv", "summary.json", "policies.csv", "*_sweep.png", "*_timeseries.png",
         "dqn.json", "dqn_log.csv", "dqn_run*.json", "dqn_log_run*.csv", "dqn_learning.png", "train", "report.html")


class ExperimentError(PssimError, ValueError):
    """An experiment option is invalid or its output folder is in the way (one-line message)."""


def prepare(out: str | Path, name: str, force: bool) -> Path:
    """The experiment's output folder (:func:`pssim.fileio.prepare_output_dir` rules)."""
    return prepare_output_dir(out, force, ExperimentError, command=f"experiment {name}", owned=OWNED)


def base_config(cfg: Config | None) -> Config:
    return load_preset("paper") if cfg is None else cfg


def resolve_policy(policy: Policy | str | Path | None) -> Policy:
    """A Policy object, a policy file, or None for the shipped default policy."""
    if isinstance(policy, Policy):
        return policy
    pol = load_policy(policy)
    pol.provenance.setdefault("source", str(policy) if policy else "shipped default policy")
    return pol


def resolve_policies(policy) -> list[tuple[int | None, Policy]]:
    """A policy set: ``[(run, Policy)]``.

    ``policy`` is one policy (object, file or None for the shipped default: ``[(None, pol)]``), a
    list of policies or files (runs numbered 0, 1, ...), or a folder: every ``*.json`` policy file
    in it, in name order, numbered by the digits in the name where each has distinct ones
    (``run_007.json`` -> run 7), else by position. An experiment evaluates every policy of the set
    on the same seeds, so its figures are distributions over training runs, not one snapshot.
    """
    if isinstance(policy, (list, tuple)):
        items = [resolve_policy(p) for p in policy]
        if not items:
            raise ExperimentError("the policy list is empty")
        return list(enumerate(items))
    if policy is not None and not isinstance(policy, Policy) and Path(policy).is_dir():
        folder = Path(policy)
        files = sorted(folder.glob("*.json"))
        if not files:
            raise ExperimentError(f"{folder}: no policy files (*.json) in this folder")
        digits = ["".join(ch for ch in f.stem if ch.isdigit()) for f in files]
        runs = ([int(d) for d in digits] if all(digits) and len(set(map(int, digits))) == len(files)
                else list(range(len(files))))
        out = []
        for r, f in zip(runs, files):
            out.append((r, resolve_policy(f)))
        ms = {(p.m, p.k) for _, p in out}
        if len(ms) > 1:
            raise ExperimentError(f"{folder}: the policies differ in (m, k) {sorted(ms)}; one experiment takes one kind")
        return out
    return [(None, resolve_policy(policy))]


def policy_set_summary(pols: list[tuple[int | None, Policy]], **scale: Any) -> dict[str, Any]:
    """The summary head of an experiment on a policy set (one policy: :func:`frozen_policy_summary`)."""
    if len(pols) == 1:
        return frozen_policy_summary(pols[0][1], **scale)
    return {"policy": f"{len(pols)} policies", "policies": [{"run": r, "source": p.provenance.get("source"),
                                                              **policy_stats(p)} for r, p in pols],
            "scale": {**scale, "policies": len(pols)}, "notes": [
                "figures pool every (policy, seed) rollout; the run column names the policy"]}


def seed_list(seeds: int | Sequence[int], first_seed: int) -> list[int]:
    if isinstance(seeds, (int, np.integer)):
        if seeds < 1:
            raise ExperimentError(f"seeds must be >= 1, got {seeds}")
        return list(range(int(first_seed), int(first_seed) + int(seeds)))
    out = [int(s) for s in seeds]
    if not out:
        raise ExperimentError("no evaluation seeds")
    return out


def check_steps(steps: int) -> int:
    if not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ExperimentError(f"steps must be an integer >= 1, got {steps!r}")
    return int(steps)


def nonempty(name: str, values: Sequence) -> list:
    values = list(values)
    if not values:
        raise ExperimentError(f"{name}: give at least one value")
    return values


def finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ExperimentError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ExperimentError(f"{name} must be finite, got {value!r}")
    return v


def eval_scenario(base: Config, N: int | None = None, **over: Any) -> ScenarioConfig:
    """The base scenario with N and any other field overridden (validated by ScenarioConfig)."""
    d = base.scenario.to_dict()
    if N is not None:
        d["N"] = int(N)
    d.update({k: (list(v) if isinstance(v, tuple) else v) for k, v in over.items()})
    return ScenarioConfig.from_dict(d, source="experiment scenario")


def check_policy_fits(pol: Policy, N: int) -> None:
    if pol.k >= N:
        raise ExperimentError(f"the policy uses k = {pol.k} neighbours, more than N - 1 = {N - 1}")


def policy_stats(pol: Policy) -> dict[str, Any]:
    """Entropy, certainty, deterministic rows and the conflict-state verdicts of a policy."""
    info = inspect_policy(pol)
    return {"entropy": info["average_entropy"], "certainty": info["average_certainty"],
            "deterministic_rows": len(info["deterministic_states"]),
            "conflict_2": info["conflicts"]["2"], "conflict_6": info["conflicts"]["6"],
            "state2_turn_deg": info["rules"][2]["turn_deg"], "state6_turn_deg": info["rules"][6]["turn_deg"]}


def frozen_policy_summary(pol: Policy, **scale: Any) -> dict[str, Any]:
    """The summary head of an experiment on one frozen policy."""
    return {"policy": pol.provenance.get("source"), "policy_stats": policy_stats(pol), "scale": dict(scale),
            "notes": []}


def run_extra(run: int | None) -> dict[str, Any]:
    """A case's extra row fields for one policy of a set (none for a single policy)."""
    return {} if run is None else {"run": int(run)}
