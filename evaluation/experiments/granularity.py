"""Action granularity (paper Table 3): train PS at each m with the largest turn theta_max fixed."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pssim.config import Config

from .common import ExperimentError, finite, nonempty
from .settings import RunSettings, TrainSettings, settings_from
from .trained import train_and_evaluate


def granularity_sweep(out: str | Path, m_values: Sequence[int] = (3, 5, 9, 15, 25, 35), theta_max_deg: float = 35.0,
                      *, cfg: Config | None = None, run: RunSettings | None = None, train: TrainSettings | None = None,
                      **options: Any) -> dict[str, Any]:
    """m actions with dtheta = theta_max_deg / ((m - 1) / 2), so every m reaches the same largest turn.

    ``train`` (:class:`.settings.TrainSettings`) and ``run`` (:class:`.settings.RunSettings`), or
    their fields as keywords: the training scale and the evaluation."""
    run, train = settings_from("granularity_sweep", options, run, RunSettings(), train, TrainSettings())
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
    return train_and_evaluate("granularity", settings, out, cfg=cfg, run=run, train=train, x_key="m",
                              x_label="actions m", scale_extra={"theta_max_deg": theta_max_deg})
