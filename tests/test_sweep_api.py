"""Sweeps from Python (issue 26, item 4): run_sweep over any parameter grid -> one row per run (a list
of dicts, a CSV, a DataFrame with pandas), with per-step data collectors, as Mesa's batch_run."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from evaluation.experiments import ExperimentError, parameter_grid, run_sweep
from pssim.config import load_preset
from pssim.kinematic import KinematicWorld
from pssim.policy import load_policy
from pssim.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = f"{ROOT / 'examples' / 'vicsek_controller.py'}:VicsekRule"


def spread(obs) -> float:  # module level: picklable for workers
    return float(np.asarray(obs.positions).std())


def test_the_grid_is_the_product_of_the_lists_in_key_order():
    g = parameter_grid({"N": [10, 20], "sigma_deg": [0, 5, 10], "R0": 7.0})
    assert len(g) == 6 and g[0] == {"N": 10, "sigma_deg": 0, "R0": 7.0} and g[-1]["N"] == 20


def test_one_row_per_run_equal_to_the_rollout_and_a_csv(tmp_path):
    res = run_sweep({"N": [10, 12], "sigma_deg": [0.0, 15.0]}, seeds=2, steps=120, csv=tmp_path / "runs.csv")
    assert len(res.rows) == 2 * 2 * 2
    assert [(r["N"], r["sigma_deg"], r["seed"]) for r in res.rows[:3]] == [(10, 0.0, 1000), (10, 0.0, 1001),
                                                                          (10, 15.0, 1000)]
    # a row is the rollout of that point on that seed
    cfg = load_preset("paper").replace(scenario={"N": 12})
    direct = rollout(KinematicWorld(cfg.scenario), load_policy(None), 120, 1001, sigma_deg=15.0).summary()
    row = res.rows[-1]
    assert (row["N"], row["sigma_deg"], row["seed"]) == (12, 15.0, 1001)
    assert row["polarization_aligned"] == direct["polarization_aligned"] and row["elongation_peak"] == direct["elongation_peak"]
    with open(tmp_path / "runs.csv") as f:
        back = list(csv.DictReader(f))
    assert len(back) == 8 and float(back[-1]["polarization_aligned"]) == pytest.approx(row["polarization_aligned"])


def test_collectors_per_step_and_the_long_format():
    res = run_sweep({"N": 10}, seeds=[3], steps=50, collectors={"spread": spread}, collect_every=10)
    row, ser = res.rows[0], res.series[0]
    assert ser["t"] == [0, 10, 20, 30, 40, 50]
    assert row["spread_final"] == ser["spread"][-1] and row["spread_mean"] == pytest.approx(np.mean(ser["spread"]))
    long = res.step_rows()
    assert [r["step"] for r in long] == ser["t"] and long[0]["N"] == 10 and long[0]["seed"] == 3
    # the collected figure is the world's at that step: the run's last positions
    pol = run_sweep({"N": 10}, seeds=[3], steps=50)
    assert pol.rows[0]["polarization_final"] == row["polarization_final"]  # collectors do not change the run


def test_controller_parameters_and_workers_give_the_same_rows():
    grid = {"N": 10, "controller.w": [0.0, 1.0]}
    one = run_sweep(grid, seeds=2, steps=80, controller=EXAMPLE, collectors={"spread": spread})
    two = run_sweep(grid, seeds=2, steps=80, controller=EXAMPLE, collectors={"spread": spread}, workers=2)
    assert one.rows == two.rows and [r["controller.w"] for r in one.rows] == [0.0, 0.0, 1.0, 1.0]
    assert one.rows[0]["polarization_final"] != one.rows[2]["polarization_final"]


def test_bad_parameters_are_one_line():
    with pytest.raises(ExperimentError, match="neither"):
        run_sweep({"nosuch": [1]}, seeds=1, steps=5)
    with pytest.raises(ExperimentError, match="no field"):
        run_sweep({"scenario.sigma_deg": [1]}, seeds=1, steps=5)
    with pytest.raises(ExperimentError, match="module:Class"):
        run_sweep({"controller.w": [1]}, seeds=1, steps=5)
    with pytest.raises(ExperimentError, match="no values"):
        run_sweep({"N": []}, seeds=1, steps=5)


def test_a_dataframe_when_pandas_is_installed():
    res = run_sweep({"N": [10]}, seeds=1, steps=20)
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ExperimentError, match="pandas"):
            res.to_dataframe()
    else:
        df = res.to_dataframe()
        assert list(df["N"]) == [10] and len(df) == 1
