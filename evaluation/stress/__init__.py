"""The stress suite: a shared policy on robots under perturbations, with pass/fail curves.

Python use::

    from evaluation.stress import stress
    report = stress(policy, "epuck", suite="quick", out_dir="stress", workers=2)
    report["summary"], report["perturbations"][0]["curve"]

A suite (:mod:`evaluation.stress.suite`; TOML, shipped ones in :mod:`evaluation.stress.suites`)
lists perturbations, each one config field of ``[perception]``, ``[actuation]``, ``[faults]``
or ``[arena]`` with levels from mild to severe. Every level runs in PyBullet on the seeds of
the nominal run (common random numbers: docs/model.md section 16, docs/physics.md section 17),
all runs in parallel through :func:`pssim.runner.run_jobs` (local processes or a dask
scheduler), each run by :func:`evaluation.validate.run_job`, the validation's own job. The
scenario is the validation's (:func:`evaluation.validate.decidable_scenario`: sized by the
robot, long enough for the twin to arrive). Checks, curves and the crossing rule:
:mod:`evaluation.stress.curves`. Files (:data:`FILES`): ``stress.json``, ``stress.md`` (a
one-page summary generated from the data, then a table per perturbation) and one
``stress_<name>.png`` per perturbation. Each run's figures are also kept, as it finishes, in
``runs/c<config>_s<seed>.json`` with a key of everything that run depends on: ``resume=True``
(``--resume``) reruns only the runs that have no file, so an interrupted suite loses at most the
runs in flight, and refuses a folder whose runs were made with other settings.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from evaluation.validate.common import INCONCLUSIVE, PASS
from evaluation.validate.verdicts import MIN_SEEDS
from pssim.fileio import MAX_INPUT_BYTES, atomic_write_text, json_default, load_json_file, prepare_output_dir
from pssim.policy import Policy, utc_now
from pssim.runner import run_jobs

from .curves import (CHECK_FIGURE, FIGURES, bound_of, check_level, crossing, crossing_interval, curve,
                     numeric_levels, resample_index, run_figures, statistic, summarize_level, worst)
from .suite import CHECKS, Perturbation, StressError, Suite, Threshold, load_suite, resolve_levels, suite_names

FORMAT = "pssim-stress"
VERSION = 1
FILES = ("stress.json", "stress.md", "stress_*.png", "runs")
#: the folder (in --out) holding each finished run's figures
RUNS_DIR = "runs"
RUN_FORMAT = "pssim-stress-run"
#: the seconds of robot time one control step of one robot costs, for estimates when nothing was
#: measured yet (20 e-pucks, 240 Hz, 24 sub-steps: measured 1.4 ms on the loaded 2-core machine)
DEFAULT_ROBOT_STEP_S = 1.4e-3


def _target(spec, n: int, seconds: float):
    """The target (a, a), a = max(v x seconds, sqrt 2 (R0 + arrival radius)), rounded up to 5 cm."""
    from robots.world import robot_scenario

    base = robot_scenario(spec, n, steps=1)
    a = math.ceil(round(max(base.v * seconds, math.sqrt(2) * (base.R0 + base.arrival_radius)) / 0.05, 6)) * 0.05
    return (round(a, 6), round(a, 6))


def plan(suite: Suite, spec, n: int, steps: int | None):
    """The scenario, the body diameter and every level's overrides (checked: StressError)."""
    from evaluation.validate import ValidationError, decidable_scenario

    target = _target(spec, n, suite.target_seconds) if suite.target_seconds > 0 else None
    try:
        scenario, notes = decidable_scenario(spec, n, steps=steps or suite.steps or None, target=target)
    except ValidationError as exc:
        raise StressError(str(exc)) from None
    diameter = 2 * spec.footprint_radius
    return scenario, notes, diameter, resolve_levels(suite, scenario, diameter)


def estimate_wall_s(configs: int, seeds: int, n: int, steps: int, workers: int,
                    robot_step_s: float = DEFAULT_ROBOT_STEP_S) -> float:
    """Wall time of ``configs x seeds`` runs of n robots for ``steps`` on ``workers`` cores."""
    runs = configs * seeds
    return math.ceil(runs / workers) * n * steps * robot_step_s


