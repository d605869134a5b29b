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

import dataclasses
import hashlib
import json
import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from evaluation.validate.common import INCONCLUSIVE, PASS
from evaluation.validate.verdicts import MIN_SEEDS
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir
from pssim.policy import Policy, utc_now
from pssim.runner import run_jobs

from .curves import (CHECK_FIGURE, FIGURES, bound_of, check_level, crossing, crossing_interval, curve,
                     numeric_levels, resample_index, run_figures, statistic, summarize_level, worst)
from .runfiles import RUN_FORMAT, RUNS_DIR, finite_or_none, load_run, resume_dir
from .suite import CHECKS, Perturbation, StressError, Suite, Threshold, load_suite, resolve_levels, suite_names

FORMAT = "pssim-stress"
VERSION = 1
FILES = ("stress.json", "stress.md", "stress_*.png", "runs")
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


@dataclasses.dataclass(frozen=True)
class StressSettings:
    """Everything a stress suite takes besides the policy, the robot and the suite.

    Attributes:
        seeds: a count (seeds 0..S-1) or a list; None: the suite's.
        n, steps: robots and control steps (None: the suite's; steps 0 or None: the
            validation's run length for the robot).
        out_dir: where to write (empty or absent unless ``force``); None writes nothing.
        workers, scheduler: :func:`pssim.runner.run_jobs`'s.
        progress: a progress bar on stderr.
        force: write into a non-empty pssim output folder.
        physics, robot_overrides: :class:`robots.physics.PhysicsConfig` and URDF overrides.
        sigma_deg: sensory noise on the perceived angles, degrees.
        resume: keep the runs already in ``out_dir/runs`` (made with the same settings) and run
            only the others; the report is then the same as an uninterrupted suite's.
        safety: ``[safety]``, the avoidance layer on the robots (docs/physics.md, section 19);
            None or disabled: off (the suite's published baselines are without it).
        firmware: a folder ``pssim export --format c`` wrote: the C policy and layer drive the
            robots (needs the layer on and a PS policy).
    """

    seeds: int | Sequence[int] | None = None
    n: int | None = None
    steps: int | None = None
    out_dir: str | Path | None = None
    workers: int = 1
    scheduler: str | None = None
    progress: bool = True
    force: bool = False
    physics: Any = None
    robot_overrides: dict | None = None
    sigma_deg: float = 0.0
    resume: bool = False
    safety: Any = None
    firmware: str | Path | None = None


def stress(policy: Any, robot: str | Path = "epuck", suite: str | Path | Suite = "default",
           settings: StressSettings | None = None, **fields: Any) -> dict:
    """Run a stress suite and write its report; returns the report dict (``stress.json``).

    ``policy`` is the frozen policy or any controller of the protocol (docs/controllers.md),
    ``robot`` a shipped robot's name or any differential-drive URDF, ``suite`` a shipped
    suite's name ("default", "quick"), a TOML path or a :class:`Suite`; ``settings`` a
    :class:`StressSettings` and ``fields`` its fields by name (they replace the settings').

    Raises:
        StressError (and RobotError): a bad suite, level, threshold or argument, before any run.
    """
    from robots.spec import load_robot

    t0 = time.perf_counter()
    known = {f.name for f in dataclasses.fields(StressSettings)}
    if set(fields) - known:
        raise StressError(f"stress() got an unknown setting {sorted(set(fields) - known)[0]!r}; "
                          f"known: {', '.join(sorted(known))}")
    s = dataclasses.replace(settings or StressSettings(), **fields)
    st = suite if isinstance(suite, Suite) else load_suite(suite)
    n, seed_list = _checked(s, st, policy)
    overrides = dict(s.robot_overrides or {})
    spec = load_robot(robot, **overrides)
    scenario, notes, diameter, levels = plan(st, spec, n, s.steps)
    thresholds = {c: st.thresholds.get(c) for c in CHECKS if st.thresholds.get(c) is not None}
    out = _out_dir(s)
    physics = s.physics or _physics()
    layer = _layer(s, policy, spec)
    configs, where = unique_configs(levels)
    jobs = stress_jobs(policy, robot, overrides, scenario, physics, configs, seed_list, diameter, s.sigma_deg,
                       layer, out)
    figures, runs_wall, todo = _run(jobs, s, out, f"stress {st.name} {spec.name}", scenario.steps)
    per_config: list[list[dict]] = [[] for _ in configs]
    for job, fig in zip(jobs, figures):
        per_config[job["config"]].append(fig)
    report = analyse(st, per_config, where, thresholds, v=scenario.v, diameter=diameter)
    report.update(_header(policy, robot, spec, diameter, overrides, scenario, notes, physics, seed_list, st, configs,
                          s, layer))
    report["cost"] = _cost(per_config, len(jobs), len(configs), len(jobs) - len(todo), runs_wall, n, scenario.steps)
    report["summary"] = summary_text(report)
    report["wall_s"] = time.perf_counter() - t0
    if out is not None:
        from .writing import write_report

        write_report(report, out)
        report["wall_s"] = time.perf_counter() - t0
        atomic_write_text(out / "stress.json", json.dumps(report, indent=1, default=json_default) + "\n")
    return report


