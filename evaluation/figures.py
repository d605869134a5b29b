"""Figures with matplotlib (the ``figures`` extra): time series, trajectories, ECM heatmap, training curves.

``timeseries_figure`` and ``training_figure`` return the matplotlib Figure (tests look at its parts);
the ``plot_*`` functions write a PNG and return its path."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pssim.model import action_turns_deg  # noqa: E402
from pssim.policy import Policy, state_name  # noqa: E402


def _median_or_none(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def timeseries_figure(results: Sequence, labels: Sequence[str] | None = None, title: str = ""):
    """The figure of :func:`plot_timeseries` (a matplotlib Figure; the caller closes it)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    groups = [results] if labels is None else results
    labels = list(labels or ["PS policy"])
    fig = plt.figure(figsize=(8, 6.6 + 0.12 * len(groups)), layout="constrained")
    gs = fig.add_gridspec(3, 1, height_ratios=[3, 3, 0.5 + 0.35 * len(groups)])
    ax_p = fig.add_subplot(gs[0])
    ax_e = fig.add_subplot(gs[1], sharex=ax_p)
    ax_ev = fig.add_subplot(gs[2], sharex=ax_p)
    handles = []
    for i, (group, lab) in enumerate(zip(groups, labels)):
        steps = min(len(r.t) for r in group)
        t = group[0].t[:steps]
        colour = f"C{i % 10}"
        for ax, key in zip((ax_p, ax_e), ("polarization", "elongation")):
            arr = np.array([getattr(r, key)[:steps] for r in group])
            ax.plot(t, np.median(arr, axis=0), color=colour, lw=1.2)
            ax.fill_between(t, arr.min(axis=0), arr.max(axis=0), color=colour, alpha=0.2, lw=0)
        handles.append(Line2D([], [], color=colour, lw=1.5, label=lab))
        # events: the steady window (median over seeds) as a bar, each seed's first arrival as a tick,
        # the median first arrival as a dashed line through the data panels
        summ = [r.summary() for r in group]
        wins = [s["steady_window"] for s in summ if s.get("steady_window")]
        if wins:
            a, b = float(np.median([w[0] for w in wins])), float(np.median([w[1] for w in wins]))
            ax_ev.barh(i, b - a, left=a, height=0.55, color=colour, alpha=0.35, lw=0)
        firsts = [s["first_arrival"] for s in summ if s.get("first_arrival") is not None]
        if firsts:
            ax_ev.plot(firsts, [i] * len(firsts), ls="", marker="|", ms=9, mew=1.5, color=colour)
            med = _median_or_none(firsts)
            for ax in (ax_p, ax_e):
                ax.axvline(med, color=colour, lw=0.9, ls="--")
            ax_ev.plot([med], [i], ls="", marker="v", ms=6, color=colour)
    ax_p.set_ylabel("polarization")
    ax_p.set_ylim(0, 1.02)
    ax_e.set_ylabel("elongation ratio")
    ax_e.set_yscale("log")
    ax_ev.set_yticks(range(len(groups)), labels, fontsize=7)
    ax_ev.set_ylim(len(groups) - 0.5, -0.5)
    ax_ev.set_xlabel("step")
    ax_ev.set_title("steady window (bar, median over seeds) and first arrivals (ticks: seeds, triangle: median)",
                    fontsize=7, loc="left")
    for ax in (ax_p, ax_e):
        ax.tick_params(labelbottom=False)
        ax.grid(alpha=0.3)
    ax_ev.grid(axis="x", alpha=0.3)
    handles += [Patch(color="0.5", alpha=0.3, label="min-max over seeds"),
                Line2D([], [], color="0.3", ls="--", lw=0.9, label="median first arrival"),
                Patch(color="0.5", alpha=0.35, label="steady window"),
                Line2D([], [], color="0.3", ls="", marker="|", ms=9, label="first arrival, per seed")]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(4, len(handles)), fontsize=7, frameon=False)
    n = len(groups[0])
    fig.suptitle(title or "polarization and elongation over time", fontsize=10)
    ax_p.set_title(f"lines: median over {n} seed{'s' if n != 1 else ''}; bands: min-max", fontsize=8)
    return fig


def plot_timeseries(results: Sequence, path: Path, labels: Sequence[str] | None = None, title: str = "") -> Path:
    """Polarization and elongation over time: median over seeds with the min-max spread, the
    median first arrival dashed, and a strip below with each group's steady window and first
    arrivals; the legend sits below the axes, off the data.

    ``results`` is a list of RolloutResult, or a list of such lists (one group per label).
    """
    fig = timeseries_figure(results, labels, title)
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


