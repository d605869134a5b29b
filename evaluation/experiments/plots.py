"""The experiments' sweep figure: each figure's median and 95% interval against the swept setting."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

PANELS = [("polarization_aligned", "polarization at t = 100"), ("elongation_steady", "elongation, steady median"),
          ("elongation_peak", "elongation, peak"), ("success_rate", "success rate")]


def _yerr(rows: list[dict], key: str) -> tuple[list[float], np.ndarray]:
    ys = [np.nan if t.get(key) is None else t[key] for t in rows]
    lo = [y if t.get(key + "_lo") is None else t[key + "_lo"] for y, t in zip(ys, rows)]
    hi = [y if t.get(key + "_hi") is None else t[key + "_hi"] for y, t in zip(ys, rows)]
    return ys, np.array([np.subtract(ys, lo), np.subtract(hi, ys)])


def plot_sweep(table: list[dict[str, Any]], x_key: str, path: Path, x_label: str, title: str = "",
               log_x: bool = False) -> Path:
    """Polarization, steady and peak elongation, success (and entropy when present) against ``x_key``.

    Rows whose ``x_key`` is None (a reference such as the PS policy beside Vicsek's w sweep) are
    drawn as a horizontal line with their interval as a band. Error bars: the 95% interval. One
    legend for all panels, below them (off the data).
    """
    import matplotlib.pyplot as plt

    panels = list(PANELS)
    if any(t.get("entropy") is not None for t in table):
        panels.append(("entropy", "average entropy"))
    swept = [t for t in table if t.get(x_key) is not None]
    refs = [t for t in table if t.get(x_key) is None]
    numeric = all(isinstance(t[x_key], (int, float)) and not isinstance(t[x_key], bool) for t in swept)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.7), layout="constrained")
    for ax, (key, lab) in zip(np.atleast_1d(axes), panels):
        xs = [t[x_key] for t in swept]
        pos = xs if numeric else list(range(len(xs)))
        ys, err = _yerr(swept, key)
        ax.errorbar(pos, ys, yerr=err, marker="o", capsize=3, lw=1, label="median, 95% interval")
        if not numeric:
            ax.set_xticks(pos, [str(x) for x in xs], rotation=30, fontsize=7)
        for t in refs:
            y = t.get(key)
            if y is None:
                continue
            name = str(t.get("model") or t.get("case") or "reference")
            line = ax.axhline(y, ls="--", lw=1, color="crimson", label=name)
            if t.get(key + "_lo") is not None:
                ax.axhspan(t[key + "_lo"], t[key + "_hi"], color=line.get_color(), alpha=0.12)
        ax.set_xlabel(x_label, fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        if log_x and numeric:
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
    # one legend for all panels, below them, off the data
    handles, names = [], []
    for ax in np.atleast_1d(axes):
        for h, n in zip(*ax.get_legend_handles_labels()):
            if n not in names:
                handles.append(h)
                names.append(n)
    if refs:
        from matplotlib.patches import Patch

        handles.append(Patch(color="crimson", alpha=0.12, label="reference's 95% interval"))
        names.append("reference's 95% interval")
    fig.legend(handles, names, loc="outside lower center", ncols=min(4, len(names)), fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_learning_curves(curves: dict[str, Any], path: Path, x_label: str = "episode") -> Path:
    """Mean reward per agent-step over training, one line per learner.

    A learner's value is one curve ``(x, y)`` or a list of them (independent runs on the same x):
    then the median over runs with the band from the lowest to the highest run.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), layout="constrained")
    for name, cur in curves.items():
        runs = cur if isinstance(cur, list) else [cur]
        n = min(len(r[0]) for r in runs)
        if n == 0:
            continue
        x = np.asarray(runs[0][0][:n], dtype=float)
        ys = np.array([np.asarray(r[1][:n], dtype=float) for r in runs])
        if len(runs) == 1:
            ax.plot(x, ys[0], marker=".", label=name)
        else:
            (line,) = ax.plot(x, np.median(ys, axis=0), marker=".", label=f"{name}: median of {len(runs)} runs")
            ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel(x_label)
    ax.set_ylabel("mean reward per agent-step")
    ax.set_title("learning curves" + (" (band: min-max over runs)" if any(isinstance(c, list) and len(c) > 1
                                                                           for c in curves.values()) else ""),
                 fontsize=9)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside right center", fontsize=8, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
