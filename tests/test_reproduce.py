"""The reproduction suite (issue 9): the target vector's score, the shipping rule, and the
calibration and protocol commands end to end at a tiny scale."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from evaluation.reproduce.calibrate import (FIRST_READING, READINGS, CalibrationError, StudyScale, aggregate,
                                            run_calibration, select_readings)
from evaluation.reproduce.protocol import distributions, median_run, run_protocol
from evaluation.reproduce.targets import BY_KEY, CAP, TARGETS, conflict_miss, score
from pssim.cli import main
from pssim.config import AgentConfig


def test_a_perfect_match_scores_zero_and_each_figure_moves_the_score():
    perfect = {f.key: (f.paper[0] if isinstance(f.paper, tuple) else f.paper) for f in TARGETS}
    assert score(perfect)["score"] == 0.0
    assert score(perfect)["n"] == len(TARGETS)
    for f in TARGETS:
        off = dict(perfect)
        base = off[f.key]
        off[f.key] = base + f.scale * 1.5 if not isinstance(f.paper, tuple) else f.paper[1] + f.scale * 1.5
        s = score(off)
        assert s["errors"][f.key] == pytest.approx(1.5)
        assert s["score"] == pytest.approx(1.5 / len(TARGETS))


def test_the_peak_counts_as_matched_anywhere_in_its_interval_and_errors_are_capped():
    f = BY_KEY["elongation_peak"]
    assert f.error(8.1) == 0.0 and f.error(7.9) == 0.0 and f.error(8.3) == 0.0
    assert f.error(7.4) == pytest.approx(0.5 / f.scale)
    assert BY_KEY["entropy"].error(100.0) == CAP
    assert BY_KEY["entropy"].error(None) is None and BY_KEY["entropy"].error(math.nan) is None
    # a missing figure is left out of the mean, not counted as zero
    assert score({"entropy": 0.44 + 0.25})["score"] == pytest.approx(1.0)
    assert score({})["score"] is None


def test_stage_filter():
    figs = {"entropy": 0.69, "fine_entropy": 2.22}
    assert score(figs, 1)["errors"] == {"entropy": pytest.approx(1.0)}
    assert score(figs, 2)["errors"] == {"fine_entropy": 0.0}


def test_conflict_miss_reads_the_papers_actions_9_and_5():
    P = np.full((9, 15), 1 / 15)
    assert conflict_miss(P) == pytest.approx(2 * (1 - 1 / 15))
    P[2] = 0
    P[2, 9] = 1.0
    P[6] = 0
    P[6, 5] = 1.0
    assert conflict_miss(P) == 0.0
    P[6] = 0
    P[6, 9] = 1.0  # the mirror action is the wrong one for state 6
    assert conflict_miss(P) == pytest.approx(1.0)


def test_median_run_is_the_lower_median_and_not_the_best():
    assert median_run({0: 0.1, 1: 0.5, 2: 0.3}) == 2
    assert median_run({0: 0.1, 1: 0.5, 2: 0.3, 3: 0.9}) == 2  # lower median of 4
    assert median_run({5: 1.0, 3: 1.0, 4: 2.0}) == 5  # ties: sorted by (score, run) -> 3, 5, 4
    with pytest.raises(CalibrationError):
        median_run({})


def test_readings_start_from_the_first_reading_and_are_valid_configs():
    AgentConfig(**FIRST_READING)  # a valid agent (the paper preset itself may move on after calibration)
    names = [r.name for r in READINGS]
    assert len(set(names)) == len(names)
    for r in READINGS:
        AgentConfig(**{**FIRST_READING, **r.agent})  # raises on an invalid reading
    with pytest.raises(CalibrationError, match="unknown reading 'nope'"):
        select_readings(["base", "nope"])


def test_aggregate_uses_one_value_per_run_for_policy_figures():
    rows = [{"run": r, "seed": s, "entropy": float(r), "certainty": 0.5, "deterministic_rows": r,
             "conflict_miss": 0.0, "state2_action": 9, "state2_p": 1.0, "state6_action": 5, "state6_p": 1.0,
             "state2_turn_deg": 10.0, "state6_turn_deg": -10.0, "polarization_aligned": 0.9 + 0.01 * s,
             "polarization_mean": 0.9, "polarization_steady_mean": 0.9, "elongation_peak": 2.0,
             "elongation_steady": 1.5, "polarization_after_arrival": None, "first_arrival": None, "success": False}
            for r in range(3) for s in range(5)]
    agg = aggregate(rows)
    assert agg["runs"] == 3 and agg["rollouts"] == 15
    assert agg["entropy"] == 1.0
    assert agg["polarization_aligned"] == pytest.approx(0.92)
    assert agg["polarization_after_arrival"] is None and agg["success_rate"] == 0.0
    d = distributions([{"entropy": 0.0}, {"entropy": 1.0}, {"entropy": 2.0}])
    assert d["entropy"]["median"] == 1.0 and d["entropy"]["lo"] == pytest.approx(0.05)


TINY = StudyScale(runs=2, episodes=2, train_steps=200, N=12, seeds=2, steps=300, workers=1)


@pytest.mark.parametrize("field, value, low", [("runs", 0, 1), ("episodes", 0, 1), ("train_steps", 0, 1), ("N", 1, 2),
                                               ("seeds", 0, 1), ("steps", 100, 101), ("workers", 0, 1),
                                               ("runs", 2.0, 1)])
def test_a_study_scale_below_its_floor_is_one_line(field, value, low):
    with pytest.raises(CalibrationError, match=f"^{field} must be an integer >= {low}, got {value!r}$"):
        StudyScale(**{field: value})
    ok = StudyScale(**{field: low if isinstance(value, int) else 2})  # the floor itself is allowed
    assert ok.eval_seeds == list(range(1000, 1000 + ok.seeds))


def test_calibration_end_to_end_tiny(tmp_path):
    s = run_calibration(tmp_path / "c", TINY, readings=["base", "sign"], top=1, progress=False)
    assert s["adopted"] in ("base", "sign")
    assert {t["reading"] for t in s["readings"]} == {"base", "sign"}
    withs2 = [t for t in s["readings"] if "stage2" in t]
    assert len(withs2) == 1 and set(withs2[0]["stage2"]) == {"coarse", "fine", "distance"}
    assert s["adopted"] == withs2[0]["reading"]  # only a reading with every figure can be adopted
    for name in ("calibration.md", "calibration.csv", "runs.csv", "calibration.json", "calibration.png"):
        assert (tmp_path / "c" / name).stat().st_size > 0
    data = json.loads((tmp_path / "c" / "calibration.json").read_text())
    assert data["scale"]["runs"] == 2 and data["scale"]["episodes"] == 2
    # the fine setting trained m = 35 policies
    pol = json.loads((tmp_path / "c" / "train" / f"{withs2[0]['reading']}__fine" / "run_000" / "policy.json").read_text())
    assert len(pol["H"][0]) == 35
    # resuming a finished study trains nothing more and gives the same table
    s2 = run_calibration(tmp_path / "c", TINY, readings=["base", "sign"], top=1, resume=True, progress=False)
    assert [t["score_all"] for t in s2["readings"]] == [t["score_all"] for t in s["readings"]]
    with pytest.raises(CalibrationError, match="not empty"):
        run_calibration(tmp_path / "c", TINY, readings=["base"], top=0, progress=False)


def test_protocol_end_to_end_tiny(tmp_path):
    s = run_protocol(tmp_path / "p", TINY, reading="sign", figures=True, progress=False)
    assert s["reading"] == "sign" and s["config"]["agent"]["distance_reward"] == "sign"
    assert len(s["per_run"]) == 2
    assert s["shipped"]["run"] == median_run({r["run"]: r["score"] for r in s["per_run"]})
    assert (tmp_path / "p" / "learning.png").stat().st_size > 0
    assert np.array(s["ecm"]["median"]).shape == (9, 15)
    import csv
    rows = list(csv.DictReader(open(tmp_path / "p" / "learning.csv")))
    assert rows and rows[0]["runs"] == "2" and rows[0]["episode_to"] == "2"
    # a resumed protocol may grow the episodes (the paper's 5000 over several sessions)
    s2 = run_protocol(tmp_path / "p", dataclasses.replace(TINY, episodes=3), reading="sign", resume=True, figures=False,
                      progress=False)
    assert s2["scale"]["episodes"] == 3
    logs = (tmp_path / "p" / "train" / "run_000" / "log.csv").read_text().splitlines()
    assert len(logs) == 1 + 3
    # the committable form: summaries, figures and every run's final H, exactly
    from evaluation.reproduce.protocol import publish
    from pssim.policy import Policy

    files = publish(tmp_path / "p", tmp_path / "pub", earlier_learning=tmp_path / "p" / "learning.csv")
    assert "protocol.json" in files and sorted((tmp_path / "pub" / "policies").iterdir())
    for r in (0, 1):
        a = Policy.load(tmp_path / "pub" / "policies" / f"run_{r:03d}.json").H
        assert np.array_equal(a, Policy.load(tmp_path / "p" / "train" / f"run_{r:03d}" / "policy.json").H)
    assert not (tmp_path / "pub" / "train").exists()
    from evaluation.reproduce.protocol import rule_policy

    ship = rule_policy(tmp_path / "pub")
    chosen = s2["shipped"]["run"]
    assert ship.provenance["selection"]["run"] == chosen and "median" in ship.provenance["selection"]["rule"]
    assert np.array_equal(ship.H, Policy.load(tmp_path / "p" / "train" / f"run_{chosen:03d}" / "policy.json").H)


def test_report_verdicts_use_the_medians_interval_and_need_a_contrast(tmp_path):
    from evaluation.reproduce.report import build_report, matches, verdict

    # the spread of the runs may hold the paper's value while the median's interval does not
    assert matches(0.44, 0.63, 0.58, 0.70, 0.125) is False
    assert matches(0.44, 0.63, 0.40, 0.70, 0.125) is True
    assert matches(0.44, 0.54, 0.50, 0.60, 0.125) is True  # within the tolerance of the median
    assert matches((7.9, 8.3), 8.0, None, None, 0.0) is True and matches(0.9, None, None, None, 1) is None
    assert verdict(False, [None, True]) == "depends on a lost number"
    assert verdict(False, [False, None]) == "not reproduced" and verdict(None, []) == "not measured"
    cal = run_calibration(tmp_path / "c", TINY, readings=["base", "sign"], top=1, progress=False)
    prot = run_protocol(tmp_path / "p", TINY, reading="base", figures=False, progress=False)
    text = build_report(tmp_path / "c", tmp_path / "p", None, out=tmp_path / "R.md")
    assert "median's 95% CI" in text and (tmp_path / "R.md").read_text() == text
    assert "mean polarization drops" in text and "(moderate setting:" in text
    assert cal["adopted"] in text and prot["reading"] == "base"


@pytest.mark.parametrize("argv", [
    ["reproduce", "calibrate", "--readings", "base,zzz", "--out", "X"],
    ["reproduce", "calibrate", "--runs", "0", "--out", "X"],
    ["reproduce", "protocol", "--reading", "zzz", "--out", "X"],
    ["reproduce", "protocol", "--resume", "--out", "X"],
])
def test_reproduce_bad_input_is_one_line(argv, tmp_path, capsys):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own checks
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pssim: error:") and "\n" not in err, err
    assert not (tmp_path / "X").exists() or not any((tmp_path / "X").iterdir())


def test_protocol_trains_in_the_precision_asked_for(tmp_path):
    """precision="float32" trains in float32 (recorded in the config, another H than float64's from
    the same seeds) and evaluates the final H as float64; an unknown precision is one CalibrationError line."""
    s32 = run_protocol(tmp_path / "p32", TINY, reading="base", figures=False, progress=False, precision="float32")
    s64 = run_protocol(tmp_path / "p64", TINY, reading="base", figures=False, progress=False)
    assert s32["config"]["agent"]["precision"] == "float32"
    assert s64["config"]["agent"]["precision"] == "float64"
    from pssim.policy import load_policy

    h32 = load_policy(tmp_path / "p32" / "train" / "run_000" / "policy.json").H
    h64 = load_policy(tmp_path / "p64" / "train" / "run_000" / "policy.json").H
    # trained in float32 (its own uniforms and rounding: another H from the same seeds; H itself is
    # float64 in either precision)
    assert h32.shape == h64.shape and np.isfinite(h32).all() and not np.array_equal(h32, h64)
    with pytest.raises(CalibrationError, match="precision 'float16'"):
        run_protocol(tmp_path / "p16", TINY, reading="base", figures=False, progress=False, precision="float16")
