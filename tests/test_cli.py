"""The command line: results, --json, and one-line errors with exit status 2 for bad input."""
import json
import subprocess
import sys

import pytest

from pssim.cli import main
from pssim.policy import Policy


def run(*args):
    return subprocess.run([sys.executable, "-m", "pssim", *args], capture_output=True, text=True, timeout=300)


def assert_clean_error(proc, needle):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_inspect_json(tmp_path, seeking_policy):
    p = seeking_policy.save(tmp_path / "p.json")
    proc = run("inspect", str(p), "--json", "--heatmap", str(tmp_path / "h.png"))
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["conflicts"] == {"2": "target", "6": "target"}
    assert len(info["probabilities"]) == 9 and (tmp_path / "h.png").stat().st_size > 1000
    text = run("inspect", str(p)).stdout
    assert "neighbours right / target left" in text and "average entropy" in text


def test_evaluate_writes_files(tmp_path, seeking_policy):
    p = seeking_policy.save(tmp_path / "p.json")
    out = tmp_path / "ev"
    rc = main(["evaluate", "--policy", str(p), "--seeds", "2", "--steps", "600", "--n", "10", "--r0", "50",
               "--target", "200", "200", "--out", str(out), "--no-progress", "--json"])
    assert rc == 0
    for f in ("timeseries.csv", "per_seed.csv", "summary.json", "polarization_elongation.png", "trajectories.png"):
        assert (out / f).exists(), f
    s = json.loads((out / "summary.json").read_text())
    assert s["success_rate"] == 1.0 and s["n_seeds"] == 2


