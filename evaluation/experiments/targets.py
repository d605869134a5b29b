"""Target generalisation (paper Figs 20-22): the frozen policy with rotated and moving targets."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, finite, policy_set_summary,
                     resolve_policies, run_extra)
from .settings import RunSettings, settings_from
from .sweep import Case, frozen_sweep


def target_generalization(out: str | Path, *, policy=None, cfg: Config | None = None,
                          moving_velocity: tuple[float, float] = (0.2, -0.2), distance: float = 4243.0,
                          moving_speeds: Sequence[float] | None = None, run: RunSettings | None = None,
                          **options: Any) -> dict[str, Any]:
    """Cases: "training" (the config's target, the paper's (3000, 3000)); "x_axis" (distance, 0) and
    "y_axis" (0, distance), rotations at the paper's distance 4243; "moving", the training target
    moving at ``moving_velocity`` per step. The paper's velocity was lost; the default (0.2, -0.2)
    (0.28 v, across the line of approach) keeps the target reachable and turns its bearing.

    ``moving_speeds`` sweeps the lost speed instead: one "moving" case per speed (per step, each
    below the agents' speed v), all along the direction of ``moving_velocity``. ``policy``: one
    policy or a set (:func:`.common.resolve_policies`), each evaluated in every case; ``run``:
    :class:`.settings.RunSettings` (or its fields as keywords).
    """
    run, _ = settings_from("target_generalization", options, run, RunSettings())
    pols = resolve_policies(policy)
    base = base_config(cfg)
    vx, vy = (finite("moving velocity", x) for x in moving_velocity)
    v = base.scenario.v
    if moving_speeds is None:
        velocities = [(vx, vy)]
    else:
        norm = math.hypot(vx, vy)
        if not norm > 0:
            raise ExperimentError("moving velocity: a speed sweep needs a direction (a velocity other than 0 0)")
        speeds = [finite("moving speed", s) for s in moving_speeds]
        if not speeds or any(s < 0 for s in speeds):
            raise ExperimentError(f"moving speeds must be numbers >= 0 per step, got {list(moving_speeds)!r}")
        velocities = [(s * vx / norm, s * vy / norm) for s in speeds]
    for wx, wy in velocities:
        if math.hypot(wx, wy) >= v:
            raise ExperimentError(f"the moving target ({math.hypot(wx, wy):g} per step) must be slower than the agents "
                                  f"({v:g}), or it is never reached")
    distance = finite("distance", distance)
    if not distance > 0:
        raise ExperimentError(f"distance must be > 0, got {distance:g}")
    train_target = tuple(base.scenario.target)
    specs = [("training", train_target, (0.0, 0.0)), ("x_axis", (distance, 0.0), (0.0, 0.0)),
             ("y_axis", (0.0, distance), (0.0, 0.0))]
    specs += [("moving", train_target, vel) for vel in velocities]
    cases = []
    for label, tgt, vel in specs:
        scen = eval_scenario(base, run.N, target=tgt, target_velocity=vel)
        speed = math.hypot(*vel)
        name = label if (label != "moving" or len(velocities) == 1) else f"moving {speed:.3g}"
        for run_no, pol in pols:
            check_policy_fits(pol, scen.N)
            cases.append(Case({"case": name, "target_x": tgt[0], "target_y": tgt[1], "vx": vel[0], "vy": vel[1],
                               "speed": speed}, pol, scen, 0.0, name, extra=run_extra(run_no)))
    return frozen_sweep("targets", out, cases, run=run, x_key="case", x_label="target",
                        summary=policy_set_summary(pols, N=cases[0].scenario.N))
