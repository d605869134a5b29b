"""How an experiment runs, in two frozen bundles that every experiment shares, checked on construction.

- :class:`RunSettings`: the evaluation seeds and steps, the evaluation group size, where the
  rollouts run (``workers`` local processes or a dask ``scheduler``) and the output (progress
  bar, ``force`` into a pssim folder, figures). Every experiment takes it as ``run=``.
- :class:`TrainSettings`: the training scale of the experiments that train (granularity,
  weights, dqn): runs, episodes, steps per episode, training group size, root seed, backend.
  Those take it as ``train=``.

Each experiment also takes the same fields as keywords (``seeds=3, steps=400``), laid over its
``run`` and ``train`` (or over its own defaults): :func:`settings_from` sorts them, and a name
that is in neither raises ``TypeError`` as an unknown keyword does::

    from evaluation.experiments import RunSettings, TrainSettings, granularity_sweep
    run = RunSettings(seeds=5, steps=10_000, workers=2, progress=False)
    granularity_sweep("out/g", [3, 5, 9], run=run, train=TrainSettings(runs=3, episodes=500))
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .common import ExperimentError, check_steps, seed_list

BACKENDS = ("kernel", "interface")


def _integer(name: str, value: Any, low: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or (
            low is not None and value < low):
        more = f" >= {low}" if low is not None else ""
        raise ExperimentError(f"{name} must be an integer{more}, got {value!r}")
    return int(value)


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ExperimentError(f"{name} must be True or False, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class RunSettings:
    """How an experiment evaluates and where it runs (every experiment's ``run=``).

    Attributes:
        seeds: evaluation seeds: a count (seeds ``first_seed``, ``first_seed + 1``, ...) or the
            seeds themselves (kept as a tuple).
        first_seed: the first seed of a count (1000: the seeds ``pssim evaluate`` uses).
        steps: steps per evaluation rollout.
        N: the evaluation group size (None: the base config's, or the training group's).
        workers: local processes for the rollouts and training runs (results do not depend on it).
        scheduler: a dask.distributed address ('local', tcp://host:8786) instead of local processes.
        progress: show progress bars.
        force: write into a pssim output folder that is not empty.
        figures: draw the PNG figures (with matplotlib installed).
    """

    seeds: int | tuple[int, ...] = 3
    first_seed: int = 1000
    steps: int = 6000
    N: int | None = None
    workers: int = 1
    scheduler: str | None = None
    progress: bool = True
    force: bool = False
    figures: bool = True

    def __post_init__(self) -> None:
        first = _integer("first_seed", self.first_seed)
        seeds = self.seeds
        if isinstance(seeds, (bool, np.bool_)) or not isinstance(seeds, (int, np.integer, Sequence, np.ndarray)) \
                or isinstance(seeds, str):
            raise ExperimentError(f"seeds must be a count or a list of seeds, got {seeds!r}")
        if not isinstance(seeds, (int, np.integer)):
            seeds = tuple(_integer("each seed", s) for s in seeds)
        seed_list(seeds, first)  # its one-line errors: a count below 1, no seeds
        values = {"seeds": seeds if isinstance(seeds, tuple) else int(seeds), "first_seed": first,
                  "steps": check_steps(self.steps),
                  "N": None if self.N is None else _integer("N", self.N),
                  "workers": _integer("workers", self.workers, 1)}
        if self.scheduler is not None and not isinstance(self.scheduler, str):
            raise ExperimentError(f"scheduler must be an address such as 'local' or None, got {self.scheduler!r}")
        for name in ("progress", "force", "figures"):
            values[name] = _flag(name, getattr(self, name))
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def seed_list(self) -> list[int]:
        """The evaluation seeds as a list."""
        return seed_list(self.seeds, self.first_seed)

    def jobs_options(self) -> dict[str, Any]:
        """The keywords of :func:`pssim.runner.run_jobs` (and the sweep runner): workers, scheduler, progress."""
        return {"workers": self.workers, "scheduler": self.scheduler, "progress": self.progress}


@dataclass(frozen=True)
class TrainSettings:
    """The training scale of an experiment that trains (``train=``).

    Attributes:
        runs: independent training runs per setting.
        episodes: training episodes per run.
        train_steps: steps per training episode.
        train_n: the training group size (None: the base config's).
        train_seed: the root seed of the training.
        backend: "kernel" (the fused numba kernel) or "interface" (the World-interface path).
    """

    runs: int = 2
    episodes: int = 100
    train_steps: int = 2000
    train_n: int | None = None
    train_seed: int = 0
    backend: str = "kernel"

    def __post_init__(self) -> None:
        values = {"runs": _integer("runs", self.runs, 1), "episodes": _integer("episodes", self.episodes, 1),
                  "train_steps": _integer("train_steps", self.train_steps, 1),
                  "train_n": None if self.train_n is None else _integer("train_n", self.train_n),
                  "train_seed": _integer("train_seed", self.train_seed)}
        if self.backend not in BACKENDS:
            raise ExperimentError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        for name, value in values.items():
            object.__setattr__(self, name, value)


RUN_FIELDS = tuple(f.name for f in dataclasses.fields(RunSettings))
TRAIN_FIELDS = tuple(f.name for f in dataclasses.fields(TrainSettings))


def settings_from(caller: str, options: dict[str, Any], run: RunSettings | None, default: RunSettings,
                  train: TrainSettings | None = None,
                  train_default: TrainSettings | None = None) -> tuple[RunSettings, TrainSettings | None]:
    """``run`` (or ``default``) and ``train`` (or ``train_default``) with the fields named in
    ``options`` laid over them; training fields only where ``train_default`` is given.

    A name that is no field raises ``TypeError`` (``caller() got an unexpected keyword argument``).
    """
    for value, kind in ((run, RunSettings), (train, TrainSettings)):
        if value is not None and not isinstance(value, kind):
            raise ExperimentError(f"{caller}: {kind.__name__.replace('Settings', '').lower()}= takes a "
                                  f"{kind.__name__}, got {type(value).__name__}")
    known = RUN_FIELDS + (TRAIN_FIELDS if train_default is not None else ())
    unknown = [k for k in options if k not in known]
    if unknown:
        raise TypeError(f"{caller}() got an unexpected keyword argument {unknown[0]!r}")
    run_over = {k: v for k, v in options.items() if k in RUN_FIELDS}
    run = dataclasses.replace(run if run is not None else default, **run_over)
    if train_default is None:
        return run, None
    train_over = {k: v for k, v in options.items() if k in TRAIN_FIELDS}
    return run, dataclasses.replace(train if train is not None else train_default, **train_over)


__all__ = ["RunSettings", "TrainSettings", "settings_from", "RUN_FIELDS", "TRAIN_FIELDS", "BACKENDS"]
