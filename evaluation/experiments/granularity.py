"""Action granularity (paper Table 3): train PS at each m with the largest turn theta_max fixed."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config

from .common import ExperimentError, finite, nonempty
from .trained import train_and_evaluate


def granularity_sweep(out: str | Path, m_values: Sequence[int] = (3, 5, 9, 15, 25, 35), theta_max_deg: float = 35.0,
                      *, cfg: Config | None = None, runs: int = 2, episodes: int = 100, train_steps: int = 2000,
                      train_n: int | None = None, train_seed: int = 0, backend: str = "kernel",
                      seeds: int | Sequence[int] = 3, first_seed: int = 1000, steps: int = 6000,
                      N: int | None = None, workers: int = 1, scheduler: str | None = None, progress: bool = True,
                      force: bool = False, figures: bool = True) -> dict[str, Any]:
    """m actions with dtheta = theta_max_deg / ((m - 1) / 2), so every m reaches the same largest turn."""
    m_values = nonempty("m_values", m_values)
    theta_max_deg = finite("theta_max_deg", theta_max_deg)
    if not 0 < theta_max_deg <= 180:
        raise ExperimentError(f"theta_max_deg must be in (0, 180] degrees, got {theta_max_deg:g}")
    settings = []
    for m in m_values:
        if not isinstance(m, (int, np.integer)) or m < 3 or m % 2 == 0:
            raise ExperimentError(f"m must be an odd integer >= 3 (theta_max fixed), got {m!r}")
        dtheta = theta_max_deg / ((m - 1) / 2)
        agent = {"m": int(m), "dtheta_deg": dtheta}
        settings.append(({"m": int(m), "dtheta_deg": dtheta}, agent, f"m{int(m):02d}"))
    return train_and_evaluate("granularity", settings, out, cfg=cfg, runs=runs, episodes=episodes,
                              train_steps=train_steps, train_n=train_n, train_seed=train_seed, backend=backend,
                              seeds=seeds, first_seed=first_seed, steps=steps, N=N, workers=workers,
                              scheduler=scheduler, progress=progress, force=force, figures=figures, x_key="m",
                              x_label="actions m", scale_extra={"theta_max_deg": theta_max_deg})