def _physics():
    from robots.physics import PhysicsConfig

    return PhysicsConfig()


def _checked(s: StressSettings, st: Suite, policy) -> tuple[int, list[int]]:
    """The robots and the seed list, checked against the policy (StressError)."""
    n = st.n if s.n is None else s.n
    if not (isinstance(n, int) and n >= 2):
        raise StressError(f"n must be an integer >= 2, got {n!r}")
    k = int(getattr(policy, "k", 0) or 0)
    if k >= n:
        what = "policy" if isinstance(policy, Policy) else "controller"
        raise StressError(f"the {what} looks at k = {k} neighbours: n must be larger than {k}")
    from evaluation.validate import ValidationError
    from evaluation.validate.plan import seed_list as checked_seeds

    try:
        seed_list = checked_seeds(st.seeds if s.seeds is None else s.seeds)
    except ValidationError as exc:
        raise StressError(str(exc)) from None
    if not (isinstance(s.workers, int) and s.workers >= 1):
        raise StressError(f"workers must be a positive integer, got {s.workers!r}")
    if s.resume and s.out_dir is None:
        raise StressError("--resume needs --out: the folder of the interrupted suite")
    if s.resume and s.force:
        raise StressError("--resume keeps the finished runs and --force clears them: choose one")
    return n, seed_list


def _out_dir(s: StressSettings) -> Path | None:
    if s.out_dir is None:
        return None
    if s.resume:
        return resume_dir(s.out_dir)
    return prepare_output_dir(s.out_dir, s.force, StressError, command="stress", owned=FILES)


def _layer(s: StressSettings, policy, spec) -> dict:
    """The jobs' avoidance layer: ``{"safety": geometry dict}`` (and ``"firmware"``: the compiled
    library) when it is on, else empty (the jobs, and their run keys, as without it)."""
    if s.safety is None or not s.safety.enabled:
        if s.firmware is not None:
            raise StressError("--firmware runs the policy with the avoidance layer in C: it needs --safety on")
        return {}
    from robots.safety import robot_geometry

    geo = robot_geometry(s.safety, spec)
    out = {"safety": geo.to_dict()}
    if s.firmware is not None:
        from robots.firmware import compile_firmware

        if not isinstance(policy, Policy):
            raise StressError("--firmware runs an exported PS policy: it does not take --controller")
        out["firmware"] = str(compile_firmware(s.firmware, geo).path)
    return out


def unique_configs(levels: list[list[dict]]) -> tuple[list[dict], list[list[int]]]:
    """The unique configurations (the nominal one first; a level equal to the field's default is
    it) and, per perturbation and level, the index of its configuration."""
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
    return configs, where


