"""The paper's other experiments (issue 9, item 4): policy sets, the moving-speed sweep, DQN
runs, distributions over runs, and claims that can fail; the plan end to end at a tiny scale."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from evaluation.experiments.common import ExperimentError, resolve_policies
from evaluation.reproduce.claims import _binom_two_sided, _spearman, experiment_claims
from evaluation.reproduce.experiments import ORDER, ExperimentsError, load_plan, setting_distributions
from pssim.cli import main
from pssim.policy import Policy

TINY_PLAN = """
[evaluation]
seeds = 2
first_seed = 1000
steps = 150
[granularity]
m = [5]
runs = 2
episodes = 1
train_steps = 100
[weights]
pairs = ["0.9:0.1"]
runs = 2
episodes = 1
train_steps = 100
[noise]
sigmas = [0, 30]
[targets]
distance = 4243.0
direction = [1.0, -1.0]
moving_speeds = [0.1, 0.2828]
[scale]
sizes = [20, 50]
[queue]
w = [0.0]
[dqn]
runs = 2
episodes = 1
train_steps = 100
"""


def _policies(folder: Path, n: int = 3, m: int = 15) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(n):
        Policy(1.0 + rng.random((9, m)) * 5, k=7, dtheta_deg=70 / (m - 1), theta_th_deg=10.0).save(
            folder / f"run_{2 * i + 1:03d}.json")
    return folder


# -- policy sets ---------------------------------------------------------------------------------
def test_a_policy_folder_is_a_set_numbered_by_its_file_names(tmp_path):
    pols = resolve_policies(_policies(tmp_path / "p"))
    assert [r for r, _ in pols] == [1, 3, 5]
    assert all(isinstance(p, Policy) for _, p in pols)
    one = resolve_policies(tmp_path / "p" / "run_003.json")
    assert [r for r, _ in one] == [None]


def test_bad_policy_sets_get_one_line(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ExperimentError, match="no policy files"):
        resolve_policies(tmp_path / "empty")
    mixed = _policies(tmp_path / "mixed", 1, 15)
    Policy(np.ones((9, 5)), k=7, dtheta_deg=17.5, theta_th_deg=10.0).save(mixed / "run_009.json")
    with pytest.raises(ExperimentError, match="differ in"):
        resolve_policies(mixed)


def test_the_cli_rejects_an_empty_policy_folder_in_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc = main(["experiment", "noise", "--policy", str(tmp_path / "empty"), "--out", str(tmp_path / "o"),
               "--seeds", "1", "--steps", "50", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no policy files" in err[0]
    assert not (tmp_path / "o").exists()


def test_moving_speeds_must_stay_below_the_agents_speed(tmp_path):
    from evaluation.experiments import target_generalization

    with pytest.raises(ExperimentError, match="slower than the agents"):
        target_generalization(tmp_path / "o", moving_speeds=[0.5, 1.0], seeds=1, steps=10)
    with pytest.raises(ExperimentError, match=">= 0"):
        target_generalization(tmp_path / "o", moving_speeds=[-0.1], seeds=1, steps=10)
    assert not (tmp_path / "o").exists()


def test_dqn_runs_are_independent_and_run_zero_is_unchanged():
    from pssim.baselines.dqn import DQNConfig, train_dqn
    from pssim.config import load_preset

    cfg = load_preset("quick")
    scen = cfg.scenario.replace(N=10) if hasattr(cfg.scenario, "replace") else cfg.scenario
    base = DQNConfig(episodes=1, steps=40, warmup=10, batch_size=8)
    c0, _ = train_dqn(scen, cfg.agent, base)
    c0b, _ = train_dqn(scen, cfg.agent, base.replace(run=0))
    c1, _ = train_dqn(scen, cfg.agent, base.replace(run=1))
    assert np.array_equal(c0.q_table(), c0b.q_table())
    assert not np.array_equal(c0.q_table(), c1.q_table())


# -- distributions over runs -----------------------------------------------------------------------
def _rows(values: dict[int, list[float]], key="m", key_value="5", figure="elongation_peak"):
    return [{key: key_value, "run": str(r), "seed": str(1000 + i), figure: str(v), "entropy": str(0.1 * r)}
            for r, vs in values.items() for i, v in enumerate(vs)]


def test_each_run_counts_once_through_the_median_of_its_seeds():
    # run 0 has many seeds: pooling rows would let it dominate, the run median does not
    rows = _rows({0: [1.0] * 9 + [100.0], 1: [5.0, 5.0], 2: [7.0, 9.0]})
    (s,) = setting_distributions(rows, ["m"])
    assert s["runs"] == 3 and s["rollouts"] == 14
    assert s["elongation_peak"]["median"] == pytest.approx(5.0)  # run medians 1, 5, 8
    assert s["elongation_peak"]["n"] == 3
    assert s["entropy"]["median"] == pytest.approx(0.1)
    assert s["m"] == 5.0


def test_rows_without_a_run_take_their_seeds_as_units():
    rows = [{"model": "seeker", "seed": "1", "success": "True"}, {"model": "seeker", "seed": "2", "success": "False"},
            {"model": "seeker", "seed": "3", "success": "True"}]
    (s,) = setting_distributions(rows, ["model"])
    assert s["runs"] == 3 and s["success"]["median"] == 1.0 and s["success"]["lo"] < 1.0


def test_helpers():
    assert _spearman([0, 1, 2, 3], [4.0, 3.0, 2.0, 1.0]) == pytest.approx(-1.0)
    assert _binom_two_sided(5, 10) == pytest.approx(1.0)
    assert _binom_two_sided(0, 10) == pytest.approx(2 / 1024)
    assert _binom_two_sided(0, 0) is None


# -- claims that can fail ------------------------------------------------------------------------------
def _d(median, lo=None, hi=None, n=8):
    lo = median if lo is None else lo
    hi = median if hi is None else hi
    return {"median": median, "lo": lo, "hi": hi, "ci_lo": lo, "ci_hi": hi, "n": n}


def _targets(peak_by_speed: dict[float, float], steady=6.5, success=1.0):
    settings = [{"case": c, "runs": 30, "elongation_steady": _d(steady), "elongation_peak": _d(8.0),
                 "success": _d(success), "polarization_steady_mean": _d(0.99)} for c in ("x_axis", "y_axis")]
    settings += [{"case": f"moving {s:.3g}", "runs": 30, "elongation_peak": _d(v),
                  "polarization_steady_mean": _d(0.97)} for s, v in peak_by_speed.items()]
    return {"experiments": {"targets": {"scale": {"eval_seeds": [1], "eval_steps": 10}, "settings": settings}}}


def _verdicts(res, moderate=None):
    return {claim: verdict for _, claim, _, _, _, verdict in experiment_claims(res, moderate)}


def test_moving_target_claim_passes_fails_and_names_the_lost_speed():
    v = _verdicts(_targets({0.1: 4.0, 0.2828: 9.4}))
    assert v["moving target: peak elongation about 9.45"] == "reproduced"
    v = _verdicts(_targets({0.1: 4.0, 0.2828: 4.0}))
    assert v["moving target: peak elongation about 9.45"] == "not reproduced"
    v = _verdicts(_targets({0.1: 9.5, 0.2828: 4.0}))
    assert v["moving target: peak elongation about 9.45"] == "depends on a lost number"


def test_rotated_target_claims_fail_on_a_miss():
    assert _verdicts(_targets({0.2828: 9.4}))["rotated targets: steady elongation about 6.5"] == "reproduced"
    v = _verdicts(_targets({0.2828: 9.4}, steady=1.4, success=0.0))
    assert v["rotated targets: steady elongation about 6.5"] == "not reproduced"
    assert v["rotated targets: 100% success"] == "not reproduced"


def _granularity(coarse_pol, coarse_peak, fine_entropy):
    return {"experiments": {"granularity": {
        "scale": {"runs": 8, "episodes": 1000, "train_steps": 10000, "eval_seeds": [1]},
        "settings": [{"m": 5.0, "runs": 8, "polarization_mean": _d(coarse_pol), "elongation_peak": _d(coarse_peak),
                      "entropy": _d(0.5)},
                     {"m": 35.0, "runs": 8, "polarization_mean": _d(0.9), "elongation_peak": _d(5.0),
                      "entropy": _d(fine_entropy)}]}}}


def test_a_contrast_claim_needs_the_drop_against_the_moderate_setting():
    moderate = {"polarization_mean": {"median": 0.95}, "elongation_peak": {"median": 8.0}}
    v = _verdicts(_granularity(0.56, 3.43, 2.22), moderate)
    assert v["coarse m: average alignment drops to 0.56"] == "reproduced"
    assert v["coarse m: peak elongation only 3.43"] == "reproduced"
    assert v["fine m: strategy entropy 2.22"] == "reproduced"
    assert v["moderate m has the highest alignment (0.95) and the largest elongation (7.92)"] == "reproduced"
    # the same coarse value, but the moderate setting is no better: no drop, not reproduced
    flat = {"polarization_mean": {"median": 0.57}, "elongation_peak": {"median": 3.0}}
    v = _verdicts(_granularity(0.56, 3.43, 2.22), flat)
    assert v["coarse m: average alignment drops to 0.56"] == "not reproduced"
    assert v["moderate m has the highest alignment (0.95) and the largest elongation (7.92)"] == "not reproduced"
    assert _verdicts(_granularity(0.56, 3.43, 0.9), moderate)["fine m: strategy entropy 2.22"] == "not reproduced"


def _weights(pol, peak, tp=(1.0, 1.0), success=(1.0, 1.0)):
    pairs = ((0.9, 0.1), (1.0, 0.0))
    return {"experiments": {"weights": {
        "scale": {"runs": 8, "episodes": 1000, "train_steps": 10000, "eval_seeds": [1]},
        "settings": [{"w_d": a, "w_o": b, "runs": 8, "polarization_mean": _d(pol[i]), "elongation_peak": _d(peak[i]),
                      "success": _d(success[i]), "target_priority": _d(tp[i])} for i, (a, b) in enumerate(pairs)]}}}


def test_the_weight_claims_fail_when_another_pair_wins_or_ignores_the_target():
    balanced = {"polarization_mean": {"median": 0.95}, "elongation_peak": {"median": 8.0}}
    pareto = "balanced weights maximise polarization and elongation together (Pareto-optimal)"
    drop = "distance-dominated weights: polarization drops to 0.46"
    prio = "target priority in the conflict states at every weight pair that navigates"
    v = _verdicts(_weights((0.46, 0.5), (3.0, 2.0)), balanced)
    assert v[pareto] == "reproduced" and v[drop] == "reproduced" and v[prio] == "reproduced"
    # a pair with clearly more elongation (or alignment) than the balanced one breaks the claim
    assert _verdicts(_weights((0.46, 0.5), (3.0, 9.5)), balanced)[pareto] == "not reproduced"
    assert _verdicts(_weights((0.46, 0.99), (3.0, 2.0)), balanced)[pareto] == "not reproduced"
    # 0.46 without a drop from the balanced setting is not the paper's contrast
    assert _verdicts(_weights((0.46, 0.5), (3.0, 2.0)), {"polarization_mean": {"median": 0.47},
                                                         "elongation_peak": {"median": 8.0}})[drop] == "not reproduced"
    # a navigating pair whose runs do not prioritise the target; a pair that does not navigate is left out
    assert _verdicts(_weights((0.46, 0.5), (3.0, 2.0), tp=(1.0, 0.2)), balanced)[prio] == "not reproduced"
    assert _verdicts(_weights((0.46, 0.5), (3.0, 2.0), tp=(1.0, 0.2), success=(1.0, 0.0)), balanced)[prio] == "reproduced"


def test_the_circling_handedness_test_fails_on_a_biased_sense():
    def res(ccw, n):
        return {"experiments": {"queue": {"scale": {"eval_seeds": [1], "eval_steps": 10}, "settings": [
            {"model": "PS", "w": "", "runs": 30, "elongation_peak": _d(5.0), "polarization_after_arrival": _d(0.1),
             "circling_turn_rate_abs": _d(0.01), "ring_radius": _d(100.0), "ccw_share": {"ccw": ccw, "n": n}},
            {"model": "vicsek", "w": 0.0, "runs": 1, "elongation_peak": _d(11.0)}]}}}

    key = "left- and right-handed turning equally likely (symmetry breaking)"
    assert _verdicts(res(148, 300))[key] == "reproduced"
    assert _verdicts(res(250, 300))[key] == "not reproduced"
    v = _verdicts(res(150, 300))
    assert v["weighted Vicsek stays at a low elongation, well below PS's peak"] == "not reproduced"


# -- the plan ------------------------------------------------------------------------------------------
def test_the_shipped_plan_loads_and_bad_plans_get_one_line(tmp_path):
    plan = load_plan()
    assert set(plan) - {"evaluation"} <= set(ORDER)
    assert plan["evaluation"] == {"seeds": 10, "first_seed": 1000, "steps": 10000}
    (tmp_path / "bad.toml").write_text("[evaluation]\nseeds = 1\nfirst_seed = 0\nsteps = 5\n[granularty]\n")
    with pytest.raises(ExperimentsError, match="unknown plan sections"):
        load_plan(tmp_path / "bad.toml")
    with pytest.raises(ExperimentsError, match="no such plan"):
        load_plan(tmp_path / "none.toml")


def test_the_plan_end_to_end_at_a_tiny_scale_then_the_report(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text(TINY_PLAN)
    pols = _policies(tmp_path / "policies")
    out = tmp_path / "exp"
    assert main(["reproduce", "experiments", "--out", str(out), "--plan", str(plan), "--policies", str(pols),
                 "--workers", "1", "--no-progress"]) == 0
    res = json.loads((out / "experiments.json").read_text())
    assert list(res["experiments"]) == list(ORDER)
    noise = res["experiments"]["noise"]["settings"]
    assert [s["sigma_deg"] for s in noise] == [0.0, 30.0] and all(s["runs"] == 3 for s in noise)
    assert res["experiments"]["dqn"]["learning"]["DQN"]["runs"] == 2
    assert [s["case"] for s in res["experiments"]["targets"]["settings"]][-2:] == ["moving 0.1", "moving 0.283"]
    # resume skips finished experiments: their files are untouched
    stamp = (out / "noise" / "summary.json").stat().st_mtime_ns
    assert main(["reproduce", "experiments", "--out", str(out), "--plan", str(plan), "--policies", str(pols),
                 "--workers", "1", "--no-progress", "--resume", "--only", "noise"]) == 0
    assert (out / "noise" / "summary.json").stat().st_mtime_ns == stamp
    # once everything finished, a resume only summarises: no policies needed
    assert main(["reproduce", "experiments", "--out", str(out), "--plan", str(plan), "--resume"]) == 0
    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    md = tmp_path / "R.md"
    assert main(["reproduce", "report", "--calibration", str(root / "calibration"), "--experiments", str(out),
                 "--out", str(md)]) == 0
    text = md.read_text()
    assert "## 3. The paper's other experiments" in text and "### dqn" in text
    assert "moving target: peak elongation about 9.45" in text
    # the committable form: no logs, checkpoints or HTML; every trained run's final policy
    pub = tmp_path / "pub"
    assert main(["reproduce", "publish", "--experiments", str(out), "--to", str(pub)]) == 0
    assert (pub / "experiments.json").exists() and (pub / "noise" / "table.csv").exists()
    assert sorted(p.name for p in (pub / "granularity" / "policies" / "m05").iterdir()) == ["run_000.json",
                                                                                            "run_001.json"]
    assert not list(pub.rglob("log.csv")) and not list(pub.rglob("checkpoint.json")) and not list(pub.rglob("*.html"))


def test_frozen_experiments_need_a_policy_folder(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text(TINY_PLAN)
    rc = main(["reproduce", "experiments", "--out", str(tmp_path / "o"), "--plan", str(plan), "--only", "noise"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--policies" in err[0]


def test_a_staged_protocols_learning_curves_join_without_overlap(tmp_path):
    from evaluation.reproduce.protocol import merge_learning
    from pssim.fileio import write_csv

    def block(a, b, v):
        return {"episode_from": a, "episode_to": b, "runs": 3, **{f"{k}{s}": v for k in
                ("mean_reward", "entropy", "certainty", "final_polarization") for s in ("", "_lo", "_hi")}}
    write_csv(tmp_path / "a.csv", [block(1, 10, 1.0), block(11, 20, 2.0)])
    # the later file restates episodes 11-20 (a resumed log): the earlier stage's rows are kept
    write_csv(tmp_path / "b.csv", [block(11, 20, 9.0), block(21, 30, 3.0)])
    rows = merge_learning(tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "m.csv", tmp_path / "m.png")
    assert [(r["episode_from"], r["mean_reward"]) for r in rows] == [(1, 1.0), (11, 2.0), (21, 3.0)]
    assert (tmp_path / "m.png").stat().st_size > 0


def test_publish_copies_the_small_form_and_refuses_a_folder_without_results(tmp_path, capsys):
    rc = main(["reproduce", "publish", "--protocol", str(tmp_path / "none"), "--to", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "protocol.json" in err[0]


def test_convergence_speed_is_not_read_from_a_flat_learning_curve():
    def res(ps, dqn):
        def curve(first, final, steps):
            return {"first": first, "final": final, "rises": final >= 1.05 * first, "agent_steps_to_90pct": steps}
        return {"experiments": {"dqn": {
            "scale": {"runs": 8, "episodes": 20, "train_steps": 10000, "eval_seeds": [1], "agent_steps_per_run": 1e7},
            "settings": [], "dqn": {"n_params": 5775}, "ps_params": 135,
            "learning": {"PS": curve(*ps), "DQN": curve(*dqn)}}}}

    key = "PS converges slightly faster than DQN (agent-steps to 90% of the final reward)"
    assert _verdicts(res((0.2, 0.4, 5e5), (0.2, 0.4, 2e6)))[key] == "reproduced"
    assert _verdicts(res((0.2, 0.4, 3e6), (0.2, 0.4, 2e6)))[key] == "not reproduced"
    assert _verdicts(res((0.38, 0.38, 5e5), (0.2, 0.4, 2e6)))[key] == "not measured"  # PS's reward is flat


def test_group_size_degradation_is_a_significant_drop():
    def res(big_lo, big_hi):
        return {"experiments": {"scale": {"scale": {"eval_seeds": [1], "eval_steps": 10}, "settings": [
            {"N": 50.0, "runs": 30, "polarization_steady_mean": _d(0.99), "elongation_steady": _d(1.5, 1.4, 1.6)},
            {"N": 200.0, "runs": 30, "polarization_steady_mean": _d(0.99),
             "elongation_steady": _d((big_lo + big_hi) / 2, big_lo, big_hi)}]}}}

    key = "steady elongation does not degrade as N grows (largest N's median CI not wholly below N = 50's)"
    assert _verdicts(res(1.35, 1.45))[key] == "reproduced"
    assert _verdicts(res(1.1, 1.3))[key] == "not reproduced"


def test_learning_curves_label_a_resumed_log_by_its_episodes(tmp_path):
    from evaluation.reproduce.protocol import learning_curves
    from pssim.fileio import write_csv

    for r in (0, 1):  # logs that start at episode 1001 (a stage resumed without its earlier logs)
        (tmp_path / f"run_{r:03d}").mkdir()
        write_csv(tmp_path / f"run_{r:03d}" / "log.csv",
                  [{"episode": 1001 + e, "mean_reward": 0.3, "entropy": 0.5, "certainty": 0.8,
                    "final_polarization": 0.1} for e in range(25)])
    rows = learning_curves(tmp_path, every=10)
    assert [(r["episode_from"], r["episode_to"]) for r in rows] == [(1001, 1010), (1011, 1020), (1021, 1025)]


def test_the_committed_results_follow_the_plan():
    """docs/results/experiments was run with plan.toml's settings and scale (no run outside it)."""
    root = Path(__file__).resolve().parents[1] / "docs" / "results" / "experiments"
    res = json.loads((root / "experiments.json").read_text())
    plan = load_plan()
    ev = plan["evaluation"]
    seeds = list(range(ev["first_seed"], ev["first_seed"] + ev["seeds"]))
    for name, exp in res["experiments"].items():
        assert exp["scale"]["eval_seeds"] == seeds and exp["scale"]["eval_steps"] == ev["steps"], name
        if name in ("granularity", "weights", "dqn"):
            p = plan[name]
            assert (exp["scale"]["runs"], exp["scale"]["episodes"], exp["scale"]["train_steps"]) == (
                p["runs"], p["episodes"], p["train_steps"]), name
    ex = res["experiments"]
    assert [s["m"] for s in ex["granularity"]["settings"]] == [float(m) for m in plan["granularity"]["m"]]
    assert [s["sigma_deg"] for s in ex["noise"]["settings"]] == [float(x) for x in plan["noise"]["sigmas"]]
    assert [s["N"] for s in ex["scale"]["settings"]] == [float(x) for x in plan["scale"]["sizes"]]
    moving = [s["case"] for s in ex["targets"]["settings"] if str(s["case"]).startswith("moving")]
    assert len(moving) == len(plan["targets"]["moving_speeds"])
    assert [s["w"] for s in ex["queue"]["settings"] if s["model"] == "vicsek"] == [float(w) for w in plan["queue"]["w"]]
    # the frozen experiments evaluated every protocol policy
    assert all(s["runs"] == 30 for s in ex["noise"]["settings"])
