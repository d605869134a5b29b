"""Group size (paper Fig 23): the frozen policy at larger N."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, nonempty, policy_set_summary,
                     resolve_policies, run_extra)
from .settings import RunSettings, settings_from
from .sweep import Case, frozen_sweep


def group_size_scaling(out: str | Path, sizes: Sequence[int] = (50, 100, 200), *, policy=None,
                       cfg: Config | None = None, scale_radius: bool = False, run: RunSettings | None = None,
                       **options: Any) -> dict[str, Any]:
    """``scale_radius`` grows R0 as sqrt(N / 50) (constant density); the paper does not say, so the
    default keeps the preset's R0. ``run``: :class:`.settings.RunSettings` (or its fields as
    keywords) without N, the swept setting."""
    run, _ = settings_from("group_size_scaling", options, run, RunSettings())
    if run.N is not None:
        raise ExperimentError(f"the scale experiment sweeps N over its sizes; do not set N (got {run.N})")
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
        cases += [Case({"N": int(n), "R0": scen.R0}, pol, scen, 0.0, f"N = {n}", extra=run_extra(run_no))
                  for run_no, pol in pols]
    return frozen_sweep("scale", out, cases, run=run, x_key="N", x_label="group size N",
                        summary=policy_set_summary(pols, scale_radius=scale_radius))