def stress_jobs(policy, robot, overrides: dict, scenario, physics, configs: list[dict], seed_list: list[int],
                diameter: float, sigma_deg: float, layer: dict, out: Path | None) -> list[dict]:
    """One :func:`figures_job` per configuration and seed, keyed (:func:`run_key`) and, with an
    output folder, saved under ``runs/``."""
    from evaluation.validate import controller_fields

    sc_dict, ph_dict = scenario.to_dict(), physics.to_dict()
    rob = {"path": str(robot), "overrides": overrides}
    decider = controller_fields(policy)
    jobs = [{"kind": "pybullet", "seed": s, "scenario": sc_dict, **decider, "robot": rob,
             "physics": ph_dict, "steps": scenario.steps, "sigma_deg": sigma_deg,
             "perception": over.get("perception", {}), "arena": over.get("arena", {}),
             "actuation": over.get("actuation", {}), "faults": over.get("faults", {}), "config": c,
             "figures": {"dt": scenario.dt, "steps": scenario.steps, "diameter": diameter}, **layer}
            for c, over in enumerate(configs) for s in seed_list]
    for job in jobs:
        job["key"] = run_key(job)
        if out is not None:
            job["save"] = str(out / RUNS_DIR / f"c{job['config']:03d}_s{job['seed']}.json")
    return jobs


def _run(jobs: list[dict], s: StressSettings, out: Path | None, desc: str, steps: int):
    """Every job without a finished run file (all of them unless resuming): (figures per job,
    the runs' wall time, the indices that ran)."""
    figures: list[dict | None] = [None] * len(jobs)
    if s.resume:
        figures = [load_run(Path(job["save"]), job["key"], job["seed"], job["config"]) for job in jobs]
    todo = [i for i, f in enumerate(figures) if f is None]
    if out is not None:
        (out / RUNS_DIR).mkdir(exist_ok=True)
    t_runs = time.perf_counter()
    results = run_jobs(figures_job, [jobs[i] for i in todo], workers=s.workers, scheduler=s.scheduler, desc=desc,
                       unit="step", progress=s.progress, total=len(todo) * steps, report=True)
    for i, res in zip(todo, results):
        figures[i] = res
    return figures, time.perf_counter() - t_runs, todo


def _header(policy, robot, spec, diameter, overrides, scenario, notes, physics, seed_list, st, configs, s,
            layer) -> dict:
    from evaluation.validate.judge import decider_block
    from robots.spec import resolve_robot

    block, _ = decider_block(policy, {"pybullet": [], "kinematic": []})
    block.pop("theta_th_deg", None)
    geo_line = "avoidance layer: off"
    if layer:
        from pssim.safety import SafetyGeometry

        geo_line = SafetyGeometry.from_dict(layer["safety"]).line()
    return {"format": FORMAT, "version": VERSION, "created": utc_now(),
            "robot": {"name": spec.name, "urdf": str(resolve_robot(robot)), "diameter_m": diameter,
                      "overrides": overrides},
            "scenario": scenario.to_dict(), "scenario_notes": notes, "physics": physics.to_dict(), "seeds": seed_list,
            "steps": scenario.steps, "policy": block, "safety": {"line": geo_line, "firmware": layer.get("firmware")},
            "suite": st.to_dict(), "configs": configs, "workers": s.workers, "scheduler": s.scheduler}


def _cost(per_config, runs: int, configs: int, resumed: int, runs_wall: float, n: int, steps: int) -> dict:
    run_s = [r["wall_s"] for rs in per_config for r in rs if r.get("wall_s")]
    return {"runs": runs, "configs": configs, "runs_resumed": resumed, "runs_wall_s": runs_wall,
            "run_wall_s_mean": float(np.mean(run_s)) if run_s else None,
            "robot_step_s": float(np.mean(run_s)) / (n * steps) if run_s else None}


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
    fig = finite_or_none(run_figures(run_job(job, progress), f["dt"], f["steps"], f["diameter"]))
    if job.get("save"):
        text = json.dumps({"format": RUN_FORMAT, "key": job["key"], "config": job["config"], "seed": job["seed"],
                           "figures": fig}, default=json_default)
        atomic_write_text(Path(job["save"]), text + "\n")
    return fig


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


__all__ = ["stress", "StressSettings", "analyse", "run_key", "figures_job", "summary_text", "estimate_wall_s", "plan", "load_suite", "suite_names",
           "StressError", "Suite", "Perturbation", "Threshold", "FILES"]
