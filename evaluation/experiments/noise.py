"""Sensory noise (paper Fig 18): the frozen policy with Gaussian noise sigma on both perceived angles."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, nonempty, policy_set_summary,
                     resolve_policies, run_extra)
from .sweep import Case, frozen_sweep


def noise_robustness(out: str | Path, sigmas: Sequence[float] = (0, 5, 10, 20, 30), *, policy=None,
                     cfg: Config | None = None, seeds: int | Sequence[int] = 3, first_seed: int = 1000,
                     steps: int = 6000, N: int | None = None, workers: int = 1, scheduler: str | None = None,
                     progress: bool = True, force: bool = False, figures: bool = True) -> dict[str, Any]:
    """sigmas: noise standard deviations in degrees (>= 0); ``policy``: one policy or a set
    (:func:`.common.resolve_policies`), every one evaluated at every level."""
    pols = resolve_policies(policy)
    scen = eval_scenario(base_config(cfg), N)
    for _, pol in pols:
        check_policy_fits(pol, scen.N)
    cases = []
    for s in nonempty("sigmas", sigmas):
        if not (isinstance(s, (int, float)) and math.isfinite(s) and s >= 0):
            raise ExperimentError(f"sigma must be a finite number >= 0 degrees, got {s!r}")
        cases += [Case({"sigma_deg": float(s)}, pol, scen, float(s), f"sigma {s:g} deg", extra=run_extra(run))
                  for run, pol in pols]
    return frozen_sweep("noise", out, cases, seeds=seeds, first_seed=first_seed, steps=steps, workers=workers,
                        scheduler=scheduler, progress=progress, force=force, figures=figures, x_key="sigma_deg",
                        x_label="sensory noise sigma (deg)", summary=policy_set_summary(pols, N=scen.N))
