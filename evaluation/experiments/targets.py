"""Target generalisation (paper Figs 20-22): the frozen policy with rotated and moving targets."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, finite, frozen_policy_summary,
                     resolve_policy)
from .sweep import Case, frozen_sweep


def target_generalization(out: str | Path, *, policy=None, cfg: Config | None = None,
                          moving_velocity: tuple[float, float] = (0.2, -0.2), distance: float = 4243.0,
                          seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                          N: int | None = None, workers: int = 1, scheduler: str | None = None,
                          progress: bool = True, force: bool = False, figures: bool = True) -> dict[str, Any]:
    """Cases: "training" (the config's target, the paper's (3000, 3000)); "x_axis" (distance, 0) and
    "y_axis" (0, distance), rotations at the paper's distance 4243; "moving", the training target
    moving at ``moving_velocity`` per step. The paper's velocity was lost; the default (0.2, -0.2)
    (0.28 v, across the line of approach) keeps the target reachable and turns its bearing.
    """
    pol = resolve_policy(policy)
    base = base_config(cfg)
    vx, vy = (finite("moving velocity", x) for x in moving_velocity)
    if math.hypot(vx, vy) >= base.scenario.v:
        raise ExperimentError(f"the moving target ({math.hypot(vx, vy):g} per step) must be slower than the agents "
                              f"({base.scenario.v:g}), or it is never reached")
    distance = finite("distance", distance)
    if not distance > 0:
        raise ExperimentError(f"distance must be > 0, got {distance:g}")
    train_target = tuple(base.scenario.target)
    specs = [("training", train_target, (0.0, 0.0)), ("x_axis", (distance, 0.0), (0.0, 0.0)),
             ("y_axis", (0.0, distance), (0.0, 0.0)), ("moving", train_target, (vx, vy))]
    cases = []
    for label, tgt, vel in specs:
        scen = eval_scenario(base, N, target=tgt, target_velocity=vel)
        check_policy_fits(pol, scen.N)
        cases.append(Case({"case": label, "target_x": tgt[0], "target_y": tgt[1], "vx": vel[0], "vy": vel[1]},
                          pol, scen, 0.0, label))
    return frozen_sweep("targets", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                        scheduler=scheduler, progress=progress, force=force, figures=figures, x_key="case",
                        x_label="target", summary=frozen_policy_summary(pol, N=cases[0].scenario.N))
