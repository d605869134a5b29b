"""Each experiment end to end at toy size, the sweep runner (rows, median and 95% interval, parallel =
serial, controllers as plain data), and the experiment CLI's error handling."""

import dataclasses
import json

import numpy as np
import pytest

from evaluation import experiments as E
from pssim.cli import main
from pssim.config import load_preset
from pssim.policy import Policy, target_seeking_H



TOY = E.RunSettings(seeds=1, steps=40, progress=False)
TRAIN = E.TrainSettings(runs=1, episodes=2, train_steps=20, backend="interface")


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
    res = E.granularity_sweep(tmp_path / "g", [3, 5], cfg=toy_cfg, run=TOY, train=TRAIN)
    assert [t["m"] for t in res["table"]] == [3, 5]
    assert all(t["entropy"] is not None for t in res["table"])
    _files(tmp_path / "g", "per_seed.csv", "table.csv", "summary.json", "policies.csv",
           "granularity_sweep.png", "granularity_timeseries.png")
    assert json.loads((tmp_path / "g" / "summary.json").read_text())["scale"]["theta_max_deg"] == 35.0


def test_reward_weight_sweep(tmp_path, toy_cfg):
    res = E.reward_weight_sweep(tmp_path / "w", [(1.0, 0.0), (0.5, 0.5)], cfg=toy_cfg, run=TOY, train=TRAIN)
    assert [t["weights"] for t in res["table"]] == ["1/0", "0.5/0.5"]
    _files(tmp_path / "w", "table.csv", "weights_sweep.png")


def test_frozen_experiments(tmp_path, toy_cfg, toy_policy):
    r = E.noise_robustness(tmp_path / "n", [0, 20], policy=toy_policy, cfg=toy_cfg, run=TOY)
    assert [t["sigma_deg"] for t in r["table"]] == [0.0, 20.0]
    r = E.target_generalization(tmp_path / "t", policy=toy_policy, cfg=toy_cfg, run=TOY)
    assert [t["case"] for t in r["table"]] == ["training", "x_axis", "y_axis", "moving"]
    r = E.group_size_scaling(tmp_path / "s", [8, 16], policy=toy_policy, cfg=toy_cfg, run=TOY)
    assert [t["N"] for t in r["table"]] == [8, 16]
    r = E.vicsek_comparison(tmp_path / "v", [0.0, 1.0], policy=toy_policy, cfg=toy_cfg, run=TOY)
    assert [(t["model"], t["w"]) for t in r["table"]] == [("PS", None), ("vicsek", 0.0), ("vicsek", 1.0)]
    for d, name in (("n", "noise"), ("t", "targets"), ("s", "scale"), ("v", "vicsek")):
        _files(tmp_path / d, "per_seed.csv", "table.csv", "summary.json", f"{name}_sweep.png",
               f"{name}_timeseries.png")


def test_queue_comparison(tmp_path, toy_cfg, toy_policy):
    r = E.queue_comparison(tmp_path / "q", [0.0, 1.0], policy=toy_policy, cfg=toy_cfg, run=TOY)
    assert [(t["model"], t["w"]) for t in r["table"]] == [("PS", None), ("seeker", None), ("vicsek", 0.0),
                                                          ("vicsek", 1.0)]
    for k in ("longitudinal_order_steady", "longitudinal_order_mean", "elongation_steady", "elongation_peak"):
        assert all(t[k] is not None and t[k + "_lo"] <= t[k] <= t[k + "_hi"] for t in r["table"]), k
    assert r["seeker"]["theta_max_deg"] == 35.0 and r["scale"]["N"] == 8
    _files(tmp_path / "q", "per_seed.csv", "table.csv", "summary.json", "queue_sweep.png", "queue_timeseries.png",
           "queue_order_timeseries.png", "report.html")
    assert "queue" in E.RUNNERS


def test_dqn_comparison(tmp_path, toy_cfg, toy_policy):
    res = E.dqn_comparison(tmp_path / "d", policy=toy_policy, cfg=toy_cfg, dqn_options={"warmup": 32, "batch_size": 16},
                           run=TOY, train=E.TrainSettings(runs=1, episodes=2, train_steps=30, backend="interface"))
    assert res["dqn"]["n_params"] == 5775 and res["ps"]["n_params"] == 135
    assert [t["model"] for t in res["table"]] == ["DQN", "PS (same budget)", "PS (given policy)"]
    _files(tmp_path / "d", "dqn.json", "dqn_log.csv", "dqn_learning.png", "table.csv")


