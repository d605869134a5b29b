"""The weighted Vicsek baseline over target weights w, beside the PS policy (paper Figs 12-13)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import (ExperimentError, base_config, check_policy_fits, eval_scenario, finite, nonempty, resolve_policies,
                     run_extra)
from .settings import RunSettings, settings_from
from .sweep import Case, frozen_sweep


def vicsek_comparison(out: str | Path, w_values: Sequence[float] = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0), *,
                      policy=None, include_ps: bool = True, noise_width_deg: float = 10.0,
                      theta_max_deg: float | None = None, form: str = "convex", cfg: Config | None = None,
                      sigma_deg: float = 0.0, run: RunSettings | None = None, **options: Any) -> dict[str, Any]:
    """Vicsek: heading <- direction of (1 - w) n + w t (convex) or n + w t (additive), n the mean
    heading of the k nearest neighbours, t the unit vector to the target, plus uniform direction
    noise of width ``noise_width_deg``. The PS policy (``include_ps``) is the sweep plot's reference
    line. ``run``: :class:`.settings.RunSettings` (or its fields as keywords)."""
    from pssim.baselines.vicsek import VicsekController

    run, _ = settings_from("vicsek_comparison", options, run, RunSettings())
    base = base_config(cfg)
    scen = eval_scenario(base, run.N)
    sigma_deg = finite("sigma_deg", sigma_deg)
    if sigma_deg < 0:
        raise ExperimentError(f"sigma_deg must be >= 0, got {sigma_deg:g}")
    k = base.agent.k
    cases = []
    source = None
    if include_ps:
        pols = resolve_policies(policy)
        for run_no, pol in pols:
            check_policy_fits(pol, scen.N)
            cases.append(Case({"model": "PS", "w": None}, pol, scen, sigma_deg, "PS", extra=run_extra(run_no)))
        k = pols[0][1].k
        source = pols[0][1].provenance.get("source") if len(pols) == 1 else f"{len(pols)} policies"

    if k >= scen.N:
        raise ExperimentError(f"k = {k} neighbours needs N > {k}")
    for w in nonempty("w_values", w_values):
        ctrl = VicsekController(w=finite("w", w), k=k, noise_width_deg=noise_width_deg, theta_max_deg=theta_max_deg,
                                form=form)
        cases.append(Case({"model": "vicsek", "w": float(w)}, ctrl, scen, sigma_deg, f"Vicsek w = {w:g}"))
    summary = {"policy": source,
               "vicsek": {"noise_width_deg": noise_width_deg, "theta_max_deg": theta_max_deg, "form": form, "k": k},
               "scale": {"N": scen.N, "sigma_deg": sigma_deg}, "notes": []}
    return frozen_sweep("vicsek", out, cases, run=run, x_key="w", x_label="target weight w", summary=summary)
