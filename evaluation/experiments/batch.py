"""Sweeps from Python, as Mesa's ``batch_run``: any parameter grid x seeds -> one row per run.

    from evaluation.experiments import run_sweep
    res = run_sweep({"N": [20, 50], "sigma_deg": [0, 10]}, seeds=3, steps=2000,
                    collectors={"spread": lambda obs: float(obs.positions.std())})
    res.rows            # [{"N": 20, "sigma_deg": 0, "seed": 1000, "polarization_aligned": ..., "spread_final": ...}, ...]
    res.to_csv("runs.csv"); res.to_dataframe()        # pandas, when installed
    res.step_rows()     # one row per run and collected step (Mesa's long format)

Parameters (the grid's keys) are config fields: ``"N"``, ``"R0"``, ``"steps"``... of the
scenario or ``"sigma_deg"``, ``"k"``... of the agent (a bare name is looked up in
``[scenario]``, then ``[agent]``; ``"scenario.N"`` / ``"agent.sigma_deg"`` say it outright), or
``"controller.NAME"``: a keyword argument of the controller when ``controller`` is a
``"module:Class"`` spec (docs/controllers.md). A list is swept; a scalar is fixed. The grid is
the product of the lists, in key order; every point runs on the same seeds.

Each run is :func:`pssim.rollout.rollout` in the point-agent world; its row holds the
parameters, ``seed``, the rollout summary's figures (:data:`evaluation.experiments.sweep.METRICS`)
and, for each data collector ``name: fn(obs) -> number``, ``name_final`` and ``name_mean``
over the collected steps (every ``collect_every`` steps, and step 0). Collectors see every
step, so runs with collectors go through the World interface (slower than the fused kernel; the
figures are the same). With ``workers > 1`` collectors must be picklable (module-level functions).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from pssim.config import AgentConfig, Config, ScenarioConfig, load_preset
from pssim.fileio import write_csv
from pssim.kinematic import KinematicWorld
from pssim.policy import load_policy
from pssim.rollout import rollout
from pssim.runner import run_jobs

from .common import ExperimentError, check_steps, seed_list
from .sweep import METRICS, build_controller, controller_spec

Collector = Callable[[Any], float]
_SCEN = {f.name for f in fields(ScenarioConfig)}
_AGENT = {f.name for f in fields(AgentConfig)}


def parameter_grid(parameters: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every combination of the listed values (scalars fixed), in key order."""
    keys = list(parameters)
    values = [list(v) if isinstance(v, (list, tuple, range, np.ndarray)) else [v] for v in parameters.values()]
    for k, v in zip(keys, values):
        if not v:
            raise ExperimentError(f"parameter {k!r} has no values")
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def _split(point: dict[str, Any]) -> tuple[dict, dict, dict]:
    """(scenario fields, agent fields, controller kwargs) of one grid point."""
    scen, agent, ctrl = {}, {}, {}
    for key, val in point.items():
        sec, _, name = key.rpartition(".")
        if sec == "controller":
            ctrl[name] = val
        elif sec == "scenario" or (not sec and name in _SCEN):
            if name not in _SCEN:
                raise ExperimentError(f"parameter {key!r}: [scenario] has no field {name!r}")
            scen[name] = val
        elif sec == "agent" or (not sec and name in _AGENT):
            if name not in _AGENT:
                raise ExperimentError(f"parameter {key!r}: [agent] has no field {name!r}")
            agent[name] = val
        else:
            raise ExperimentError(f"parameter {key!r} is neither a [scenario] or [agent] field nor controller.NAME "
                                  f"(scenario: {', '.join(sorted(_SCEN))})")
    return scen, agent, ctrl


class _Collect:
    """The rollout observer that calls every collector at step 0 and every ``every`` steps."""

    def __init__(self, collectors: Mapping[str, Collector], every: int):
        self.collectors, self.every = dict(collectors), int(every)
        self.t: list[int] = []
        self.values: dict[str, list[float]] = {name: [] for name in self.collectors}

    def _take(self, obs) -> None:
        self.t.append(int(obs.t))
        for name, fn in self.collectors.items():
            self.values[name].append(float(fn(obs)))

    def on_reset(self, world, obs) -> None:
        self._take(obs)

    def on_step(self, world, obs, states, actions) -> None:
        if obs.t % self.every == 0:
            self._take(obs)


def _job(job: dict[str, Any]) -> dict[str, Any]:
    ctrl = build_controller(job["controller"])
    world = KinematicWorld(ScenarioConfig.from_dict(job["scenario"]))
    obs = [_Collect(job["collectors"], job["every"])] if job["collectors"] else []
    res = rollout(world, ctrl, job["steps"], job["seed"], sigma_deg=job["sigma_deg"], observers=obs)
    s = res.summary()
    out = {"summary": {k: s.get(k) for k in METRICS}}
    if obs:
        out["t"], out["series"] = obs[0].t, obs[0].values
    return out


