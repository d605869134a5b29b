"""The paper's experiments (Sections 3.3-3.5), each a grid of settings x seeds (Mesa ``batch_run`` style).

Every experiment function writes into its ``out`` folder:

    per_seed.csv     one row per (setting, [training run,] evaluation seed): the rollout summary
    table.csv        one row per setting: means (and standard deviations) over runs and seeds
    summary.json     settings, scale, the table, notes and file names (also returned as a dict)
    <name>_sweep.png the table's metrics against the swept setting
    <name>_timeseries.png  polarization and elongation over time, one curve per setting

and returns the summary dict. Experiments that train (granularity, reward weights, DQN) also
keep their training folders (``train/...``) with logs and policies.

Small scale by default. The paper trains 30 runs x 5000 episodes x 10,000 steps at N = 50
and evaluates over full 10,000-step episodes; the defaults here train ``runs=2`` x
``episodes=100`` x ``train_steps=2000`` and evaluate ``seeds=3`` x ``steps=6000``. Every
number is an argument, so the paper's scale is one call away (and hours of CPU).

Metrics per rollout are :meth:`pssim.rollout.RolloutResult.summary`: polarization at t = 100
and its mean over the steady window, the steady-window median elongation (from t = 100 to
80% of the first arrival) and the peak elongation before the first arrival, arrivals and
success (all agents within ``arrival_radius`` at some point).
"""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from pssim.fileio import json_default, prepare_output_dir
from pssim.config import Config, ScenarioConfig, load_preset
from pssim.errors import PssimError
from pssim.interpret import inspect_policy
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy, atomic_write_text, load_policy
from pssim.rollout import RolloutResult, rollout

from .parallel import pmap

log = logging.getLogger(__name__)

METRICS = ["polarization_aligned", "polarization_steady_mean", "polarization_final", "elongation_steady",
           "elongation_peak", "first_arrival", "last_arrival", "arrived_fraction", "success"]
POLICY_METRICS = ["entropy", "certainty", "deterministic_rows"]
EXPERIMENTS = ("granularity", "weights", "noise", "targets", "scale", "vicsek", "dqn")


class ExperimentError(PssimError, ValueError):
    """An experiment option is invalid or its output folder is in the way (one-line message)."""


# -- helpers ------------------------------------------------------------------------------
def prepare_out(out: str | Path, force: bool = False) -> Path:
    """Create ``out``; refuse a non-empty folder unless ``force`` (then files are overwritten)."""
    return prepare_output_dir(out, force, ExperimentError)


def _base_config(cfg: Config | None) -> Config:
    return load_preset("paper") if cfg is None else cfg


def _policy(policy: Policy | str | Path | None) -> Policy:
    if isinstance(policy, Policy):
        return policy
    pol = load_policy(policy)
    pol.provenance.setdefault("source", str(policy) if policy else "shipped default policy")
    return pol


def _seed_list(seeds: int | Sequence[int], first_seed: int) -> list[int]:
    if isinstance(seeds, int):
        if seeds < 1:
            raise ExperimentError(f"seeds must be >= 1, got {seeds}")
        return list(range(first_seed, first_seed + seeds))
    out = [int(s) for s in seeds]
    if not out:
        raise ExperimentError("no evaluation seeds")
    return out


def _check_steps(steps: int) -> int:
    if not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ExperimentError(f"steps must be an integer >= 1, got {steps!r}")
    return int(steps)


def _check_nonempty(name: str, values: Sequence) -> list:
    values = list(values)
    if not values:
        raise ExperimentError(f"{name}: give at least one value")
    return values


def _job(args) -> RolloutResult:
    controller, scen_kw, steps, seed, sigma = args
    world = KinematicWorld(ScenarioConfig(**scen_kw))
    return rollout(world, controller, steps, seed, sigma_deg=sigma)


def _scen_kw(scenario: ScenarioConfig) -> dict[str, Any]:
    return {f: getattr(scenario, f) for f in scenario.__dataclass_fields__}


def run_rollouts(jobs: list[tuple], workers: int = 1, progress: bool = True, desc: str = "rollouts") -> list[RolloutResult]:
    """Run (controller, scenario, steps, seed, sigma_deg) jobs, in parallel processes if workers > 1."""
    packed = [(c, _scen_kw(s), st, seed, sig) for c, s, st, seed, sig in jobs]
    return pmap(_job, packed, workers=workers, desc=desc, unit="rollout", progress=progress)


