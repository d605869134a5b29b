"""Validation of a shared H-matrix on physics: the same policy, scenario and seeds in the
point-agent twin (:class:`pssim.kinematic.KinematicWorld`) and in PyBullet
(:class:`robots.world.PyBulletWorld`), reported side by side, with verdicts that can say
PASS, FAIL or INCONCLUSIVE.

Python use (stable API)::

    from evaluation.validate import validate
    report = validate(policy, "epuck", n=20, seeds=10, out_dir="val", workers=2)
    report["outcome"], report["verdicts"]

The steps of :func:`validate`, each public for the commands that share them (the stress suite
runs :func:`run_job`; :mod:`evaluation.report` reads :mod:`evaluation.validate.writing`'s tables)::

    plan = plan_validation(policy, "epuck", ValidationSettings(n=20, seeds=10))  # checks, scenario, calibration
    results = run_validation(plan)          # every seed in both worlds: run_job per seed and world
    report = judge(plan, results)           # summaries, aggregates, verdicts, outcome, summary
    write_validation(report, plan.out, series_of(results))  # the files below (plan.out: out_dir)

Files written into ``out_dir`` (which must be empty or absent unless ``force=True``):
``validation.json`` (the report dict below), ``validation.md`` (a plain-language summary,
tables and verdict lines), ``validation.png`` (both worlds' polarization, elongation and
distance to the target over time, arrivals and the steady window marked),
``timeseries.csv`` (the per-step means over seeds) and ``report.html`` (all of it in one
self-contained page, the video embedded when one is given: :mod:`evaluation.report`).

The scenario must be decidable (:func:`decidable_scenario`): the target lies beyond the start
disc plus the arrival radius, and the run is long enough for the twin to arrive. Its defaults
scale with the robot (:func:`robots.world.robot_scenario` for R0, spacing and arrival radius;
the target distance and the run length from the speed).

Verdicts (:func:`verdicts`), each on per-seed figures paired by seed:

- twin vs PyBullet: polarization, elongation, first arrival, success, path until arrival and
  the speed ratio. The statistic (a difference of means, or a ratio of means minus 1) gets a
  seeded bootstrap 95% interval (resampling seeds, pairs kept together).
- PyBullet only, each against a threshold: robot-robot contacts per robot-minute during
  navigation, the 95th percentile of the relative speed at impact, the 5th percentile of the
  per-period smallest gap between collision footprints (as 1 + gap / diameter; the twin's
  centre distance / diameter), commands beyond the wheel limit,
  achieved / planned turn, the share of robot time stuck, and tipped robots (a count).

A verdict is PASS when the whole interval lies inside the tolerance, FAIL when it lies wholly
outside, INCONCLUSIVE when it straddles the boundary, or when it cannot be decided (fewer than
:data:`MIN_SEEDS` seeds, nobody arrived in either world). The run's outcome is FAIL if any
verdict fails (or the robot's calibration fails), else INCONCLUSIVE if any is, else PASS.

The twin runs the same scenario in metres: one step = the control period T, an agent moves
v * T per step, the policy's turns are applied exactly. In PyBullet the same turns are wheel
commands, saturated at the robot's wheel limit (see :mod:`robots.drive`).

Seeds and worlds are jobs of :func:`pssim.runner.run_jobs` (spawned processes, each with its
own PyBullet client); the progress bar counts control steps. The output folder follows
:func:`pssim.fileio.prepare_output_dir` (``--force`` replaces only the files listed in
:data:`FILES`).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from pssim.policy import Policy
from robots.spec import RobotSpec

from .common import FAIL, FILES, FORMAT, INCONCLUSIVE, PASS, SERIES, VERSION, WORLDS, ValidationError
from .job import NavigationSnapshot, controller_fields, job_decider, run_job
from .judge import aggregate, judge, runs_of, series_of
from .plan import VALIDATE_SAFETY, ValidationPlan, ValidationSettings, plan_validation
from .run import run_validation, validation_jobs
from .scenario import DEFAULT_LENGTH_FACTOR, SHORT_RUN, TARGET_SECONDS, TRAVEL_MARGIN, decidable_scenario
from .verdicts import (BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, DEFAULT_TOLERANCES, MIN_SEEDS, bootstrap_interval,
                       decide, overall, seed_stat, verdicts)
from .writing import explain, markdown_report, write_validation


def validate(policy: Policy | Any, robot: str | Path | RobotSpec = "epuck",
             settings: ValidationSettings | None = None, **fields: Any) -> dict:
    """Run one policy in both worlds on the same scenario and seeds; write and return the report.

    ``policy`` is the frozen policy (:func:`pssim.policy.load_policy`) or any controller of the
    protocol (docs/controllers.md: ``m`` and ``decide``; a PS ``Policy`` is one), ``robot`` a
    shipped robot's name, a path to any differential-drive URDF, or a RobotSpec; ``settings`` a
    :class:`ValidationSettings`, and ``fields`` its fields by name (``n=20, seeds=10,
    out_dir="val"``, ...; they replace the ones of ``settings``; documented there). The
    avoidance layer is on unless ``safety`` says otherwise (:data:`VALIDATE_SAFETY`).

    Returns:
        The report: ``format``, ``version``, ``created``, ``robot`` (RobotSpec dict, ``urdf`` =
        the user's file), ``scenario``, ``scenario_notes``, ``physics``, ``policy`` (a PS policy's
        k, m, dtheta_deg, theta_th_deg, provenance; a controller's name, k, m, describe),
        ``safety`` (the layer: geometry, ``line``, ``acted_share_pybullet`` and
        ``_kinematic``, ``sensor_ms_per_step``, ``firmware``), ``seeds``,
        ``steps``, ``runs`` ({world: [per-seed summary]}), ``aggregate`` ({world: {metric:
        {mean, std (ddof=1), median, min, max, n, values}}}), ``verdicts`` (list of {check,
        label, outcome, passed, twin, pybullet, statistic, interval, tolerance, kind, reason,
        line}), ``outcome`` (PASS/FAIL/INCONCLUSIVE), ``passed`` (outcome == PASS),
        ``summary`` (the plain-language paragraph), ``calibration``, ``prepared_changes``,
        ``files`` and ``wall_s``. Times are in seconds, lengths in metres.

    Raises:
        RobotError, ValidationError: bad robot, scenario or arguments (one-line messages).
    """
    t_start = time.perf_counter()
    known = {f.name for f in dataclasses.fields(ValidationSettings)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ValidationError(f"validate() got an unknown setting {unknown[0]!r}; known: {', '.join(sorted(known))}")
    settings = dataclasses.replace(settings or ValidationSettings(), **fields)
    plan = plan_validation(policy, robot, settings)
    results = run_validation(plan)
    report = judge(plan, results)
    report["wall_s"] = time.perf_counter() - t_start
    if plan.out is not None:
        write_validation(report, plan.out, series_of(results), video=settings.video)
    return report


__all__ = ["validate", "ValidationSettings", "VALIDATE_SAFETY", "ValidationPlan", "plan_validation", "validation_jobs", "run_validation",
           "run_job", "NavigationSnapshot", "controller_fields", "job_decider", "judge", "runs_of", "series_of", "aggregate", "write_validation",
           "verdicts", "decidable_scenario", "bootstrap_interval", "decide", "overall", "explain", "markdown_report",
           "seed_stat", "DEFAULT_TOLERANCES", "MIN_SEEDS", "BOOTSTRAP_RESAMPLES", "BOOTSTRAP_SEED", "SHORT_RUN",
           "DEFAULT_LENGTH_FACTOR", "TARGET_SECONDS", "TRAVEL_MARGIN", "FILES", "FORMAT", "VERSION", "SERIES",
           "WORLDS", "ValidationError", "PASS", "FAIL", "INCONCLUSIVE"]