def stress(policy: Policy, robot: str | Path = "epuck", suite: str | Path | Suite = "default", *,
           seeds: int | Sequence[int] | None = None, n: int | None = None, steps: int | None = None,
           out_dir: str | Path | None = None, workers: int = 1, scheduler: str | None = None,
           progress: bool = True, force: bool = False, physics=None, robot_overrides: dict | None = None,
           sigma_deg: float = 0.0, resume: bool = False) -> dict:
    """Run a stress suite and write its report; returns the report dict (``stress.json``).

    Args:
        policy: the frozen policy.
        robot: a shipped robot's name or any differential-drive URDF.
        suite: a shipped suite's name ("default", "quick"), a TOML path or a :class:`Suite`.
        seeds: a count (seeds 0..S-1) or a list; default the suite's.
        n, steps: robots and control steps (default the suite's; steps 0 or None: the
            validation's run length for the robot).
        out_dir: where to write (empty or absent unless ``force``); None writes nothing.
        workers, scheduler: :func:`pssim.runner.run_jobs`'s.
        physics, robot_overrides: :class:`robots.physics.PhysicsConfig` and URDF overrides.
        resume: keep the runs already in ``out_dir/runs`` (made with the same settings) and run
            only the others; the report is then the same as an uninterrupted suite's.

    Raises:
        StressError (and RobotError): a bad suite, level, threshold or argument, before any run.
    """
    from robots.physics import PhysicsConfig
    from robots.spec import load_robot, resolve_robot

    t0 = time.perf_counter()
    st = suite if isinstance(suite, Suite) else load_suite(suite)
    n = st.n if n is None else n
    if not (isinstance(n, int) and n >= 2):
        raise StressError(f"n must be an integer >= 2, got {n!r}")
    if policy.k >= n:
        raise StressError(f"the policy looks at k = {policy.k} neighbours: n must be larger than {policy.k}")
    seeds = st.seeds if seeds is None else seeds
    seed_list = list(range(int(seeds))) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 for s in seed_list) or len(set(seed_list)) != len(seed_list):
        raise StressError("seeds must be a positive count or a list of distinct non-negative seeds")
    if not (isinstance(workers, int) and workers >= 1):
        raise StressError(f"workers must be a positive integer, got {workers!r}")
    overrides = dict(robot_overrides or {})
    spec = load_robot(robot, **overrides)
    scenario, notes, diameter, levels = plan(st, spec, n, steps)
    thresholds = {c: st.thresholds.get(c) for c in CHECKS if st.thresholds.get(c) is not None}
    out = None
    if resume and out_dir is None:
        raise StressError("--resume needs --out: the folder of the interrupted suite")
    if resume and force:
        raise StressError("--resume keeps the finished runs and --force clears them: choose one")
    if out_dir is not None:
        out = _resume_dir(out_dir) if resume else prepare_output_dir(out_dir, force, StressError, command="stress",
                                                                     owned=FILES)
    physics = physics or PhysicsConfig()

    # unique configurations: the nominal one first; a level equal to the field's default is it
    keys: dict[str, int] = {"{}": 0}
    configs: list[dict] = [{}]
    where: list[list[int]] = []
    for row in levels:
        where.append([])
        for over in row:
            key = json.dumps(over, sort_keys=True)
            if key not in keys:
                keys[key] = len(configs)
                configs.append(over)
            where[-1].append(keys[key])
    sc_dict, pol_dict, ph_dict = scenario.to_dict(), policy.to_dict(), physics.to_dict()
    rob = {"path": str(robot), "overrides": overrides}
    jobs = [{"kind": "pybullet", "seed": s, "scenario": sc_dict, "policy": pol_dict, "robot": rob,
             "physics": ph_dict, "steps": scenario.steps, "sigma_deg": sigma_deg,
             "perception": over.get("perception", {}), "arena": over.get("arena", {}),
             "actuation": over.get("actuation", {}), "faults": over.get("faults", {}), "config": c,
             "figures": {"dt": scenario.dt, "steps": scenario.steps, "diameter": diameter}}
            for c, over in enumerate(configs) for s in seed_list]
    figures: list[dict | None] = [None] * len(jobs)
    for job in jobs:
        job["key"] = run_key(job)
        if out is not None:
            job["save"] = str(out / RUNS_DIR / f"c{job['config']:03d}_s{job['seed']}.json")
    if resume:
        figures = [_load_run(Path(job["save"]), job["key"], job["seed"], job["config"]) for job in jobs]
    todo = [i for i, f in enumerate(figures) if f is None]
    if out is not None:
        (out / RUNS_DIR).mkdir(exist_ok=True)
    t_runs = time.perf_counter()
    results = run_jobs(figures_job, [jobs[i] for i in todo], workers=workers, scheduler=scheduler,
                       desc=f"stress {st.name} {spec.name}", unit="step", progress=progress,
                       total=len(todo) * scenario.steps, report=True)
    runs_wall = time.perf_counter() - t_runs
    for i, res in zip(todo, results):
        figures[i] = res
    per_config: list[list[dict]] = [[] for _ in configs]
    for job, fig in zip(jobs, figures):
        per_config[job["config"]].append(fig)
    report = analyse(st, per_config, where, thresholds, v=scenario.v, diameter=diameter)
    run_s = [r["wall_s"] for runs in per_config for r in runs if r.get("wall_s")]
    robot_step_s = float(np.mean(run_s)) / (n * scenario.steps) if run_s else None
    report.update({
        "format": FORMAT, "version": VERSION, "created": utc_now(),
        "robot": {"name": spec.name, "urdf": str(resolve_robot(robot)), "diameter_m": diameter,
                  "overrides": overrides},
        "scenario": sc_dict, "scenario_notes": notes, "physics": ph_dict, "seeds": seed_list, "steps": scenario.steps,
        "policy": {"k": policy.k, "m": policy.m, "dtheta_deg": policy.dtheta_deg, "provenance": policy.provenance},
        "suite": st.to_dict(), "configs": configs, "workers": workers, "scheduler": scheduler,
        "cost": {"runs": len(jobs), "configs": len(configs), "runs_resumed": len(jobs) - len(todo),
                 "runs_wall_s": runs_wall,
                 "run_wall_s_mean": float(np.mean(run_s)) if run_s else None, "robot_step_s": robot_step_s},
    })
    report["summary"] = summary_text(report)
    report["wall_s"] = time.perf_counter() - t0
    if out is not None:
        from .writing import write_report

        write_report(report, out)
        report["wall_s"] = time.perf_counter() - t0
        atomic_write_text(out / "stress.json", json.dumps(report, indent=1, default=json_default) + "\n")
    return report