def test_out_dir_protection(tmp_path, toy_cfg, toy_policy):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(E.ExperimentError, match="not empty"):
        E.noise_robustness(out, [0], policy=toy_policy, cfg=toy_cfg, run=dataclasses.replace(TOY, figures=False))
    E.noise_robustness(out, [0], policy=toy_policy, cfg=toy_cfg, run=dataclasses.replace(TOY, force=True, figures=False))
    assert (out / "keep.txt").read_text() == "x"


def test_cli_runs_and_prints_json(tmp_path, capsys):
    rc = main(["experiment", "vicsek", "--no-ps", "--w", "0", "1", "--n", "8", "--seeds", "1", "--steps", "20",
               "--no-progress", "--json", "--out", str(tmp_path / "v")])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["experiment"] == "vicsek" and len(data["table"]) == 2
    rc = main(["experiment", "vicsek", "--no-ps", "--w", "0.5", "--n", "8", "--seeds", "2", "--steps", "20",
               "--no-progress", "--out", str(tmp_path / "t")])
    text = capsys.readouterr().out
    assert rc == 0 and text.startswith("experiment vicsek -> ") and "vicsek_sweep.png" in text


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
    ["experiment", "queue", "--w", "2", "--out", "X"],
    ["experiment", "queue", "--w", "nan", "--out", "X"],
    ["experiment", "queue", "--seeker-theta-max", "0", "--out", "X"],
    ["experiment", "queue", "--policy", "does/not/exist.json", "--out", "X"],
    ["experiment", "queue", "--steps", "0", "--out", "X"],
    ["experiment", "queue", "--n", "5", "--out", "X"],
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


@pytest.mark.parametrize("kind, fields, match", [
    (E.RunSettings, {"seeds": 0}, "seeds must be >= 1"),
    (E.RunSettings, {"seeds": []}, "no evaluation seeds"),
    (E.RunSettings, {"seeds": "3"}, "seeds must be a count"),
    (E.RunSettings, {"seeds": [1, 2.5]}, "each seed must be an integer"),
    (E.RunSettings, {"steps": 0}, "steps must be an integer >= 1"),
    (E.RunSettings, {"workers": 0}, "workers must be an integer >= 1"),
    (E.RunSettings, {"N": 8.5}, "N must be an integer"),
    (E.RunSettings, {"scheduler": 3}, "scheduler must be an address"),
    (E.RunSettings, {"progress": "no"}, "progress must be True or False"),
    (E.TrainSettings, {"runs": 0}, "runs must be an integer >= 1"),
    (E.TrainSettings, {"episodes": 1.5}, "episodes must be an integer >= 1"),
    (E.TrainSettings, {"backend": "gpu"}, "backend must be one of kernel, interface"),
])
def test_settings_are_checked_when_made(kind, fields, match):
    with pytest.raises(E.ExperimentError, match=match):
        kind(**fields)


def test_settings_are_frozen_and_keywords_lay_over_them():
    from evaluation.experiments.settings import settings_from

    run = E.RunSettings(seeds=[5, np.int64(7)], steps=np.int64(30))
    assert run.seeds == (5, 7) and type(run.steps) is int and run.seed_list == [5, 7]
    assert E.RunSettings(seeds=2, first_seed=10).seed_list == [10, 11]
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.steps = 10
    got, train = settings_from("f", {"steps": 9, "episodes": 4}, run, E.RunSettings(), None, E.TrainSettings(runs=1))
    assert (got.seeds, got.steps, train.runs, train.episodes) == ((5, 7), 9, 1, 4)
    assert settings_from("f", {}, None, E.RunSettings(seeds=10), None)[0].seeds == 10  # the caller's default
    with pytest.raises(TypeError, match=r"f\(\) got an unexpected keyword argument 'episodes'"):
        settings_from("f", {"episodes": 4}, None, E.RunSettings())  # no training fields without a train default
    with pytest.raises(E.ExperimentError, match="run= takes a RunSettings"):
        settings_from("f", {}, E.TrainSettings(), E.RunSettings())


