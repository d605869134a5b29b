"""Queue or convergence? PS, a target seeker and weighted Vicsek on the same seeds (issue 9, item 3).

The bounding-box elongation rises as any group converges on one point (its width shrinks
faster than its length along the line of approach), so a high peak does not show a queue. This
experiment sets it beside two figures that convergence cannot fake as easily
(docs/model.md sections 11 and 15):

- the steady-window elongation (t = align_step to 80% of the first arrival), before the
  convergence phase;
- the longitudinal order, the mean |cos| between each agent's heading and the direction to its
  nearest neighbour: 1 in a single file, 2/pi (0.637) for an isotropic cloud, 0 in a line
  abreast; over the steady window and over the whole run.

Models, every one on the same evaluation seeds (the same start states):

- ``PS``: the frozen PS policy (the shipped one or ``policy``);
- ``seeker``: :class:`pssim.baselines.seeker.SeekerController`, turns towards the target by
  at most ``seeker_theta_max_deg`` and ignores its neighbours (pure convergence);
- ``vicsek``: :class:`pssim.baselines.vicsek.VicsekController` at each target weight w
  (default 0, 0.1, 0.25, 0.5, 0.75, 1), the settings of the ``vicsek`` experiment.

It also reports polarization (at t = 100, over the steady window, the whole-run mean and after
arrival), arrivals and the circling figures after arrival (turn rate and handedness of the
centroid's path, ring radius). Every figure is the median over seeds with the 2.5-97.5
percentile interval (:func:`.sweep.aggregate_rows`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, finite, nonempty, prepare,
                     resolve_policies, run_extra)
from .settings import RunSettings, settings_from
from .sweep import METRICS, Case, aggregate_rows, batch_run, group_by_label, write_outputs

#: the isotropic-cloud value of the longitudinal order, E|cos| = 2/pi
ISOTROPIC_ORDER = 2.0 / math.pi
#: the queue experiment's default run: more seeds and longer runs than the others (issue 9)
QUEUE_RUN = RunSettings(seeds=10, steps=10000)
#: what the queue table puts first (the rest of METRICS follows)
QUEUE_METRICS = ["elongation_steady", "elongation_peak", "longitudinal_order_steady", "longitudinal_order_mean",
                 "polarization_aligned", "polarization_steady_mean", "polarization_mean",
                 "polarization_after_arrival", "first_arrival", "last_arrival", "arrived_fraction", "success",
                 "circling_turn_rate", "circling_turn_rate_abs", "circling_handedness", "ring_radius"]


def queue_comparison(out: str | Path, w_values: Sequence[float] = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0), *,
                     policy=None, seeker_theta_max_deg: float = 35.0, noise_width_deg: float = 10.0,
                     theta_max_deg: float | None = None, cfg: Config | None = None, run: RunSettings | None = None,
                     **options: Any) -> dict[str, Any]:
    """PS, the target seeker and Vicsek at each w on the same seeds; the queue table.

    Args:
        w_values: Vicsek target weights (convex form, each in [0, 1]).
        policy: PS policy (object or file; None = the shipped default).
        seeker_theta_max_deg: the seeker's largest turn per step, degrees.
        noise_width_deg, theta_max_deg: the Vicsek direction-noise width and optional turn clip.
        run: :class:`.settings.RunSettings` (or its fields as keywords); default :data:`QUEUE_RUN`.
    """
    from pssim.baselines.seeker import SeekerController, SeekerConfigError
    from pssim.baselines.vicsek import VicsekConfigError, VicsekController

    run, _ = settings_from("queue_comparison", options, run, QUEUE_RUN)
    base = base_config(cfg)
    scen = eval_scenario(base, run.N)
    pols = resolve_policies(policy)
    for _, p in pols:
        check_policy_fits(p, scen.N)
    pol = pols[0][1]
    seeds_ = run.seed_list
    k = pol.k
    try:
        seeker = SeekerController(theta_max_deg=finite("seeker_theta_max_deg", seeker_theta_max_deg), k=k,
                                  theta_th_deg=pol.theta_th_deg)
        vicseks = [(float(w), VicsekController(w=finite("w", w), k=k, noise_width_deg=noise_width_deg,
                                               theta_max_deg=theta_max_deg, theta_th_deg=pol.theta_th_deg))
                   for w in nonempty("w_values", w_values)]
    except (SeekerConfigError, VicsekConfigError) as e:
        raise ExperimentError(str(e)) from None
    cases = [Case({"model": "PS", "w": None}, p, scen, 0.0, "PS", extra=run_extra(run_no)) for run_no, p in pols]
    cases += [Case({"model": "seeker", "w": None}, seeker, scen, 0.0,
                  f"target seeker (theta_max {seeker.theta_max_deg:g} deg)")]
    cases += [Case({"model": "vicsek", "w": w}, c, scen, 0.0, f"Vicsek w = {w:g}") for w, c in vicseks]
    out = prepare(out, "queue", run.force)  # every argument is checked before the folder is made
    rows, groups = batch_run(cases, seeds_, run.steps, **run.jobs_options(), desc="queue")
    metrics = QUEUE_METRICS + [m for m in METRICS if m not in QUEUE_METRICS]
    table = aggregate_rows(rows, ["model", "w"], metrics)
    summary: dict[str, Any] = {
        "policy": pol.provenance.get("source") if len(pols) == 1 else f"{len(pols)} policies",
        "policies": len(pols),
        "seeker": seeker.describe(),
        "vicsek": {"noise_width_deg": noise_width_deg, "theta_max_deg": theta_max_deg, "form": "convex", "k": k},
        "scale": {"N": scen.N, "eval_seeds": seeds_, "eval_steps": run.steps},
        "isotropic_longitudinal_order": ISOTROPIC_ORDER,
        "notes": [f"longitudinal order: 1 = single file, {ISOTROPIC_ORDER:.3f} = isotropic cloud (2/pi), "
                  "0 = line abreast (docs/model.md section 15)",
                  "steady window: align_step to 80% of the first arrival (section 11); the peak elongation is "
                  "the maximum from align_step to the first arrival"],
    }
    merged, labels = group_by_label(cases, groups)
    plots = [lambda o: _plot_queue(table, o / "queue_sweep.png"),
             lambda o: _plot_order_timeseries(merged, labels, o / "queue_order_timeseries.png")] if run.figures else []
    return write_outputs(out, "queue", summary, rows, table, groups=merged, labels=labels, x_key=None,
                         figures=run.figures, extra_plots=plots)


def _name(t: dict[str, Any]) -> str:
    return t["model"] if t.get("w") is None else f"{t['model']} w={t['w']:g}"


def _plot_queue(table: list[dict[str, Any]], path: Path) -> dict[str, str]:
    """Elongation (steady, peak) and longitudinal order (steady, mean) per model, median and 95% interval."""
    import matplotlib.pyplot as plt

    panels = [("elongation_steady", "steady elongation"), ("elongation_peak", "peak elongation"),
              ("longitudinal_order_steady", "longitudinal order, steady"),
              ("longitudinal_order_mean", "longitudinal order, whole run")]
    names = [_name(t) for t in table]
    x = np.arange(len(table))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.8), layout="constrained")
    for ax, (key, lab) in zip(axes, panels):
        ys = np.array([np.nan if t.get(key) is None else t[key] for t in table], dtype=float)
        lo = np.array([np.nan if t.get(key + "_lo") is None else t[key + "_lo"] for t in table], dtype=float)
        hi = np.array([np.nan if t.get(key + "_hi") is None else t[key + "_hi"] for t in table], dtype=float)
        ax.errorbar(x, ys, yerr=[np.nan_to_num(ys - lo), np.nan_to_num(hi - ys)], fmt="o", capsize=3, lw=1,
                    label="median, 95% interval over seeds")
        if key.startswith("longitudinal"):
            ax.axhline(ISOTROPIC_ORDER, ls="--", lw=1, color="0.4", label="isotropic cloud (2/pi)")
            ax.set_ylim(0, 1.02)
        ax.set_xticks(x, names, rotation=45, ha="right", fontsize=7)
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3)
    handles, labs = [], []
    for ax in axes:
        for h, n in zip(*ax.get_legend_handles_labels()):
            if n not in labs:
                handles.append(h)
                labs.append(n)
    fig.legend(handles, labs, loc="outside lower center", ncols=2, fontsize=7, frameon=False)
    fig.suptitle("queue or convergence: the same seeds for every model", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"sweep_png": path.name}


def _plot_order_timeseries(groups: list[list], labels: list[str], path: Path) -> dict[str, str]:
    """Longitudinal order over time: the median over seeds per model."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8), layout="constrained")
    for res, lab in zip(groups, labels):
        series = np.array([r.longitudinal_order for r in res])
        ax.plot(res[0].t, np.nanmedian(series, axis=0), lw=0.8, label=lab)
    ax.axhline(ISOTROPIC_ORDER, ls="--", lw=1, color="0.4", label="isotropic cloud (2/pi)")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("step", fontsize=8)
    ax.set_ylabel("longitudinal order (median over seeds)", fontsize=8)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncols=4, fontsize=7, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"order_timeseries_png": path.name}


__all__ = ["queue_comparison", "ISOTROPIC_ORDER", "QUEUE_METRICS", "QUEUE_RUN"]