def run_key(job: dict) -> str:
    """A hash of everything a run depends on (the job's settings, not where it is saved, and
    the PyBullet world's :data:`robots.physics.PHYSICS_VERSION` and the perception models'
    :data:`pssim.perception.PERCEPTION_DRAWS_VERSION`)."""
    import pssim.perception
    from robots.physics import PHYSICS_VERSION

    body = {k: v for k, v in job.items() if k not in ("key", "save")}
    body["physics_version"] = PHYSICS_VERSION
    body["perception_draws_version"] = pssim.perception.PERCEPTION_DRAWS_VERSION
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=json_default).encode()).hexdigest()[:24]


def figures_job(job: dict, progress=None) -> dict:
    """One stress run in a worker: the validation's rollout (:func:`evaluation.validate.run_job`),
    reduced to its figures (:func:`run_figures`), written to ``job["save"]`` when given."""
    from evaluation.validate import run_job

    f = job["figures"]
    fig = _finite_or_none(run_figures(run_job(job, progress), f["dt"], f["steps"], f["diameter"]))
    if job.get("save"):
        text = json.dumps({"format": RUN_FORMAT, "key": job["key"], "config": job["config"], "seed": job["seed"],
                           "figures": fig}, default=json_default)
        atomic_write_text(Path(job["save"]), text + "\n")
    return fig


