"""Figures with matplotlib (the ``figures`` extra): time series, trajectories, ECM heatmap, training curves."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pssim.policy import Policy, action_turns_deg, state_name  # noqa: E402


def plot_timeseries(results: Sequence, path: Path, labels: Sequence[str] | None = None, title: str = "") -> Path:
    """Polarization and elongation over time: median over seeds with the min-max spread.

    ``results`` is a list of RolloutResult, or a list of such lists (one group per label).
    """
    groups = [results] if labels is None else results
    labels = labels or ["PS policy"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for group, lab in zip(groups, labels):
        steps = min(len(r.t) for r in group)
        t = group[0].t[:steps]
        for ax, key in zip(axes, ("polarization", "elongation")):
            arr = np.array([getattr(r, key)[:steps] for r in group])
            line, = ax.plot(t, np.median(arr, axis=0), label=lab, lw=1.2)
            ax.fill_between(t, arr.min(axis=0), arr.max(axis=0), color=line.get_color(), alpha=0.2, lw=0)
    axes[0].set_ylabel("polarization")
    axes[0].set_ylim(0, 1.02)
    axes[1].set_ylabel("elongation ratio")
    axes[1].set_xlabel("step")
    axes[1].set_yscale("log")
    for r in groups[0]:
        s = r.summary()
        if s["first_arrival"] is not None:
            for ax in axes:
                ax.axvline(s["first_arrival"], color="0.6", lw=0.5, ls=":")
    axes[0].legend(loc="lower right", fontsize=8)
    axes[0].set_title(title or f"median and min-max over {len(groups[0])} seeds (dotted: first arrivals)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_trajectories(result, scenario, path: Path, max_agents: int = 200) -> Path:
    """Agent trajectories of one rollout (positions recorded every few steps) and the target."""
    fig, ax = plt.subplots(figsize=(6, 6))
    if result.positions is not None and len(result.positions):
        pos = result.positions
        n = min(pos.shape[1], max_agents)
        cmap = plt.get_cmap("viridis")
        for i in range(n):
            ax.plot(pos[:, i, 0], pos[:, i, 1], lw=0.4, color=cmap(i / max(1, n - 1)), alpha=0.7)
        c = pos.mean(axis=1)
        ax.plot(c[:, 0], c[:, 1], color="k", lw=1.2, label="centroid")
    tx, ty = scenario.target
    ax.plot([tx], [ty], marker="*", color="crimson", ms=14, label="target")
    ax.add_patch(plt.Circle((0, 0), scenario.R0, fill=False, ls="--", color="0.5"))
    ax.set_aspect("equal")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"trajectories, seed {result.seed}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_heatmap(policy: Policy, path: Path, title: str = "") -> Path:
    """The ECM probability table as a heatmap, rows named after states, columns by turn."""
    P = policy.probabilities()
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    fig, ax = plt.subplots(figsize=(max(6, 0.45 * policy.m + 3.5), 4.2))
    im = ax.imshow(P, cmap="magma", vmin=0, vmax=1, aspect="auto")
    ax.set_yticks(range(9), [f"{s}: {state_name(s)}" for s in range(9)], fontsize=7)
    step = max(1, policy.m // 15)
    ax.set_xticks(range(0, policy.m, step), [f"{t:g}" for t in turns[::step]], fontsize=7)
    ax.set_xlabel("turn (degrees, + = left)")
    for s in range(9):
        a = int(np.argmax(P[s]))
        ax.text(a, s, f"{P[s, a]:.2f}", ha="center", va="center", fontsize=6,
                color="black" if P[s, a] > 0.5 else "white")
    fig.colorbar(im, ax=ax, label="p(a|s)")
    ax.set_title(title or "ECM probability table", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_training(log_paths: Sequence[Path], path: Path) -> Path:
    """Entropy, certainty and end-of-episode polarization across episodes for each run's log.csv."""
    import csv

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for lp in log_paths:
        with open(lp, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            continue
        ep = np.array([int(r["episode"]) for r in rows])
        for ax, key in zip(axes, ("entropy", "certainty", "final_polarization")):
            ax.plot(ep, [float(r[key]) for r in rows], lw=0.7, alpha=0.7)
    for ax, key in zip(axes, ("average entropy", "average certainty", "polarization at episode end")):
        ax.set_ylabel(key, fontsize=8)
    axes[-1].set_xlabel("episode")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