def _read_logs(log_paths: Sequence[Path]) -> list[dict[str, np.ndarray]]:
    import csv

    runs = []
    for lp in log_paths:
        with open(lp, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            continue
        run = {"episode": np.array([int(r["episode"]) for r in rows])}
        for key in rows[0]:
            if key == "episode":
                continue
            try:
                run[key] = np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows])
            except ValueError:
                continue
        runs.append(run)
    return runs


def _spread(runs: list[dict[str, np.ndarray]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Episodes, median, 2.5th and 97.5th percentile over the runs that logged that episode."""
    eps = np.unique(np.concatenate([r["episode"] for r in runs if key in r]))
    table = np.full((len(runs), len(eps)), np.nan)
    for i, r in enumerate(runs):
        if key in r:
            table[i, np.searchsorted(eps, r["episode"])] = r[key]
    ok = ~np.all(np.isnan(table), axis=0)
    eps, table = eps[ok], table[:, ok]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(table, axis=0)
        lo, hi = np.nanpercentile(table, [2.5, 97.5], axis=0)
    return eps, med, lo, hi


TRAINING_PANELS = (("mean_reward", "mean reward per agent-step"), ("entropy", "average entropy (nats)"),
                   ("certainty", "average certainty"))


def training_figure(log_paths: Sequence[Path], *, certainty: bool = True, title: str = ""):
    """The figure of :func:`plot_training` (a matplotlib Figure; the caller closes it)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    runs = _read_logs(log_paths)
    panels = [p for p in TRAINING_PANELS if certainty or p[0] != "certainty"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.3 * len(panels) + 1.2), sharex=True, layout="constrained")
    n = len(runs)
    for ax, (key, ylabel) in zip(axes, panels):
        if runs and any(key in r for r in runs):
            eps, med, lo, hi = _spread(runs, key)
            ax.fill_between(eps, lo, hi, color="C0", alpha=0.25, lw=0)
            ax.plot(eps, med, color="C0", lw=1.2)
        else:
            ax.text(0.5, 0.5, f"no {key} in the logs", transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("episode")
    fig.suptitle(title or f"PS training: {n} run{'s' if n != 1 else ''}", fontsize=10)
    handles = [Line2D([], [], color="C0", lw=1.5, label=f"median over {n} run{'s' if n != 1 else ''}"),
               Patch(color="C0", alpha=0.25, label="2.5-97.5 percentile over runs" if n > 1
                     else "spread over runs (one run: none)")]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    return fig


def plot_training(log_paths: Sequence[Path], path: Path, *, certainty: bool = True, title: str = "",
                  probabilities: bool = True) -> Path:
    """Training curves of every run's log.csv: mean reward per agent-step, entropy and (optional)
    certainty per episode, the median over runs with a shaded 2.5-97.5 percentile band; title,
    axis labels and a legend below the axes.

    With ``probabilities`` (the default), when ``path`` lies in the training folder itself (every
    log is ``FOLDER/run_XXX/log.csv`` and ``path`` is in ``FOLDER``) and every run has its
    ``probabilities.csv``, ``probabilities.png`` (:func:`plot_probabilities`) is written beside it."""
    fig = training_figure(log_paths, certainty=certainty, title=title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    folder = Path(path).parent
    probs = [Path(lp).parent / "probabilities.csv" for lp in log_paths]
    if (probabilities and log_paths and all(Path(lp).parent.parent.resolve() == folder.resolve() for lp in log_paths)
            and all(p.is_file() for p in probs)):
        plot_probabilities(probs, folder / "probabilities.png", dtheta_deg=_training_dtheta(folder))
    return Path(path)


def read_probabilities(prob_paths: Sequence[Path]) -> tuple[np.ndarray, np.ndarray, int]:
    """Every run's ``probabilities.csv`` (:mod:`pssim.training`) on a common episode axis.

    Returns (episodes (E,), P (runs, E, 9, m) with NaN where a run has no row for an episode, m)."""
    import csv

    tables = []
    m = None
    for pp in prob_paths:
        with open(pp, newline="", encoding="utf-8") as fh:
            header = next(csv.reader(fh), None)
        if not header or header[0] != "episode" or (len(header) - 1) % 9:
            raise ValueError(f"{pp}: not a pssim probabilities.csv (header {header[:3] if header else header})")
        mm = (len(header) - 1) // 9
        if m is not None and mm != m:
            raise ValueError(f"{pp}: {mm} actions per state, the other runs have {m}")
        m = mm
        data = np.loadtxt(pp, delimiter=",", skiprows=1, ndmin=2)
        tables.append(data.reshape(-1, 1 + 9 * m))
    if m is None:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0, 9, 1)), 1
    eps = np.unique(np.concatenate([t[:, 0] for t in tables])).astype(np.int64)
    P = np.full((len(tables), len(eps), 9, m), np.nan)
    for i, t in enumerate(tables):
        if len(t):
            P[i, np.searchsorted(eps, t[:, 0].astype(np.int64))] = t[:, 1:].reshape(-1, 9, m)
    return eps, P, m


def probabilities_figure(prob_paths: Sequence[Path], *, dtheta_deg: float | None = None, title: str = "",
                         max_points: int = 2000):
    """The figure of :func:`plot_probabilities` (a matplotlib Figure; the caller closes it).

    A 3 x 3 grid laid out like the percept (rows: neighbours right / aligned / left; columns:
    target right / aligned / left). Each panel stacks p(a|s) of every action over the episodes,
    the mean over runs (a mean of distributions is one, so the stack fills [0, 1]); colour is the
    action's turn (blue right, red left, grey straight). With several runs a dashed line gives
    the median over runs of the row's largest probability: high dashes over a mixed stack mean
    the runs each settled, but on different actions (the urn-like lock-in of a row whose
    actions all earn about the same reward)."""
    import warnings

    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    eps, P, m = read_probabilities(prob_paths)
    n = P.shape[0]
    if dtheta_deg is None:
        turns = np.arange(m) - (m - 1) / 2  # in units of dtheta
        unit = "dtheta"
    else:
        turns = action_turns_deg(m, dtheta_deg)
        unit = "deg"
    tmax = max(float(np.abs(turns).max()), 1e-12)
    norm = Normalize(-tmax, tmax)
    cmap = plt.get_cmap("coolwarm")
    colors = [(0.75, 0.75, 0.75, 1.0) if t == 0 else cmap(norm(t)) for t in turns]
    if len(eps) > max_points:  # thin the episode axis for drawing only
        keep = np.unique(np.linspace(0, len(eps) - 1, max_points).round().astype(int))
        eps, P = eps[keep], P[:, keep]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(P, axis=0) if n else P.sum(axis=0)  # (E, 9, m)
        top = np.nanmedian(np.nanmax(P, axis=3), axis=0) if n else None  # (E, 9)
    fig, axes = plt.subplots(3, 3, figsize=(12, 8.6), sharex=True, sharey=True, layout="constrained")
    for s in range(9):
        ax = axes[s // 3, s % 3]
        if len(eps):
            ax.stackplot(eps, mean[:, s, :].T, colors=colors, edgecolor="white", lw=0.25)
            if n > 1:
                ax.plot(eps, top[:, s], color="black", lw=0.9, ls="--")
            last = P[:, -1, s, :]
            ok = ~np.isnan(last).any(axis=1)
            if ok.any():
                fa = np.argmax(last[ok], axis=1)
                mode = int(np.bincount(fa, minlength=m).argmax())
                note = (f"final most likely turn {turns[mode]:+g} {unit}" +
                        (f" in {int((fa == mode).sum())}/{int(ok.sum())} runs" if n > 1 else
                         f" (p {last[ok][0, mode]:.2f})"))
                ax.text(0.02, 0.03, note, transform=ax.transAxes, fontsize=7,
                        bbox={"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 1.5})
        else:
            ax.text(0.5, 0.5, "no episodes logged", transform=ax.transAxes, ha="center", va="center", color="0.4")
        ax.set_title(f"{s}: {state_name(s)}" + ("  [conflict]" if s in (2, 6) else ""), fontsize=8)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.25)
        if s % 3 == 0:
            ax.set_ylabel("p(action | state)", fontsize=8)
        if s // 3 == 2:
            ax.set_xlabel("episode", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axes, shrink=0.6, label=f"action's turn ({unit}, + = left)")
    stack = f"stacked: p(a|s), mean over {n} run{'s' if n != 1 else ''}"
    handles = [Line2D([], [], color="0.5", lw=6, label=stack)]
    if n > 1:
        handles.append(Line2D([], [], color="black", lw=0.9, ls="--",
                              label="median over runs of the row's largest p (each run's certainty)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    fig.suptitle(title or "Action probabilities per state over the training episodes", fontsize=10)
    return fig


def plot_probabilities(prob_paths: Sequence[Path], path: Path, *, dtheta_deg: float | None = None,
                       title: str = "") -> Path:
    """Every run's per-episode action probabilities (``run_*/probabilities.csv``) as the 3 x 3
    grid of :func:`probabilities_figure`, written as a PNG."""
    fig = probabilities_figure(prob_paths, dtheta_deg=dtheta_deg, title=title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _training_dtheta(folder: Path) -> float | None:
    import json

    try:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
        return float(manifest["config"]["agent"]["dtheta_deg"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