def _finite_or_none(fig: dict) -> dict:
    """A run's figures with every non-finite number as None (not measured, as the statistics
    read NaN anyway), so the run file is strict JSON and a resumed run reads like a fresh one."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, list):
            return [x for x in (clean(x) for x in v) if x is not None]
        return v
    return {k: clean(v) for k, v in fig.items()}


def _resume_dir(out_dir: str | Path) -> Path:
    from pssim.fileio import is_pssim_output

    out = Path(out_dir)
    if not out.is_dir():
        raise StressError(f"--resume: {out} is not a folder; start the suite without --resume")
    if not is_pssim_output(out) or not (out / RUNS_DIR).is_dir():
        raise StressError(f"--resume: {out} holds no stress runs to resume (no {RUNS_DIR}/ written by pssim stress)")
    return out


def _load_run(path: Path, key: str, seed: int | None = None, config: int | None = None) -> dict | None:
    """A finished run's figures, None when it has no file; StressError when the file is another
    run's (other settings), unreadable, or holds a figure that is not a number in its range
    (:func:`check_run_figures`): a resumed report is built from these figures as they are."""
    if not path.exists() and not path.is_symlink():
        return None
    redo = "delete it to run that run again"
    try:
        data = load_json_file(path, limit=MAX_INPUT_BYTES, what="stress run file", error=StressError)
    except StressError as exc:
        why = str(exc).replace(f"{path}: ", "", 1).replace(f" {path}", "")
        raise StressError(f"--resume: {path} is not a stress run file ({why}); {redo}") from None
    if not (isinstance(data, dict) and data.get("format") == RUN_FORMAT and isinstance(data.get("figures"), dict)):
        raise StressError(f"--resume: {path} is not a stress run file; {redo}")
    if data.get("key") != key:
        raise StressError(f"--resume: {path.parent.parent} holds runs made with other settings (policy, robot, suite, "
                          "seeds, robots or steps differ); give the same arguments or a new --out")
    for name, want in (("seed", seed), ("config", config)):
        if want is not None and (data.get(name) != want or isinstance(data.get(name), bool)
                                 or (name == "seed" and data["figures"].get("seed") != want)):
            raise StressError(f"--resume: {path} says {name} {data.get(name)!r}, its name says {want}; {redo}")
    bad = check_run_figures(data["figures"])
    if bad:
        raise StressError(f"--resume: {path}: {bad}; {redo}")
    return data["figures"]


#: the range of each per-run figure (:func:`evaluation.stress.curves.run_figures`): (low, high,
#: integer); None is allowed for each (not measured), except where listed in _REQUIRED
_FIGURE_RANGES = {
    "healthy_arrived_fraction": (0, 1, False), "healthy_success": (0, 1, False), "success": (0, 1, False),
    "arrived_fraction": (0, 1, False), "first_arrival_time_s": (0, math.inf, False),
    "healthy_mean_arrival_s": (0, math.inf, False), "polarization_aligned": (0, 1, False),
    "polarization_steady_mean": (0, 1, False), "elongation_steady": (0, math.inf, False),
    "elongation_peak": (0, math.inf, False), "nav_contacts_per_robot_minute": (0, math.inf, False),
    "nav_impact_speed_p95_m_s": (0, math.inf, False), "nav_min_distance_diameters": (0, math.inf, False),
    "min_centre_distance_min_m": (0, math.inf, False), "nav_stuck_time_share": (0, 1, False),
    "stuck_robots": (0, math.inf, True), "tipped_robots": (0, math.inf, True), "wall_s": (0, math.inf, False),
    "healthy_robots": (0, math.inf, True), "seed": (0, math.inf, True),
}
_REQUIRED = ("seed", "first_arrival_time_s", "success")


def check_run_figures(fig: dict) -> str | None:
    """What is wrong with one run's figures (one phrase), or None: every figure the report
    reads is there and None or a finite number in its range (booleans are not numbers), the
    impact speeds a list of such numbers."""
    def bad_number(v, lo, hi, integer) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return "not a number"
        if not math.isfinite(v):
            return "not finite"
        if not lo <= v <= hi:
            return f"outside [{lo:g}, {hi:g}]"
        if integer and v != int(v):
            return "not a whole number"
        return None

    for name, (lo, hi, integer) in _FIGURE_RANGES.items():
        if name not in fig:
            if name in _REQUIRED:
                return f"figure {name!r} is missing"
            continue
        v = fig[name]
        if v is None:
            if name in _REQUIRED:
                return f"figure {name!r} is null"
            continue
        why = bad_number(v, lo, hi, integer)
        if why:
            return f"figure {name!r} = {json.dumps(v, default=str)[:40]} is {why}"
    speeds = fig.get("nav_impact_speeds_m_s", [])
    if speeds is not None:
        if not isinstance(speeds, list):
            return "figure 'nav_impact_speeds_m_s' is not a list"
        for v in speeds:
            why = bad_number(v, 0, math.inf, False)
            if why:
                return f"figure 'nav_impact_speeds_m_s' holds {json.dumps(v, default=str)[:40]}, {why}"
    if "first_arrival_censored" in fig and not isinstance(fig["first_arrival_censored"], bool):
        return "figure 'first_arrival_censored' is not true or false"
    return None


def analyse(st: Suite, per_config: list[list[dict]], where: list[list[int]], thresholds: dict, *,
            v: float, diameter: float) -> dict:
    """Statistics, checks and curves from the per-run figures (``per_config[c]`` in seed order;
    ``where[p][l]`` the configuration of perturbation p at level l; config 0 the nominal)."""
    n_seeds = len(per_config[0])
    idx = resample_index(n_seeds)
    stats = [summarize_level(runs, idx) for runs in per_config]
    resampled: list[dict] = []
    for runs in per_config:
        resampled.append({CHECK_FIGURE[c]: statistic([r.get(CHECK_FIGURE[c]) for r in runs],
                                                      _how(CHECK_FIGURE[c]), idx)[1] for c in thresholds})
    nominal = {}
    bounds = {}
    for c, thr in thresholds.items():
        f = CHECK_FIGURE[c]
        bounds[c] = bound_of(c, thr, stats[0][f]["mean"], v=v)
        s = stats[0][f]
        nominal[c] = check_level(c, s["mean"], s["lo"], s["hi"], s["n"], bounds[c])
    perts = []
    for p, cols in zip(st.perturbations, where):
        x = numeric_levels(p.levels)
        checks = {}
        for c in thresholds:
            if c in p.skip_checks:
                continue
            f = CHECK_FIGURE[c]
            lv = [check_level(c, stats[k][f]["mean"], stats[k][f]["lo"], stats[k][f]["hi"], stats[k][f]["n"],
                              bounds[c]) for k in cols]
            cv = curve([x_["outcome"] for x_ in lv])
            at_most = CHECKS[c][1]
            cross, cross_iv = None, (None, None)
            if bounds[c] is not None and all(stats[k][f]["mean"] is not None for k in cols):
                cross = float(crossing(x, np.array([stats[k][f]["mean"] for k in cols]), bounds[c], at_most)[0])
                r = np.column_stack([resampled[k][f] for k in cols])
                cross_iv = crossing_interval(x, r, bounds[c], at_most)
            checks[c] = {"levels": lv, "curve": cv, "crossing": cross, "crossing_interval": list(cross_iv),
                         "bound": bounds[c], "nominal": nominal[c],
                         "fails_nominally": nominal[c]["outcome"] == "FAIL",
                         "undecided_nominally": nominal[c]["outcome"] == "INCONCLUSIVE"}
        counted = [c for c, d in checks.items() if decides_curve(d)]
        overall = [worst([checks[c]["levels"][i]["outcome"] for c in counted]) for i in range(len(cols))]
        if not any(c not in COUNT_CHECKS for c in counted):  # no check in force: no level PASSes
            overall = [INCONCLUSIVE if o == PASS else o for o in overall]
        cv = curve(overall)
        failing = [] if cv["fails_at"] is None else [c for c in counted
                                                     if checks[c]["levels"][cv["fails_at"]]["outcome"] == "FAIL"]
        perts.append({"name": p.name, "label": p.label, "field": p.path, "levels": list(p.levels),
                      "values": [p.value(lv, diameter) for lv in p.levels],
                      "shown": [p.format(lv, diameter) for lv in p.levels], "configs": cols,
                      "stats": [stats[k] for k in cols], "checks": checks, "outcomes": overall, "curve": cv,
                      "checks_in_force": counted,
                      "failing_checks": failing, "skipped_checks": list(p.skip_checks),
                      "decreasing": len(x) > 1 and x[-1] < x[0]})
    return {"nominal": {"stats": stats[0], "checks": nominal},
            "thresholds": {c: {**thresholds[c].to_dict(), "bound": bounds[c], "label": CHECKS[c][0],
                               "side": "at most" if CHECKS[c][1] else "at least"} for c in thresholds},
            "perturbations": perts, "runs": per_config}


#: checks that are counts without an interval: they can make a level FAIL, never alone PASS
COUNT_CHECKS = ("tipped",)


def decides_curve(check: dict) -> bool:
    """Whether a perturbation's check takes part in its curve: only a check that PASSes without
    perturbation can say where a perturbation breaks the policy (one already beyond its limit,
    or undecided there, would FAIL at whichever level its seed noise dips). A count (the tipped
    robots) undecided nominally only for too few seeds takes part too: it can still FAIL a level."""
    nominal = check["nominal"]
    return nominal["outcome"] == PASS or (nominal.get("check") in COUNT_CHECKS and nominal["outcome"] == INCONCLUSIVE)


def _how(key: str) -> str:
    return next(how for k, _, how in FIGURES if k == key)


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.3g}"


def check_line(c: str, d: dict) -> str:
    """'healthy robots that arrived (share) 0.62 (95% CI 0.5-0.75), limit at least 0.9'."""
    lo, hi = d["interval"]
    return (f"{CHECKS[c][0]} {_fmt(d['point'])} (95% CI {_fmt(lo)} to {_fmt(hi)}), limit {d['side']} "
            f"{_fmt(d['bound'])}")


def _undecided(p: dict, j: int) -> str:
    """The checks whose interval straddles the limit at level j."""
    cs = [c for c, d in p["checks"].items() if decides_curve(d) and d["levels"][j]["outcome"] == "INCONCLUSIVE"]
    return "; ".join(check_line(c, p["checks"][c]["levels"][j]) for c in cs) or "no check decided"


def summary_text(report: dict) -> str:
    """The one-paragraph summary: what each perturbation tolerates and where it fails."""
    sc = report["scenario"]
    head = (f"{sc['N']} {report['robot']['name']} robots, {len(report['seeds'])} seeds of {report['steps']} steps "
            f"({report['steps'] * sc['dt']:g} s), suite {report['suite']['name']}.")
    nominal_fail = [c for c, d in report["nominal"]["checks"].items() if d["outcome"] == "FAIL"]
    nominal_inc = [c for c, d in report["nominal"]["checks"].items()
                   if d["outcome"] == "INCONCLUSIVE" and c not in COUNT_CHECKS]
    parts = [head]
    if nominal_fail:
        parts.append("Without perturbation the policy already fails "
                     + "; ".join(check_line(c, report["nominal"]["checks"][c]) for c in nominal_fail)
                     + " (left out of the curves below).")
    if nominal_inc:
        parts.append("Without perturbation these are undecided: "
                     + "; ".join(check_line(c, report["nominal"]["checks"][c]) for c in nominal_inc)
                     + " (left out of the curves below too).")
    tol, fails, other = [], [], []
    for p in report["perturbations"]:
        cv, shown = p["curve"], p["shown"]
        way = "down to" if p["decreasing"] else "up to"
        in_force = p.get("checks_in_force", [c for c, d in p["checks"].items() if decides_curve(d)])
        if cv["fails_at"] is None and not any(c not in COUNT_CHECKS for c in in_force):
            few = len(report["seeds"]) < MIN_SEEDS
            other.append(f"{p['label']} is INCONCLUSIVE: no check is in force (each is undecided or fails without "
                         "perturbation" + (f"; {len(report['seeds'])} seeds are fewer than the {MIN_SEEDS} an "
                                           "interval needs" if few else "") + ")")
            continue
        if cv["fails_at"] is not None:
            j = cv["fails_at"]
            why = "; ".join(check_line(c, p["checks"][c]["levels"][j]) for c in p["failing_checks"][:2])
            if len(p["failing_checks"]) > 2:
                why += f"; {len(p['failing_checks']) - 2} more checks fail there"

            if cv["tolerated"] is not None:
                txt = f"{p['label']} {way} {shown[cv['tolerated']]}, failing at {shown[j]} ({why})"
                tol.append(txt)
            else:
                fails.append(f"{p['label']} at {shown[j]}" + (" already" if j == 0 else "") + f" ({why})")
            if cv["passes_again"]:
                other.append(f"{p['label']} is not monotone: it passes again at "
                             + ", ".join(shown[i] for i in cv["passes_again"]))
        elif cv["tolerated"] == len(shown) - 1:
            tol.append(f"{p['label']} {way} {shown[-1]} (the most severe level tried)")
        elif cv["tolerated"] is not None:
            j = cv["tolerated"] + 1
            tol.append(f"{p['label']} {way} {shown[cv['tolerated']]} (undecided at {shown[j]}: {_undecided(p, j)})")
        else:
            other.append(f"{p['label']} is undecided from {shown[0]} on ({_undecided(p, 0)})")
    if tol:
        parts.append("The policy tolerates " + "; ".join(tol) + ".")
    if fails:
        parts.append("It fails at " + "; ".join(fails) + ".")
    if other:
        parts.append(" ".join(o[0].upper() + o[1:] + "." for o in other))
    return " ".join(parts)


__all__ = ["stress", "analyse", "run_key", "figures_job", "summary_text", "estimate_wall_s", "plan", "load_suite", "suite_names",
           "StressError", "Suite", "Perturbation", "Threshold", "FILES"]
