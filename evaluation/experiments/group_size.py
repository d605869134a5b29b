"""Group size (paper Fig 23): the frozen policy at larger N."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, nonempty, policy_set_summary,
                     resolve_policies, run_extra)
from .sweep import Case, frozen_sweep


def group_size_scaling(out: str | Path, sizes: Sequence[int] = (50, 100, 200), *, policy=None,
                       cfg: Config | None = None, scale_radius: bool = False, seeds: int | Sequence[int] = 3,
                       first_seed: int = 1000, steps: int = 6000, workers: int = 1, scheduler: str | None = None,
                       progress: bool = True, force: bool = False, figures: bool = True) -> dict[str, Any]:
    """``scale_radius`` grows R0 as sqrt(N / 50) (constant density); the paper does not say, so the
    default keeps the preset's R0."""
    pols = resolve_policies(policy)
    base = base_config(cfg)
    cases = []
    for n in nonempty("sizes", sizes):
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise ExperimentError(f"group sizes must be integers >= 2, got {n!r}")
        for _, pol in pols:
            check_policy_fits(pol, int(n))
        over = {"R0": base.scenario.R0 * math.sqrt(n / 50)} if scale_radius else {}
        scen = eval_scenario(base, int(n), **over)
        cases += [Case({"N": int(n), "R0": scen.R0}, pol, scen, 0.0, f"N = {n}", extra=run_extra(run))
                  for run, pol in pols]
    return frozen_sweep("scale", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                        scheduler=scheduler, progress=progress, force=force, figures=figures, x_key="N",
                        x_label="group size N", summary=policy_set_summary(pols, scale_radius=scale_radius))