@dataclass
class SweepResult:
    """One row per run (:attr:`rows`), the grid points, and each run's collected series."""

    rows: list[dict[str, Any]]
    points: list[dict[str, Any]]
    series: list[dict[str, Any]] = field(default_factory=list)  # per run: {"t": [...], name: [...]}

    def to_csv(self, path: str | Path) -> Path:
        """The rows as a CSV file (columns in first-seen order)."""
        path = Path(path)
        write_csv(path, self.rows)
        return path

    def to_dataframe(self):
        """The rows as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ExperimentError("to_dataframe needs pandas (pip install pandas); rows and to_csv work without it") \
                from None
        return pd.DataFrame(self.rows)

    def step_rows(self) -> list[dict[str, Any]]:
        """One row per run and collected step: the run's parameters, seed, ``step`` and each collector."""
        out = []
        for row, ser in zip(self.rows, self.series):
            base = {k: row[k] for k in (*self.points[0], "seed")} if self.points else {"seed": row["seed"]}
            names = [k for k in ser if k != "t"]
            for j, t in enumerate(ser.get("t", [])):
                out.append({**base, "step": t, **{n: ser[n][j] for n in names}})
        return out


def run_sweep(parameters: Mapping[str, Any], *, seeds: int | Sequence[int] = 3, first_seed: int = 1000,
              steps: int | None = None, preset: str | Config = "paper", controller: Any = None,
              collectors: Mapping[str, Collector] | None = None, collect_every: int = 1, workers: int = 1,
              scheduler: str | None = None, progress: bool = False, csv: str | Path | None = None) -> SweepResult:
    """Run every point of the grid on every seed (module docstring); one row per run.

    Args:
        parameters: ``{name: value or list of values}``; names as in the module docstring.
        seeds: a count (``first_seed``, ``first_seed + 1``, ...) or the seeds themselves.
        steps: control steps per run (default: each point's scenario ``steps``).
        preset: the base config, a preset name, TOML path or :class:`Config` (default paper).
        controller: a :class:`Policy` (default: the shipped policy), a policy file, a
            ``"module:Class"`` spec (its ``controller.NAME`` parameters are its keyword
            arguments) or any controller object (docs/controllers.md).
        collectors: ``{name: fn(observation) -> float}``, called at step 0 and every ``collect_every`` steps.
        workers, scheduler, progress: as :func:`pssim.runner.run_jobs`.
        csv: also write the rows here.
    """
    base = preset if isinstance(preset, Config) else load_preset(preset)
    collectors = dict(collectors or {})
    for name, fn in collectors.items():
        if not callable(fn):
            raise ExperimentError(f"collector {name!r} is not callable")
    if int(collect_every) < 1:
        raise ExperimentError(f"collect_every must be >= 1, got {collect_every!r}")
    seeds_ = seed_list(seeds, first_seed)
    points = parameter_grid(parameters)
    if isinstance(controller, (str, Path)) and ":" not in str(controller):
        controller = load_policy(controller)
    elif controller is None:
        controller = load_policy(None)
    jobs, meta = [], []
    for point in points:
        scen, agent, kw = _split(point)
        cfg = base.replace(scenario=scen, agent=agent) if (scen or agent) else base
        if isinstance(controller, str):
            from .controllers import load_controller

            spec = controller_spec(load_controller(controller, kw))
        else:
            if kw:
                raise ExperimentError(f"controller.{next(iter(kw))}: controller parameters need controller="
                                      "'module:Class'")
            spec = controller_spec(controller)
        k = getattr(controller, "k", 0) if not isinstance(controller, str) else 0
        if k and k >= cfg.scenario.N:
            raise ExperimentError(f"at {point}: the controller looks at k = {k} neighbours, N must be larger")
        n_steps = check_steps(cfg.scenario.steps if steps is None else steps)
        for s in seeds_:
            jobs.append({"controller": spec, "scenario": cfg.scenario.to_dict(), "steps": n_steps, "seed": int(s),
                         "sigma_deg": float(cfg.agent.sigma_deg), "collectors": collectors,
                         "every": int(collect_every)})
            meta.append((point, int(s)))
    results = run_jobs(_job, jobs, workers=workers, scheduler=scheduler, desc="sweep", unit="run",
                       progress=progress)
    rows, series = [], []
    for (point, s), r in zip(meta, results):
        row = {**point, "seed": s, **r["summary"]}
        if collectors:
            for name in collectors:
                vals = r["series"][name]
                row[name + "_final"] = vals[-1] if vals else None
                finite = [v for v in vals if math.isfinite(v)]
                row[name + "_mean"] = float(np.mean(finite)) if finite else None
            series.append({"t": r["t"], **r["series"]})
        else:
            series.append({})
        rows.append(row)
    res = SweepResult(rows, points, series)
    if csv is not None:
        res.to_csv(csv)
    return res


__all__ = ["SweepResult", "parameter_grid", "run_sweep"]