def test_train_cli(tmp_path):
    out = tmp_path / "tr"
    proc = run("train", "--preset", "paper", "--runs", "1", "--episodes", "2", "--n", "10", "--steps", "50",
               "--out", str(out), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["runs"] == 1 and (out / "run_000" / "policy.json").exists()
    assert (out / "training.png").stat().st_size > 1000
    assert_clean_error(run("train", "--runs", "1", "--episodes", "2", "--n", "10", "--steps", "50", "--out", str(out)),
                       "exists and is not empty")


@pytest.mark.parametrize("args,needle", [
    (["train", "--preset", "nope", "--out", "X"], "unknown preset"),
    (["train", "--m", "14", "--out", "X"], "odd"),
    (["train", "--k", "20", "--n", "10", "--out", "X"], "smaller than"),
    (["train", "--episodes", "0", "--out", "X"], "--episodes"),
    (["evaluate", "--policy", "missing.json", "--out", "X"], "does not exist"),
    (["inspect", "missing.json"], "does not exist"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input(tmp_path, args, needle):
    args = [str(tmp_path / a) if a in ("X", "missing.json") else a for a in args]
    assert_clean_error(run(*args), needle)


def test_bad_policy_file(tmp_path):
    d = Policy.uniform().to_dict()
    d["H"] = d["H"][:5]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    assert_clean_error(run("inspect", str(bad)), "9 rows")
    out = tmp_path / "ev"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert_clean_error(run("evaluate", "--policy", str(bad), "--out", str(out)), "9 rows")
    good = Policy.uniform().save(tmp_path / "good.json")
    assert_clean_error(run("evaluate", "--policy", str(good), "--out", str(out)), "not empty")
    assert (out / "keep.txt").read_text() == "mine"


def test_rank_training_snapshots(tmp_path):
    out = tmp_path / "tr"
    assert main(["train", "--runs", "1", "--episodes", "2", "--snapshots", "1", "--n", "10", "--steps", "60",
                 "--out", str(out), "--no-progress"]) == 0
    rk = tmp_path / "rk"
    assert main(["rank", str(out), "--seeds", "1", "--n", "10", "--steps", "60", "--out", str(rk),
                 "--no-progress", "--json"]) == 0
    res = json.loads((rk / "ranking.json").read_text())
    assert [r["rank"] for r in res["ranking"]] == [1, 2]
    assert {r["policy"] for r in res["ranking"]} == {"run_000/snapshots/policy_ep000001.json", "run_000/policy.json"}
    assert_clean_error(run("rank", str(tmp_path), "--out", str(tmp_path / "x")), "not a pssim training folder")


def test_bench_quick_json():
    proc = run("bench", "--quick", "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert [k["N"] for k in res["kernel"]] == [20, 50]
    assert all(k["train_agent_steps_per_s"] > 0 for k in res["kernel"])
    assert res["reference"][0]["kernel_train_over_reference"] > 1
    assert [r["N"] for r in res["scaling"]] == [100, 1000, 10_000]
    assert 0 < res["memory"]["peak_rss_mib_process"] < 1000
    assert set(res["perception_draws"]["share_of_episode"]) == {
        "slots: loss and bearing (N k words per step)", "target (N words per step)"}
    assert all(v > 0 for v in res["perception_draws"]["share_of_episode"].values())
    ps = res["perception_sensing"]
    assert ps["same_trajectory"] is True  # the premise of pricing sensing apart from motion
    assert set(ps["ns_per_agent_step"]) == set(res["perception"]["train_cost"])
    from pssim.fast.cknn import set_isa

    assert res["machine"]["knn_isa"] == set_isa()  # which compiled kNN the figures come from


def test_the_large_swarm_bench_measures_a_fresh_process_per_size():
    from pssim.bench import large_swarm_rates

    rows = large_swarm_rates((2_000, 4_000), lambda N: 3)
    assert [r["N"] for r in rows] == [2_000, 4_000] and all("error" not in r for r in rows)
    # timings are not asserted (a shared machine can make a 3-step marginal cost come out <= 0)
    assert all({"step_s", "agent_steps_per_s", "one_step_episode_s"} <= set(r) and r["peak_rss_mib"] > 10 for r in rows)


@pytest.mark.slow  # 11 s: a local dask cluster (CI's budget); the runner's dask path runs in
# tests/test_training.py::test_dask_scheduler_matches_local_processes
def test_evaluate_on_a_local_dask_cluster(tmp_path, seeking_policy):
    p = seeking_policy.save(tmp_path / "p.json")
    outs = []
    for name, extra in (("serial", []), ("dask", ["--scheduler", "local", "--workers", "2"])):
        out = tmp_path / name
        assert main(["evaluate", "--policy", str(p), "--seeds", "2", "--steps", "200", "--n", "10",
                     "--out", str(out), "--no-progress", *extra]) == 0
        outs.append((out / "timeseries.csv").read_text())
    assert outs[0] == outs[1]
    assert_clean_error(run("evaluate", "--policy", str(p), "--seeds", "1", "--steps", "10", "--n", "10",
                           "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:1"), "dask scheduler")


TINY_TRAIN = ["--runs", "1", "--episodes", "2", "--n", "10", "--steps", "50", "--seed", "4", "--snapshots", "1"]


@pytest.mark.slow  # 15 s: two trainings through a subprocess (CI's budget); resuming with the folder's
# config runs in tests/test_training_safety.py and the fuzzer's resume cases
def test_resume_reads_the_folders_own_config(tmp_path):
    """`pssim train --resume --out D` continues D's config, not the paper preset's."""
    out = tmp_path / "tr"
    assert main(["train", *TINY_TRAIN, "--out", str(out), "--no-progress"]) == 0
    proc = run("train", "--resume", "--out", str(out), "--no-progress", "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert (s["runs"], s["episodes"], s["N"], s["steps_per_episode"]) == (1, 2, 10, 50)
    proc = run("train", "--resume", "--episodes", "3", "--out", str(out), "--no-progress", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "run_000" / "policy.json").read_text())["provenance"]["episodes"] == 3
    assert json.loads((out / "run_000" / "checkpoint.json").read_text())["episodes_done"] == 3
    # the original command repeated with --resume is fine too
    assert main(["train", *TINY_TRAIN, "--episodes", "3", "--out", str(out), "--no-progress", "--resume"]) == 0
    assert_clean_error(run("train", "--resume", "--m", "9", "--out", str(out)),
                       f"--m 9 contradicts {out / 'config.toml'} (m = 15)")
    assert_clean_error(run("train", "--resume", "--preset", "quick", "--out", str(out)), "--preset quick")
    assert_clean_error(run("train", "--resume", "--episodes", "1", "--out", str(out)), "--episodes 1 is fewer")
    assert json.loads((out / "run_000" / "policy.json").read_text())["provenance"]["episodes"] == 3


@pytest.mark.parametrize("cmd", ["evaluate", "rank"])
@pytest.mark.parametrize("opt", [["--m", "9"], ["--k", "3"], ["--dtheta", "2"], ["--eta", "0.1"], ["--gamma", "0.1"],
                                 ["--w-d", "1"], ["--w-o", "0"], ["--theta-max", "20"], ["--theta-th", "5"],
                                 ["--reward-aggregation", "mean"]])
def test_frozen_policy_commands_refuse_agent_options(tmp_path, cmd, opt):
    first = ["--policy", str(Policy.uniform().save(tmp_path / "p.json"))] if cmd == "evaluate" else [str(tmp_path)]
    assert_clean_error(run(cmd, *first, *opt, "--out", str(tmp_path / "x")), f"{opt[0]} does not apply to {cmd}")
    assert not (tmp_path / "x").exists()


def test_rank_applies_sigma(tmp_path):
    out = tmp_path / "tr"
    assert main(["train", *TINY_TRAIN, "--out", str(out), "--no-progress"]) == 0
    res = {}
    for sigma in ("0", "40"):
        rk = tmp_path / f"rk{sigma}"
        assert main(["rank", str(out), "--seeds", "1", "--n", "10", "--steps", "300", "--sigma", sigma,
                     "--out", str(rk), "--no-progress", "--json"]) == 0
        res[sigma] = json.loads((rk / "ranking.json").read_text())
    assert res["40"]["sigma_deg"] == 40.0 and res["0"]["sigma_deg"] == 0.0
    fig = lambda r: sorted((x["policy"], x["polarization_steady"]) for x in r["ranking"])  # noqa: E731
    assert fig(res["0"]) != fig(res["40"])


def test_presets_list_and_print_validate_epuck():
    proc = run("presets")
    assert proc.returncode == 0 and "validate_epuck" in proc.stdout.split()
    text = run("presets", "validate_epuck").stdout
    assert "[robot]" in text and 'name = "epuck"' in text and "[physics]" in text and "N = 20" in text


def test_validate_preset_runs_and_bad_keys_fail(tmp_path):
    out = tmp_path / "val"
    proc = run("validate", "--preset", "validate_epuck", "--n", "9", "--steps", "20", "--seeds", "1",
               "--target", "0.6", "0.6", "--out", str(out), "--no-progress", "--json", "--short-run", "warn",
               "--no-calibrate", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads((out / "validation.json").read_text())
    assert rep["robot"]["name"] == "epuck" and rep["scenario"]["N"] == 9 and rep["steps"] == 20
    assert abs(rep["physics"]["timestep"] - 1 / 240) < 1e-15 and rep["scenario"]["R0"] == 0.5
    from pssim.config import load_preset
    text = (load_preset.__globals__["resources"].files("pssim.presets") / "validate_epuck.toml").read_text()
    for section, bad in (("[physics]", "bogus_gravity = 1.0"), ("[robot]", 'colour = "red"')):
        f = tmp_path / f"bad_{bad.split()[0]}.toml"
        f.write_text(text.replace(section, f"{section}\n{bad}", 1))
        assert_clean_error(run("validate", "--preset", str(f), "--n", "9", "--steps", "5", "--seeds", "1",
                               "--out", str(tmp_path / "x")), bad.split()[0])
    assert not (tmp_path / "x").exists()
