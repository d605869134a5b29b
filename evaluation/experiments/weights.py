"""Reward weights (paper Table 4 / Fig 17): train PS for each (w_d, w_o) pair and evaluate."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from pssim.config import Config

from .common import ExperimentError, finite, nonempty
from .settings import RunSettings, TrainSettings, settings_from
from .trained import train_and_evaluate

DEFAULT_WEIGHTS = ((1.0, 0.0), (0.9, 0.1), (0.7, 0.3), (0.5, 0.5), (0.3, 0.7), (0.0, 1.0))


def reward_weight_sweep(out: str | Path, pairs: Sequence[tuple[float, float]] = DEFAULT_WEIGHTS, *,
                        cfg: Config | None = None, run: RunSettings | None = None, train: TrainSettings | None = None,
                        **options: Any) -> dict[str, Any]:
    """R = w_d (distance gain) + w_o (heading towards the target), for each pair.

    ``train`` (:class:`.settings.TrainSettings`) and ``run`` (:class:`.settings.RunSettings`), or
    their fields as keywords: the training scale and the evaluation."""
    run, train = settings_from("reward_weight_sweep", options, run, RunSettings(), train, TrainSettings())
    pairs = nonempty("pairs", pairs)
    settings = []
    for p in pairs:
        try:
            wd, wo = p
        except (TypeError, ValueError):
            raise ExperimentError(f"reward weights must be (w_d, w_o) pairs, got {p!r}") from None
        wd, wo = finite("w_d", wd), finite("w_o", wo)
        settings.append(({"w_d": wd, "w_o": wo, "weights": f"{wd:g}/{wo:g}"}, {"w_d": wd, "w_o": wo},
                         f"wd{wd:g}_wo{wo:g}"))
    return train_and_evaluate("weights", settings, out, cfg=cfg, run=run, train=train, x_key="weights",
                              x_label="w_d / w_o")
