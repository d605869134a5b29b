"""Each experiment end to end at toy size, and the experiment CLI's error handling."""

import json

import numpy as np
import pytest

from evaluation import experiments as E
from pssim.cli import main
from pssim.config import load_preset
from pssim.policy import Policy, target_seeking_H



TOY = dict(seeds=1, steps=40, progress=False)
TRAIN = dict(runs=1, episodes=2, train_steps=20, backend="interface")


@pytest.fixture(scope="module")
def toy_cfg():
    return load_preset("paper").replace(agent={"k": 3}, scenario={"N": 8, "R0": 30.0})


@pytest.fixture(scope="module")
def toy_policy():
    return Policy(target_seeking_H(), k=3)


def _files(out, *names):
    for n in names:
        assert (out / n).is_file() and (out / n).stat().st_size > 0, n


def test_granularity_sweep(tmp_path, toy_cfg):
    res = E.granularity_sweep(tmp_path / "g", [3, 5], cfg=toy_cfg, **TRAIN, **TOY)
    assert [t["m"] for t in res["table"]] == [3, 5]
    assert all(t["entropy"] is not None for t in res["table"])
    _files(tmp_path / "g", "per_seed.csv", "table.csv", "summary.json", "policies.csv",
           "granularity_sweep.png", "granularity_timeseries.png")
    assert json.loads((tmp_path / "g" / "summary.json").read_text())["scale"]["theta_max"] == 35.0


def test_reward_weight_sweep(tmp_path, toy_cfg):
    res = E.reward_weight_sweep(tmp_path / "w", [(1.0, 0.0), (0.5, 0.5)], cfg=toy_cfg, **TRAIN, **TOY)
    assert [t["weights"] for t in res["table"]] == ["1/0", "0.5/0.5"]
    _files(tmp_path / "w", "table.csv", "weights_sweep.png")


def test_frozen_experiments(tmp_path, toy_cfg, toy_policy):
    r = E.noise_robustness(tmp_path / "n", [0, 20], policy=toy_policy, cfg=toy_cfg, **TOY)
    assert [t["sigma_deg"] for t in r["table"]] == [0.0, 20.0]
    r = E.target_generalization(tmp_path / "t", policy=toy_policy, cfg=toy_cfg, **TOY)
    assert [t["case"] for t in r["table"]] == ["training", "x_axis", "y_axis", "moving"]
    r = E.group_size_scaling(tmp_path / "s", [8, 16], policy=toy_policy, cfg=toy_cfg, **TOY)
    assert [t["N"] for t in r["table"]] == [8, 16]
    r = E.vicsek_comparison(tmp_path / "v", [0.0, 1.0], policy=toy_policy, cfg=toy_cfg, **TOY)
    assert [(t["model"], t["w"]) for t in r["table"]] == [("PS", None), ("vicsek", 0.0), ("vicsek", 1.0)]
    for d, name in (("n", "noise"), ("t", "targets"), ("s", "scale"), ("v", "vicsek")):
        _files(tmp_path / d, "per_seed.csv", "table.csv", "summary.json", f"{name}_sweep.png",
               f"{name}_timeseries.png")


def test_dqn_comparison(tmp_path, toy_cfg, toy_policy):
    res = E.dqn_comparison(tmp_path / "d", policy=toy_policy, cfg=toy_cfg, episodes=2, train_steps=30,
                           dqn_options={"warmup": 32, "batch_size": 16}, backend="interface", **TOY)
    assert res["dqn"]["n_params"] == 5775 and res["ps"]["n_params"] == 135
    assert [t["model"] for t in res["table"]] == ["DQN", "PS (same budget)", "PS (given policy)"]
    _files(tmp_path / "d", "dqn.json", "dqn_log.csv", "dqn_learning.png", "table.csv")


def test_out_dir_protection(tmp_path, toy_cfg, toy_policy):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(E.ExperimentError, match="not empty"):
        E.noise_robustness(out, [0], policy=toy_policy, cfg=toy_cfg, figures=False, **TOY)
    E.noise_robustness(out, [0], policy=toy_policy, cfg=toy_cfg, force=True, figures=False, **TOY)
    assert (out / "keep.txt").read_text() == "x"


def test_cli_runs_and_prints_json(tmp_path, capsys):
    rc = main(["experiment", "vicsek", "--no-ps", "--w", "0", "1", "--n", "8", "--seeds", "1", "--steps", "20",
               "--no-progress", "--json", "--out", str(tmp_path / "v")])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["experiment"] == "vicsek" and len(data["table"]) == 2


@pytest.mark.parametrize("argv", [
    ["experiment", "nosuch", "--out", "X"],
    ["experiment", "noise", "--sigmas", "-1", "--out", "X"],
    ["experiment", "noise", "--seeds", "0", "--out", "X"],
    ["experiment", "weights", "--pairs", "1,0", "--out", "X"],
    ["experiment", "granularity", "--m", "4", "--out", "X"],
    ["experiment", "vicsek", "--no-ps", "--w", "2", "--out", "X"],
    ["experiment", "dqn", "--discount", "1.5", "--out", "X"],
    ["experiment", "noise", "--policy", "does/not/exist.json", "--out", "X"],
    ["experiment", "targets", "--policy", "P", "--moving-velocity", "2", "0", "--out", "X"],
])
def test_cli_bad_input_exits_2_with_one_line(argv, tmp_path, capsys):
    argv = [str(tmp_path / a) if a in ("X", "P") else a for a in argv]
    if "P" in [a.rsplit("/", 1)[-1] for a in argv]:
        Policy(target_seeking_H()).save(tmp_path / "P")
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(argv))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pssim: error:") and "\n" not in err
    assert not (tmp_path / "X").exists()  # nothing created on bad input


def test_aggregate_rows_skips_missing():
    rows = [{"a": 1, "x": 1.0}, {"a": 1, "x": None}, {"a": 2, "x": 3.0}, {"a": 2, "x": 5.0}]
    t = E.aggregate_rows(rows, ["a"], ["x"])
    assert t[0]["x"] == 1.0 and t[0]["n"] == 2 and t[1]["x"] == 4.0 and np.isclose(t[1]["x_std"], 1.0)