def test_evaluate_policy_checks_its_run_options_before_any_rollout(tmp_path, toy_cfg, toy_policy):
    from evaluation.evaluate import EvaluationError, evaluate_policy

    args = (toy_policy, toy_cfg.scenario)
    for seeds, steps, opts, match in ((0, 10, {}, "seeds must be >= 1"), (1, 0, {}, "steps must be"),
                                      (1, 10, {"workers": 0}, "workers must be"),
                                      (1, 10, {"figures": "yes"}, "figures must be True or False")):
        with pytest.raises(EvaluationError, match=match):
            evaluate_policy(*args, seeds, steps, tmp_path / "e", **opts)
    for bad in ({"N": 8}, {"episodes": 3}):
        with pytest.raises(TypeError, match=f"unexpected keyword argument '{next(iter(bad))}'"):
            evaluate_policy(*args, 1, 10, tmp_path / "e", **bad)
    assert not (tmp_path / "e").exists()


def test_scale_refuses_an_evaluation_n(tmp_path, toy_policy):
    with pytest.raises(E.ExperimentError, match="sweeps N"):
        E.group_size_scaling(tmp_path / "s", [8], policy=toy_policy, run=E.RunSettings(N=8))
    assert not (tmp_path / "s").exists()


def test_aggregate_rows_median_and_95_interval_not_mean_or_best():
    rows = [{"a": 1, "x": v} for v in (1.0, 2.0, 3.0, 100.0)] + [{"a": 1, "x": None}, {"a": 1, "x": float("nan")}]
    rows += [{"a": 2, "x": 3.0}, {"a": 2, "x": 5.0}]
    t = E.aggregate_rows(rows, ["a"], ["x"])
    assert [r["a"] for r in t] == [1, 2] and t[0]["n"] == 6 and t[1]["n"] == 2
    assert t[0]["x"] == 2.5  # the median: not the mean (26.5), not the best run
    lo, hi = np.percentile([1.0, 2.0, 3.0, 100.0], [2.5, 97.5])
    assert (t[0]["x_lo"], t[0]["x_hi"]) == (lo, hi) and 1.0 < lo < 2.0 and 3.0 < hi < 100.0
    assert t[1]["x"] == 4.0 and t[1]["x_lo"] == pytest.approx(3.05) and t[1]["x_hi"] == pytest.approx(4.95)


def test_aggregate_rows_rates_and_missing_metrics():
    rows = [{"k": "a", "ok": True, "y": None}, {"k": "a", "ok": False, "y": None}, {"k": "a", "ok": True, "y": None}]
    t = E.aggregate_rows(rows, ["k"], ["ok", "y"])[0]
    assert t["ok_rate"] == pytest.approx(2 / 3) and t["ok"] == 1.0
    assert t["y"] is None and t["y_lo"] is None and "y_rate" not in t


def test_batch_run_rows_are_the_rollouts_of_each_case_and_seed(toy_cfg, toy_policy):
    from evaluation.experiments.sweep import Case
    from pssim.kinematic import KinematicWorld
    from pssim.rollout import rollout

    scen = toy_cfg.scenario
    cases = [Case({"sigma_deg": 0.0}, toy_policy, scen, 0.0, "a"), Case({"sigma_deg": 20.0}, toy_policy, scen, 20.0, "b")]
    rows, groups = E.batch_run(cases, [5, 6], 30, progress=False)
    assert [(r["sigma_deg"], r["seed"]) for r in rows] == [(0.0, 5), (0.0, 6), (20.0, 5), (20.0, 6)]
    assert [len(g) for g in groups] == [2, 2]
    direct = rollout(KinematicWorld(scen), toy_policy, 30, 6, sigma_deg=20.0).summary()
    assert all(rows[3][k] == direct[k] for k in E.METRICS)
    assert rows[0]["elongation_steady"] != rows[2]["elongation_steady"]  # noise reached the rollout


