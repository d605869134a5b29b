"""Sensory noise (paper Fig 18): the frozen policy with Gaussian noise sigma on both perceived angles."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, nonempty, policy_set_summary,
                     resolve_policies, run_extra)
from .settings import RunSettings, settings_from
from .sweep import Case, frozen_sweep


def noise_robustness(out: str | Path, sigmas: Sequence[float] = (0, 5, 10, 20, 30), *, policy=None,
                     cfg: Config | None = None, run: RunSettings | None = None, **options: Any) -> dict[str, Any]:
    """sigmas: noise standard deviations in degrees (>= 0); ``policy``: one policy or a set
    (:func:`.common.resolve_policies`), every one evaluated at every level; ``run``
    (:class:`.settings.RunSettings`, or its fields as keywords): seeds, steps, N, workers..."""
    run, _ = settings_from("noise_robustness", options, run, RunSettings())
    pols = resolve_policies(policy)
    scen = eval_scenario(base_config(cfg), run.N)
    for _, pol in pols:
        check_policy_fits(pol, scen.N)
    cases = []
    for s in nonempty("sigmas", sigmas):
        if not (isinstance(s, (int, float)) and math.isfinite(s) and s >= 0):
            raise ExperimentError(f"sigma must be a finite number >= 0 degrees, got {s!r}")
        cases += [Case({"sigma_deg": float(s)}, pol, scen, float(s), f"sigma {s:g} deg", extra=run_extra(run_no))
                  for run_no, pol in pols]
    return frozen_sweep("noise", out, cases, run=run, x_key="sigma_deg", x_label="sensory noise sigma (deg)",
                        summary=policy_set_summary(pols, N=scen.N))
