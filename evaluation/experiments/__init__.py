"""The paper's experiments (Sections 3.3-3.5): settings x seeds, one row per run (Mesa ``batch_run`` style).

One module per experiment, all on the sweep runner of :mod:`.sweep`:

=============  ==========================================  =====================================
name           function                                    swept
=============  ==========================================  =====================================
granularity    :func:`.granularity.granularity_sweep`      m at fixed theta_max_deg (trains PS)
weights        :func:`.weights.reward_weight_sweep`        (w_d, w_o) (trains PS)
noise          :func:`.noise.noise_robustness`             sensory noise sigma_deg
targets        :func:`.targets.target_generalization`      rotated and moving targets
scale          :func:`.group_size.group_size_scaling`      group size N
vicsek         :func:`.vicsek.vicsek_comparison`           Vicsek target weight w, PS beside
dqn            :func:`.dqn.dqn_comparison`                 DQN vs PS (trains both)
queue          :func:`.queue.queue_comparison`             PS, target seeker, Vicsek over w
=============  ==========================================  =====================================

Every experiment writes into its ``out`` folder (:func:`pssim.fileio.prepare_output_dir`
rules: new or empty, or ``force``):

    per_seed.csv          one row per (setting, [training run,] evaluation seed): the rollout summary
    table.csv             one row per setting: median and 95% interval (``_lo``, ``_hi``) over
                          runs and seeds of each figure, success also as a rate (``success_rate``)
    summary.json          settings, scale, the table, notes and file names (also returned)
    <name>_sweep.png      the table's medians and intervals against the swept setting
    <name>_timeseries.png polarization and elongation over time, one curve per setting
    report.html           the table and figures in one self-contained page (:mod:`evaluation.report`)

Training experiments also keep ``train/<setting>/`` (logs, policies) and ``policies.csv``.
Rollouts (and training runs) go through :func:`pssim.runner.run_jobs`: ``workers`` local
processes or a dask cluster (``scheduler``), with the same results.

How every experiment runs is one :class:`.settings.RunSettings` (``run=``: evaluation seeds,
steps, group size N, workers, scheduler, progress, force, figures), and how the training ones
train one :class:`.settings.TrainSettings` (``train=``: runs, episodes, train_steps, train_n,
train_seed, backend); both are frozen and checked when made, and their fields may also be given
as keywords. Small scale by default: training ``runs=2`` x ``episodes=100`` x
``train_steps=2000``, evaluation ``seeds=3`` x ``steps=6000``. The paper trains 30 runs x 5000
episodes x 10,000 steps at N = 50; every number is a setting. Figures per run are
:meth:`pssim.rollout.RolloutResult.summary`: polarization at t = 100 and over the steady
window, the steady-window median elongation (t = 100 to 80% of the first arrival), the peak
elongation before the first arrival, arrivals and success (every agent arrived).
"""

from __future__ import annotations

from typing import Any, Callable

from .batch import SweepResult, parameter_grid, run_sweep
from .common import ExperimentError
from .controllers import Controller, ControllerError, load_controller
from .dqn import dqn_comparison
from .granularity import granularity_sweep
from .group_size import group_size_scaling
from .noise import noise_robustness
from .plots import plot_sweep
from .queue import queue_comparison
from .settings import RunSettings, TrainSettings
from .sweep import INTERVAL, METRICS, POLICY_METRICS, Case, aggregate_rows, batch_run
from .targets import target_generalization
from .vicsek import vicsek_comparison
from .weights import DEFAULT_WEIGHTS, reward_weight_sweep

RUNNERS: dict[str, Callable[..., dict[str, Any]]] = {
    "granularity": granularity_sweep, "weights": reward_weight_sweep, "noise": noise_robustness,
    "targets": target_generalization, "scale": group_size_scaling, "vicsek": vicsek_comparison,
    "dqn": dqn_comparison, "queue": queue_comparison,
}
EXPERIMENTS = tuple(RUNNERS)

#: the table columns ``format_summary`` shows, with their short headers
SHOWN = {"polarization_aligned": "pol@100", "polarization_steady_mean": "pol steady",
         "elongation_steady": "elo steady", "elongation_peak": "elo peak",
         "longitudinal_order_steady": "order steady", "first_arrival": "1st arrive",
         "success_rate": "success", "entropy": "entropy", "certainty": "certainty",
         "target_priority_fraction": "tgt-prio"}
_FIGURES = set(METRICS) | set(POLICY_METRICS) | set(SHOWN) | {"n"}


def format_summary(summary: dict[str, Any], out: str = "") -> str:
    """The lines ``pssim experiment`` prints: the table (medians, and [95% interval] of the
    steady elongation), notes and files."""
    table = summary["table"]
    keys = list(table[0]) if table else []
    setting = [k for k in keys if k not in _FIGURES and not k.endswith(("_lo", "_hi", "_rate"))]
    show = setting + [k for k in SHOWN if k in keys]

    def cell(t: dict, k: str) -> str:
        v = t.get(k)
        if v is None:
            return "-"
        text = f"{v:.3f}" if isinstance(v, float) else str(v)
        if k == "elongation_steady" and t.get(k + "_lo") is not None:
            text += f" [{t[k + '_lo']:.2f}-{t[k + '_hi']:.2f}]"
        return text

    width = {k: max([10, len(SHOWN.get(k, k))] + [len(cell(t, k)) for t in table]) for k in show}
    lines = [f"experiment {summary['experiment']} -> {out}" if out else f"experiment {summary['experiment']}",
             "  median over runs and seeds [95% interval]",
             "  " + "  ".join(f"{SHOWN.get(k, k):>{width[k]}s}" for k in show)]
    lines += ["  " + "  ".join(f"{cell(t, k):>{width[k]}s}" for k in show) for t in table]
    lines += [f"  note: {n}" for n in summary.get("notes", [])]
    if "dqn" in summary:
        d = summary["dqn"]
        gts = d["greedy_table"] if isinstance(d["greedy_table"], list) else [d["greedy_table"]]
        verdicts = ", ".join(f"2 -> {g['conflict_2']} / 6 -> {g['conflict_6']}" for g in gts)
        lines.append(f"  DQN parameters {d['n_params']} vs PS {summary['ps']['n_params']}; {len(gts)} DQN run(s) "
                     f"trained in {d['train_seconds']:.1f} s; greedy conflict states: {verdicts}")
    lines.append(f"  files: {', '.join(summary['files'].values())}")
    return "\n".join(lines)


__all__ = ["run_sweep", "SweepResult", "parameter_grid", "Controller", "ControllerError", "load_controller",
           "granularity_sweep", "reward_weight_sweep", "noise_robustness", "target_generalization",
           "group_size_scaling", "vicsek_comparison", "dqn_comparison", "queue_comparison", "ExperimentError", "RUNNERS", "EXPERIMENTS",
           "DEFAULT_WEIGHTS", "Case", "batch_run", "aggregate_rows", "plot_sweep", "format_summary", "METRICS",
           "POLICY_METRICS", "INTERVAL", "RunSettings", "TrainSettings"]
