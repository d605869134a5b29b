"""Run a planned validation: one job per seed and world (:func:`evaluation.validate.job.run_job`),
through :func:`pssim.runner.run_jobs` (spawned processes, each with its own PyBullet client)."""

from __future__ import annotations

import dataclasses

from pssim.runner import run_jobs

from .job import controller_fields, run_job
from .plan import ValidationPlan


def validation_jobs(plan: ValidationPlan) -> list[dict]:
    """The jobs of a plan: for every seed, PyBullet then the twin (plain dicts, as run_job takes them).

    The twin keeps the robot's footprint radius clear of walls and obstacles, and gets the
    robot's effective track for the actuation's wheel errors.
    """
    sc_dict, ph_dict = plan.scenario.to_dict(), plan.physics.to_dict()
    rob = {"path": plan.robot_path, "overrides": plan.overrides}
    twin_arena = dataclasses.replace(plan.arena, agent_radius_m=max(plan.arena.agent_radius_m,
                                                                    plan.spec.footprint_radius))
    decider = controller_fields(plan.policy)
    layer = {} if plan.safety is None or not plan.safety.enabled else {"safety": plan.safety.to_dict()}
    if plan.firmware is not None:
        layer["firmware"] = plan.firmware
    return [{"kind": kind, "seed": s, "scenario": sc_dict, **decider, "robot": rob, "physics": ph_dict,
             "steps": plan.scenario.steps, "sigma_deg": plan.settings.sigma_deg,
             "perception": plan.perception.to_dict(),
             "arena": (plan.arena if kind == "pybullet" else twin_arena).to_dict(),
             "actuation": plan.actuation.to_dict(), "faults": plan.faults.to_dict(),
             "track_m": plan.spec.effective_track_m, **layer}
            for s in plan.seeds for kind in ("pybullet", "kinematic")]


def run_validation(plan: ValidationPlan) -> list[dict]:
    """Every job of the plan, with ``plan.settings``' workers and progress bar (counting control steps)."""
    jobs = validation_jobs(plan)
    steps = plan.scenario.steps
    return run_jobs(run_job, jobs, workers=plan.settings.workers, desc=f"validate {plan.spec.name}", unit="step",
                    progress=plan.settings.progress, total=len(jobs) * steps, report=True)


__all__ = ["validation_jobs", "run_validation"]