def _row(setting: dict[str, Any], res: RolloutResult, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    s = res.summary()
    row = dict(setting)
    row.update(extra or {})
    row["seed"] = s["seed"]
    for k in METRICS:
        row[k] = s.get(k)
    return row


def aggregate_rows(rows: list[dict[str, Any]], keys: Sequence[str], metrics: Sequence[str]) -> list[dict[str, Any]]:
    """Group rows by ``keys`` (first-seen order); mean and std of each metric (None values skipped)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    table = []
    for key, grp in groups.items():
        t = dict(zip(keys, key))
        t["n"] = len(grp)
        for m in metrics:
            vals = [float(r[m]) for r in grp if r.get(m) is not None and not (isinstance(r[m], float) and math.isnan(r[m]))]
            t[m] = float(np.mean(vals)) if vals else None
            t[m + "_std"] = float(np.std(vals)) if len(vals) > 1 else (0.0 if vals else None)
        table.append(t)
    return table


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        atomic_write_text(path, "")
        return
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys and not isinstance(r[k], (list, dict)):
                keys.append(k)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})


def _finish(out: Path, name: str, summary: dict[str, Any], rows: list[dict], table: list[dict],
            groups: list[list[RolloutResult]] | None, labels: list[str] | None, x_key: str | None,
            x_label: str = "", figures: bool = True, log_x: bool = False,
            extra_plot: Callable[[Path], None] | None = None) -> dict[str, Any]:
    write_csv(out / "per_seed.csv", rows)
    write_csv(out / "table.csv", table)
    files = {"per_seed": "per_seed.csv", "table": "table.csv", "summary": "summary.json"}
    if figures:
        try:
            from .figures import plot_timeseries
        except ImportError:  # pragma: no cover - matplotlib missing
            log.warning("matplotlib is not installed: no figures")
        else:
            if groups:
                plot_timeseries(groups, out / f"{name}_timeseries.png", labels=labels,
                                title=f"{name}: median and min-max over runs and seeds")
                files["timeseries_png"] = f"{name}_timeseries.png"
            if x_key is not None and table:
                plot_sweep(table, x_key, out / f"{name}_sweep.png", x_label or x_key, title=name, log_x=log_x)
                files["sweep_png"] = f"{name}_sweep.png"
            if extra_plot is not None:
                extra_plot(out)
    summary.update({"experiment": name, "table": table, "files": {**files, **summary.get("files", {})}})
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    return summary


def plot_sweep(table: list[dict], x_key: str, path: Path, x_label: str, title: str = "", log_x: bool = False,
               series_key: str | None = None) -> Path:
    """Polarization, steady and peak elongation (and entropy if present) against a setting."""
    import matplotlib.pyplot as plt

    panels = [("polarization_steady_mean", "polarization (steady mean)"), ("elongation_steady", "elongation, steady median"),
              ("elongation_peak", "elongation, peak")]
    if any(t.get("entropy") is not None for t in table):
        panels.append(("entropy", "average entropy"))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.2))
    series: dict[Any, list[dict]] = {}
    for t in table:
        series.setdefault(t.get(series_key) if series_key else None, []).append(t)
    numeric = all(isinstance(t[x_key], (int, float)) for t in table)
    for ax, (key, lab) in zip(axes, panels):
        for sname, ts in series.items():
            xs = [t[x_key] for t in ts]
            ys = [np.nan if t.get(key) is None else t[key] for t in ts]
            es = [0.0 if t.get(key + "_std") is None else t[key + "_std"] for t in ts]
            pos = xs if numeric else list(range(len(xs)))
            ax.errorbar(pos, ys, yerr=es, marker="o", capsize=3, lw=1, label=None if sname is None else str(sname))
            if not numeric:
                ax.set_xticks(pos, [str(x) for x in xs], rotation=30, fontsize=7)
        ax.set_xlabel(x_label, fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        if log_x and numeric:
            ax.set_xscale("log")
        if series_key:
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _policy_stats(pol: Policy) -> dict[str, Any]:
    info = inspect_policy(pol)
    return {"entropy": info["average_entropy"], "certainty": info["average_certainty"],
            "deterministic_rows": len(info["deterministic_states"]),
            "conflict_2": info["conflicts"]["2"], "conflict_6": info["conflicts"]["6"],
            "state2_turn_deg": info["rules"][2]["turn_deg"], "state6_turn_deg": info["rules"][6]["turn_deg"]}


def _train(cfg: Config, out: Path, *, workers: int, backend: str, force: bool, progress: bool,
           notes: list[str]) -> tuple[dict[str, Any], str]:
    """pssim.training.train with a fallback to the interface backend when the kernel is missing."""
    from pssim.training import train

    try:
        return train(cfg, out, workers=workers, backend=backend, force=force, progress=progress), backend
    except (ImportError, NotImplementedError) as exc:
        if backend != "kernel":
            raise
        msg = f"kernel backend unavailable ({exc}); trained with backend='interface'"
        log.warning(msg)
        if msg not in notes:
            notes.append(msg)
        return train(cfg, out, workers=workers, backend="interface", force=True, progress=progress), "interface"


def _training_config(base: Config, agent: dict, runs: int, episodes: int, train_steps: int, train_n: int | None,
                     seed: int) -> Config:
    scen = {"steps": int(train_steps)}
    if train_n is not None:
        scen["N"] = int(train_n)
    return base.replace(agent=agent, scenario=scen,
                        training={"runs": int(runs), "episodes": int(episodes), "seed": int(seed), "snapshots": [],
                                  "checkpoint_every": max(1, int(episodes) // 10)})


def _eval_scenario(base: Config, N: int | None, **over) -> ScenarioConfig:
    d = {f: getattr(base.scenario, f) for f in base.scenario.__dataclass_fields__}
    if N is not None:
        d["N"] = int(N)
    d.update(over)
    return ScenarioConfig(**d)


def _train_and_evaluate(name: str, settings: list[tuple[dict[str, Any], dict[str, Any], str]], out: Path, *,
                        cfg: Config | None, runs: int, episodes: int, train_steps: int, train_n: int | None,
                        train_seed: int, backend: str, seeds, first_seed: int, steps: int, N: int | None,
                        workers: int, progress: bool, force: bool, figures: bool, x_key: str, x_label: str,
                        scale_extra: dict | None = None) -> dict[str, Any]:
    """Shared body of the training sweeps: settings are (row fields, agent overrides, folder name)."""
    base = _base_config(cfg)
    seed_list = _seed_list(seeds, first_seed)
    steps = _check_steps(steps)
    notes: list[str] = []
    rows: list[dict] = []
    policies: list[dict] = []
    groups, labels = [], []
    used_backend = backend
    for fields_, agent_over, folder in settings:
        tcfg = _training_config(base, agent_over, runs, episodes, train_steps, train_n, train_seed)
        tdir = out / "train" / folder
        summ, used_backend = _train(tcfg, tdir, workers=workers, backend=backend, force=force, progress=progress,
                                    notes=notes)
        escen = _eval_scenario(base, N if N is not None else tcfg.scenario.N)
        group = []
        for pr in summ["per_run"]:
            pol = Policy.load(tdir / pr["policy"])
            if pol.k >= escen.N:
                raise ExperimentError(f"the policy uses k = {pol.k} neighbours, more than N - 1 = {escen.N - 1}")
            pst = _policy_stats(pol)
            policies.append({**fields_, "run": pr["run"], **pst, "policy": str((tdir / pr["policy"]).relative_to(out))})
            res = run_rollouts([(pol, escen, steps, s, 0.0) for s in seed_list], workers, progress,
                               desc=f"evaluate {folder} run {pr['run']}")
            for r in res:
                rows.append(_row(fields_, r, {"run": pr["run"], **pst}))
            group.extend(res)
        groups.append(group)
        labels.append(folder)
    keys = list(settings[0][0].keys())
    table = aggregate_rows(rows, keys, METRICS + POLICY_METRICS)
    for t in table:  # how often the conflict states follow the target (target priority)
        sel = [p for p in policies if all(p[k] == t[k] for k in keys)]
        t["target_priority_fraction"] = float(np.mean([(p["conflict_2"] == "target") + (p["conflict_6"] == "target")
                                                       for p in sel]) / 2) if sel else None
    summary = {"scale": {"runs": runs, "episodes": episodes, "train_steps": train_steps,
                         "train_N": train_n if train_n is not None else base.scenario.N, "backend": used_backend,
                         "eval_seeds": seed_list, "eval_steps": steps,
                         "eval_N": N if N is not None else (train_n if train_n is not None else base.scenario.N),
                         **(scale_extra or {})},
               "base_config": base.to_dict(), "policies": policies, "notes": notes}
    write_csv(out / "policies.csv", policies)
    summary["files"] = {"policies": "policies.csv"}
    return _finish(out, name, summary, rows, table, groups, labels, x_key, x_label, figures)


# -- Table 3: action granularity ------------------------------------------------------------
def granularity_sweep(out: str | Path, m_values: Sequence[int] = (3, 5, 9, 15, 25, 35), theta_max: float = 35.0, *,
                      cfg: Config | None = None, runs: int = 2, episodes: int = 100, train_steps: int = 2000,
                      train_n: int | None = None, train_seed: int = 0, backend: str = "kernel",
                      seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                      N: int | None = None, workers: int = 1, progress: bool = True, force: bool = False,
                      figures: bool = True) -> dict[str, Any]:
    """Train PS at each m with theta_max = (m-1)/2 * dtheta fixed, then evaluate (paper Table 3)."""
    m_values = _check_nonempty("m_values", m_values)
    if not (0 < theta_max <= 180):
        raise ExperimentError(f"theta_max must be in (0, 180] degrees, got {theta_max}")
    settings = []
    for m in m_values:
        if not isinstance(m, (int, np.integer)) or m < 3 or m % 2 == 0:
            raise ExperimentError(f"m must be an odd integer >= 3 (theta_max fixed), got {m!r}")
        dtheta = theta_max / ((m - 1) / 2)
        settings.append(({"m": int(m), "dtheta_deg": dtheta}, {"m": int(m), "dtheta_deg": dtheta}, f"m{int(m):02d}"))
    out = prepare_out(out, force)
    return _train_and_evaluate("granularity", settings, out, cfg=cfg, runs=runs, episodes=episodes,
                               train_steps=train_steps, train_n=train_n, train_seed=train_seed, backend=backend,
                               seeds=seeds, first_seed=first_seed, steps=steps, N=N, workers=workers,
                               progress=progress, force=force, figures=figures, x_key="m", x_label="actions m",
                               scale_extra={"theta_max": theta_max})


# -- Table 4: reward weights ----------------------------------------------------------------
DEFAULT_WEIGHTS = ((1.0, 0.0), (0.9, 0.1), (0.7, 0.3), (0.5, 0.5), (0.3, 0.7), (0.0, 1.0))


def reward_weight_sweep(out: str | Path, pairs: Sequence[tuple[float, float]] = DEFAULT_WEIGHTS, *,
                        cfg: Config | None = None, runs: int = 2, episodes: int = 100, train_steps: int = 2000,
                        train_n: int | None = None, train_seed: int = 0, backend: str = "kernel",
                        seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                        N: int | None = None, workers: int = 1, progress: bool = True, force: bool = False,
                        figures: bool = True) -> dict[str, Any]:
    """Train PS for each (w_d, w_o) and evaluate (paper Table 4 / Fig 17)."""
    pairs = _check_nonempty("pairs", pairs)
    settings = []
    for p in pairs:
        try:
            wd, wo = (float(x) for x in p)
        except (TypeError, ValueError):
            raise ExperimentError(f"reward weights must be (w_d, w_o) pairs, got {p!r}") from None
        if not (math.isfinite(wd) and math.isfinite(wo)):
            raise ExperimentError(f"reward weights must be finite, got {p!r}")
        label = f"wd{wd:g}_wo{wo:g}"
        settings.append(({"w_d": wd, "w_o": wo, "weights": f"{wd:g}/{wo:g}"}, {"w_d": wd, "w_o": wo}, label))
    out = prepare_out(out, force)
    return _train_and_evaluate("weights", settings, out, cfg=cfg, runs=runs, episodes=episodes,
                               train_steps=train_steps, train_n=train_n, train_seed=train_seed, backend=backend,
                               seeds=seeds, first_seed=first_seed, steps=steps, N=N, workers=workers,
                               progress=progress, force=force, figures=figures, x_key="weights",
                               x_label="w_d / w_o")


# -- frozen-policy sweeps -------------------------------------------------------------------
def _evaluate_cases(name: str, cases: list[tuple], seed_list: list[int], steps: int, workers: int,
                    progress: bool) -> tuple[list[dict], list[list[RolloutResult]], list[str]]:
    """Roll out every (row fields, controller, scenario, sigma_deg, label) case on the same seeds.

    Returns the per-seed rows, the results grouped by case, and the case labels.
    """
    rows, groups, labels = [], [], []
    for fields_, ctrl, scen, sigma, label in cases:
        res = run_rollouts([(ctrl, scen, steps, s, sigma) for s in seed_list], workers, progress, desc=f"{name} {label}")
        rows.extend(_row(fields_, r) for r in res)
        groups.append(res)
        labels.append(label)
    return rows, groups, labels


def _frozen_sweep(name: str, out: Path, cases: list[tuple[dict[str, Any], Any, ScenarioConfig, float, str]], *,
                  seeds, first_seed: int, steps: int, workers: int, progress: bool, figures: bool,
                  x_key: str | None, x_label: str, summary: dict[str, Any], log_x: bool = False,
                  extra_metrics: Sequence[str] = ()) -> dict[str, Any]:
    """cases: (row fields, controller or policy, scenario, sigma_deg, label)."""
    seed_list = _seed_list(seeds, first_seed)
    steps = _check_steps(steps)
    rows, groups, labels = _evaluate_cases(name, cases, seed_list, steps, workers, progress)
    keys = list(cases[0][0].keys())
    table = aggregate_rows(rows, keys, METRICS + list(extra_metrics))
    summary.setdefault("scale", {}).update({"eval_seeds": seed_list, "eval_steps": steps})
    return _finish(out, name, summary, rows, table, groups, labels, x_key, x_label, figures, log_x=log_x)


def _check_policy_fits(pol: Policy, N: int) -> None:
    if pol.k >= N:
        raise ExperimentError(f"the policy uses k = {pol.k} neighbours, more than N - 1 = {N - 1}")


def noise_robustness(out: str | Path, sigmas: Sequence[float] = (0, 5, 10, 20, 30), *, policy=None,
                     cfg: Config | None = None, seeds: int | Sequence[int] = 3, first_seed: int = 1000,
                     steps: int = 6000, N: int | None = None, workers: int = 1, progress: bool = True,
                     force: bool = False, figures: bool = True) -> dict[str, Any]:
    """Frozen policy under Gaussian sensory noise sigma (degrees) on both perceived angles (Fig 18)."""
    pol = _policy(policy)
    base = _base_config(cfg)
    scen = _eval_scenario(base, N)
    _check_policy_fits(pol, scen.N)
    sigmas = _check_nonempty("sigmas", sigmas)
    cases = []
    for s in sigmas:
        if not (math.isfinite(s) and s >= 0):
            raise ExperimentError(f"sigma must be >= 0 degrees, got {s!r}")
        cases.append(({"sigma_deg": float(s)}, pol, scen, float(s), f"sigma {s:g} deg"))
    out = prepare_out(out, force)
    summary = {"policy": pol.provenance.get("source"), "policy_stats": _policy_stats(pol),
               "scale": {"N": scen.N}, "notes": []}
    return _frozen_sweep("noise", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                         progress=progress, figures=figures, x_key="sigma_deg", x_label="sensory noise sigma (deg)",
                         summary=summary)


def target_generalization(out: str | Path, *, policy=None, cfg: Config | None = None,
                          moving_velocity: tuple[float, float] = (0.2, -0.2), distance: float = 4243.0,
                          seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                          N: int | None = None, workers: int = 1, progress: bool = True, force: bool = False,
                          figures: bool = True) -> dict[str, Any]:
    """Frozen policy with the training target, rotated targets and a moving target (Figs 20-22).

    Cases: "training", the config's target (the paper's diagonal (3000, 3000)); "x_axis"
    (distance, 0) and "y_axis" (0, distance), rotations at the paper's distance 4243; and
    "moving", the training target moving at a constant ``moving_velocity`` per step. The paper's velocity was lost; the default
    (0.2, -0.2) (speed 0.28 v, across the line of approach) keeps the target reachable and
    turns its bearing continuously.
    """
    pol = _policy(policy)
    base = _base_config(cfg)
    vx, vy = (float(x) for x in moving_velocity)
    if not (math.isfinite(vx) and math.isfinite(vy)):
        raise ExperimentError("moving velocity must be finite")
    if math.hypot(vx, vy) >= base.scenario.v:
        raise ExperimentError(f"the moving target ({math.hypot(vx, vy):g} per step) must be slower than the agents "
                              f"({base.scenario.v:g}), or it is never reached")
    if not distance > 0:
        raise ExperimentError(f"distance must be > 0, got {distance}")
    train_target = tuple(base.scenario.target)
    specs = [("training", train_target, (0.0, 0.0)), ("x_axis", (distance, 0.0), (0.0, 0.0)),
             ("y_axis", (0.0, distance), (0.0, 0.0)), ("moving", train_target, (vx, vy))]
    cases = []
    for label, tgt, vel in specs:
        scen = _eval_scenario(base, N, target=tgt, target_velocity=vel)
        _check_policy_fits(pol, scen.N)
        cases.append(({"case": label, "target_x": tgt[0], "target_y": tgt[1], "vx": vel[0], "vy": vel[1]},
                      pol, scen, 0.0, label))
    out = prepare_out(out, force)
    summary = {"policy": pol.provenance.get("source"), "policy_stats": _policy_stats(pol),
               "scale": {"N": cases[0][2].N}, "notes": []}
    return _frozen_sweep("targets", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                         progress=progress, figures=figures, x_key="case", x_label="target", summary=summary)


def group_size_scaling(out: str | Path, sizes: Sequence[int] = (50, 100, 200), *, policy=None,
                       cfg: Config | None = None, scale_radius: bool = False, seeds: int | Sequence[int] = 3,
                       first_seed: int = 1000, steps: int = 6000, workers: int = 1, progress: bool = True,
                       force: bool = False, figures: bool = True) -> dict[str, Any]:
    """Frozen policy at larger N (Fig 23). ``scale_radius`` grows R0 as sqrt(N/50) (constant density);
    the paper does not say, so the default keeps R0 = 300."""
    pol = _policy(policy)
    base = _base_config(cfg)
    sizes = _check_nonempty("sizes", sizes)
    cases = []
    for n in sizes:
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise ExperimentError(f"group sizes must be integers >= 2, got {n!r}")
        _check_policy_fits(pol, int(n))
        over = {"R0": base.scenario.R0 * math.sqrt(n / 50)} if scale_radius else {}
        scen = _eval_scenario(base, int(n), **over)
        cases.append(({"N": int(n), "R0": scen.R0}, pol, scen, 0.0, f"N = {n}"))
    out = prepare_out(out, force)
    summary = {"policy": pol.provenance.get("source"), "policy_stats": _policy_stats(pol),
               "scale": {"scale_radius": scale_radius}, "notes": []}
    return _frozen_sweep("scale", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                         progress=progress, figures=figures, x_key="N", x_label="group size N", summary=summary)


def vicsek_comparison(out: str | Path, w_values: Sequence[float] = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0), *,
                      policy=None, include_ps: bool = True, noise_width_deg: float = 10.0,
                      theta_max_deg: float | None = None, form: str = "convex", cfg: Config | None = None,
                      seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                      N: int | None = None, sigma_deg: float = 0.0, workers: int = 1, progress: bool = True,
                      force: bool = False, figures: bool = True) -> dict[str, Any]:
    """The weighted Vicsek baseline over target weights w, against the PS policy (Figs 12-13)."""
    from pssim.baselines.vicsek import VicsekController

    base = _base_config(cfg)
    scen = _eval_scenario(base, N)
    w_values = _check_nonempty("w_values", w_values)
    k = base.agent.k
    cases = []
    ps_row = None
    if include_ps:
        pol = _policy(policy)
        _check_policy_fits(pol, scen.N)
        k = pol.k
        ps_row = ({"model": "PS", "w": None}, pol, scen, sigma_deg, "PS")
    for w in w_values:
        ctrl = VicsekController(w=float(w), k=k, noise_width_deg=noise_width_deg, theta_max_deg=theta_max_deg, form=form)
        cases.append(({"model": "vicsek", "w": float(w)}, ctrl, scen, sigma_deg, f"Vicsek w = {w:g}"))
    if k >= scen.N:
        raise ExperimentError(f"k = {k} neighbours needs N > {k}")
    out = prepare_out(out, force)
    all_cases = ([ps_row] if ps_row else []) + cases
    summary = {"policy": all_cases[0][1].provenance.get("source") if include_ps else None,
               "vicsek": {"noise_width_deg": noise_width_deg, "theta_max_deg": theta_max_deg, "form": form, "k": k},
               "scale": {"N": scen.N, "sigma_deg": sigma_deg}, "notes": []}
    res = _frozen_sweep("vicsek", out, all_cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                        progress=progress, figures=figures, x_key=None, x_label="", summary=summary)
    if figures:
        _vicsek_figures(out, res)
    return res


def _vicsek_figures(out: Path, summary: dict[str, Any]) -> None:
    """Sweep plot with the PS value as a horizontal reference; timeseries are re-run-free (from CSV)."""
    import matplotlib.pyplot as plt

    table = summary["table"]
    vt = [t for t in table if t["model"] == "vicsek"]
    ps = [t for t in table if t["model"] == "PS"]
    panels = [("polarization_steady_mean", "polarization (steady mean)"),
              ("elongation_steady", "elongation, steady median"), ("elongation_peak", "elongation, peak")]
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    for ax, (key, lab) in zip(axes, panels):
        ax.errorbar([t["w"] for t in vt], [np.nan if t[key] is None else t[key] for t in vt],
                    yerr=[t[key + "_std"] or 0 for t in vt], marker="o", capsize=3, label="weighted Vicsek")
        if ps and ps[0][key] is not None:
            ax.axhline(ps[0][key], color="crimson", ls="--", label="PS policy")
        ax.set_xlabel("target weight w", fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "vicsek_sweep.png", dpi=110)
    plt.close(fig)
    summary["files"]["sweep_png"] = "vicsek_sweep.png"
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=json_default) + "\n")


# -- DQN ------------------------------------------------------------------------------------
def dqn_comparison(out: str | Path, *, policy=None, cfg: Config | None = None, episodes: int = 20,
                   train_steps: int = 1000, train_n: int | None = None, train_seed: int = 0,
                   dqn_options: dict[str, Any] | None = None, mode: str = "greedy", train_ps: bool = True,
                   backend: str = "kernel", seeds: int | Sequence[int] = 3, first_seed: int = 1000,
                   steps: int = 6000, N: int | None = None, workers: int = 1, progress: bool = True,
                   force: bool = False, figures: bool = True) -> dict[str, Any]:
    """Train the shared DQN and (optionally) PS with the same budget; evaluate both and the given PS policy.

    Reports parameter counts (DQN: 5,775 for 9-64-64-15; PS: 9 * m), learning curves (mean
    reward per agent-step per episode), wall time, the DQN's greedy action per state (its
    conflict-state verdicts, for comparison with PS's target priority) and the rollout metrics.
    """
    from tqdm import tqdm

    from pssim.baselines.dqn import DQNConfig, train_dqn

    base = _base_config(cfg)
    notes: list[str] = []
    tscen = _eval_scenario(base, train_n)
    dcfg = DQNConfig(episodes=int(episodes), steps=int(train_steps), seed=int(train_seed)).replace(**(dqn_options or {}))
    if mode not in ("greedy", "softmax"):
        raise ExperimentError(f"mode must be 'greedy' or 'softmax', got {mode!r}")
    given = _policy(policy) if (policy is not None or _default_policy_exists()) else None
    escen = _eval_scenario(base, N if N is not None else tscen.N)
    if given is not None:
        _check_policy_fits(given, escen.N)
    if base.agent.k >= tscen.N:
        raise ExperimentError(f"k = {base.agent.k} neighbours needs a training group larger than {tscen.N}")
    out = prepare_out(out, force)
    import time

    t0 = time.perf_counter()
    with tqdm(total=dcfg.episodes * dcfg.steps, unit="step", desc="dqn training", disable=not progress,
              dynamic_ncols=True) as bar:
        ctrl, dlog = train_dqn(tscen, base.agent, dcfg, progress=bar.update, log_path=out / "dqn_log.csv")
    dqn_secs = time.perf_counter() - t0
    if mode != "greedy":
        from pssim.baselines.dqn import DQNController

        ctrl = DQNController(ctrl.net, ctrl.k, ctrl.dtheta, ctrl.theta_th_deg, mode=mode, provenance=ctrl.provenance)
    ctrl.save(out / "dqn.json")
    dqn_stats = _policy_stats(ctrl.as_policy())
    cases = [({"model": "DQN"}, ctrl, escen, 0.0, f"DQN ({mode})")]
    ps_log, ps_secs, ps_stats = None, None, None
    if train_ps:
        tcfg = _training_config(base, {}, 1, episodes, train_steps, train_n, train_seed)
        t0 = time.perf_counter()
        summ, used = _train(tcfg, out / "train" / "ps_same_budget", workers=1, backend=backend, force=force,
                            progress=progress, notes=notes)
        ps_secs = time.perf_counter() - t0
        pol_b = Policy.load(out / "train" / "ps_same_budget" / summ["per_run"][0]["policy"])
        pol_b.provenance["source"] = "PS trained with the DQN's budget"
        ps_stats = _policy_stats(pol_b)
        ps_log = out / "train" / "ps_same_budget" / "run_000" / "log.csv"
        cases.append(({"model": "PS (same budget)"}, pol_b, escen, 0.0, "PS, same budget"))
    ps_policy_source = None
    if given is not None:
        ps_policy_source = given.provenance.get("source")
        cases.append(({"model": "PS (given policy)"}, given, escen, 0.0, "PS, given policy"))
    else:
        notes.append("no PS policy given and no shipped default policy: compared with the same-budget PS only")
    summary = {"dqn": {"n_params": ctrl.net.n_params, "sizes": list(ctrl.net.sizes), "config": dcfg.__dict__,
                       "mode": mode, "train_seconds": dqn_secs, "final_log": dlog[-1], "greedy_table": dqn_stats,
                       "greedy_actions": np.argmax(ctrl.q_table(), axis=1).tolist(),
                       "q_table": ctrl.q_table().round(4).tolist()},
               "ps": {"n_params": 9 * base.agent.m, "train_seconds_same_budget": ps_secs,
                      "same_budget_table": ps_stats, "given_policy": ps_policy_source},
               "scale": {"episodes": episodes, "train_steps": train_steps, "train_N": tscen.N, "eval_N": escen.N},
               "notes": notes}

    def curves(o: Path) -> None:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.2))
        ax.plot([r["episode"] for r in dlog], [r["mean_reward"] for r in dlog], marker=".", label="DQN")
        if ps_log is not None and ps_log.exists():
            with open(ps_log, newline="", encoding="utf-8") as fh:
                prow = list(csv.DictReader(fh))
            ax.plot([int(r["episode"]) for r in prow], [float(r["mean_reward"]) for r in prow], marker=".", label="PS")
        ax.set_xlabel("episode")
        ax.set_ylabel("mean reward per agent-step")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(o / "dqn_learning.png", dpi=110)
        plt.close(fig)
        summary["files"]["learning_png"] = "dqn_learning.png"

    summary["files"] = {"dqn_weights": "dqn.json", "dqn_log": "dqn_log.csv"}
    seed_list = _seed_list(seeds, first_seed)
    steps = _check_steps(steps)
    rows, groups, labels = _evaluate_cases("dqn", cases, seed_list, steps, workers, progress)
    table = aggregate_rows(rows, ["model"], METRICS)
    summary["scale"].update({"eval_seeds": seed_list, "eval_steps": steps})
    return _finish(out, "dqn", summary, rows, table, groups, labels, "model", "model", figures,
                   extra_plot=curves if figures else None)


def _default_policy_exists() -> bool:
    from pssim.policy import default_policy_path

    return default_policy_path().exists()


RUNNERS: dict[str, Callable[..., dict[str, Any]]] = {
    "granularity": granularity_sweep, "weights": reward_weight_sweep, "noise": noise_robustness,
    "targets": target_generalization, "scale": group_size_scaling, "vicsek": vicsek_comparison,
    "dqn": dqn_comparison,
}

__all__ = ["granularity_sweep", "reward_weight_sweep", "noise_robustness", "target_generalization",
           "group_size_scaling", "vicsek_comparison", "dqn_comparison", "ExperimentError", "RUNNERS",
           "aggregate_rows", "run_rollouts", "prepare_out", "plot_sweep"]