def test_controllers_cross_processes_as_plain_data(toy_cfg, toy_policy):
    import pickle

    from evaluation.experiments.sweep import build_controller, controller_spec
    from pssim.baselines.dqn import MLP, DQNController
    from pssim.baselines.vicsek import VicsekController
    from pssim.kinematic import KinematicWorld

    obs = KinematicWorld(toy_cfg.scenario).reset(3)
    ctrls = [toy_policy, VicsekController(w=0.3, k=3, noise_width_deg=15.0, theta_max_deg=20.0, form="additive"),
             DQNController(MLP((9, 8, 15), np.random.default_rng(0)), k=3, mode="softmax", temperature=0.5)]
    for c in ctrls:
        spec = controller_spec(c)
        back = build_controller(json.loads(json.dumps(spec)))  # plain JSON data, no pickled objects
        assert pickle.loads(pickle.dumps(spec)) == spec
        if isinstance(c, Policy):
            assert np.array_equal(back.H, c.H) and back.k == c.k
            continue
        t1, s1, a1 = c.decide(obs, np.random.default_rng(1), None)
        t2, s2, a2 = back.decide(obs, np.random.default_rng(1), None)
        assert np.array_equal(t1, t2) and np.array_equal(s1, s2) and np.array_equal(a1, a2)


def test_parallel_workers_give_the_serial_results(tmp_path, toy_cfg, toy_policy):
    kw = dict(policy=toy_policy, cfg=toy_cfg, seeds=2, steps=40, progress=False, figures=False)
    serial = E.noise_robustness(tmp_path / "s", [0, 20], workers=1, **kw)
    par = E.noise_robustness(tmp_path / "p", [0, 20], workers=2, **kw)
    assert (tmp_path / "s" / "per_seed.csv").read_text() == (tmp_path / "p" / "per_seed.csv").read_text()
    assert serial["table"] == par["table"]


def test_table_is_the_distribution_over_seeds(tmp_path, toy_cfg, toy_policy):
    import csv

    res = E.noise_robustness(tmp_path / "n", [0, 30], policy=toy_policy, cfg=toy_cfg, seeds=3, steps=60,
                             progress=False, figures=False)
    with open(tmp_path / "n" / "per_seed.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and [int(r["seed"]) for r in rows] == [1000, 1001, 1002] * 2
    for t in res["table"]:
        vals = [float(r["elongation_steady"]) for r in rows if float(r["sigma_deg"]) == t["sigma_deg"]]
        assert t["n"] == 3 and t["elongation_steady"] == pytest.approx(np.median(vals))
        assert min(vals) <= t["elongation_steady_lo"] <= t["elongation_steady"] <= t["elongation_steady_hi"] <= max(vals)
    with open(tmp_path / "n" / "table.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert {"elongation_steady", "elongation_steady_lo", "elongation_steady_hi", "success_rate"} <= set(header)
    summary = json.loads((tmp_path / "n" / "summary.json").read_text())
    assert "median" in summary["statistic"] and summary["scale"]["eval_seeds"] == [1000, 1001, 1002]
    text = E.format_summary(summary, "OUT")
    assert text.startswith("experiment noise -> OUT") and "elo steady" in text and "[" in text


def test_force_reruns_into_its_own_folder(tmp_path, toy_cfg, toy_policy):
    kw = dict(policy=toy_policy, cfg=toy_cfg, run=TOY)
    E.noise_robustness(tmp_path / "o", [0, 10], **kw)
    with pytest.raises(E.ExperimentError, match="not empty"):
        E.noise_robustness(tmp_path / "o", [0], **kw)
    res = E.noise_robustness(tmp_path / "o", [0], force=True, **kw)  # a keyword laid over run
    assert len(res["table"]) == 1
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["table"] == res["table"]


def test_cli_passes_the_scheduler_to_the_runner(tmp_path, monkeypatch, capsys):
    from evaluation.experiments import sweep
    from pssim import runner

    seen = []

    def spy(fn, jobs, **kw):
        seen.append(kw.get("scheduler"))
        return runner.run_jobs(fn, jobs, **{**kw, "scheduler": None})

    monkeypatch.setattr(sweep, "run_jobs", spy)
    rc = main(["experiment", "vicsek", "--no-ps", "--w", "0", "--noise-width", "25", "--n", "8", "--seeds", "1",
               "--steps", "10", "--no-progress", "--json", "--scheduler", "tcp://example:8786",
               "--out", str(tmp_path / "v")])
    assert rc == 0 and seen == ["tcp://example:8786"]
    data = json.loads(capsys.readouterr().out)
    assert data["vicsek"]["noise_width_deg"] == 25.0
