"""pssim stress: suites, the threshold and curve rule on hand-made data, a small suite end to end,
the same seed gives the same perturbed run, bad input is one line and exit 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from evaluation.stress import analyse, load_suite, summary_text
from evaluation.stress.curves import (FIGURES, check_level, crossing, crossing_interval, curve, resample_index,
                                      statistic)
from evaluation.stress.suite import StressError, Threshold, parse_suite
from pssim.cli import main
from robots._pb import pb  # noqa: F401  (the physics extra; conftest fails loudly without it)

TINY = """
name = "tiny"
[settings]
n = 9
seeds = 3
target_seconds = 10
[thresholds]
healthy_arrived = 0.9
contacts = { times_nominal = 2.0 }
[[perturbation]]
name = "latency"
label = "percept latency"
field = "perception.latency_steps"
levels = [2, 8]
unit = "periods"
"""


# -- the rule on hand-made data -----------------------------------------------------------------------
def _level(values, check="healthy_arrived", bound=0.9):
    idx = resample_index(len(values))
    point, res, n = statistic(values, "mean", idx)
    lo, hi = np.quantile(res, [0.025, 0.975])
    return check_level(check, point, float(lo), float(hi), n, bound)


def test_check_passes_just_within_and_fails_just_beyond():
    assert _level([0.905] * 10)["outcome"] == "PASS"
    assert _level([0.895] * 10)["outcome"] == "FAIL"
    assert _level([0.8, 1.0] * 5)["outcome"] == "INCONCLUSIVE"  # the interval straddles 0.9
    assert _level([1.0, 1.0])["outcome"] == "INCONCLUSIVE"  # fewer than 3 seeds
    # an at-most check the other way round
    assert _level([0.049] * 5, "stuck", 0.05)["outcome"] == "PASS"
    assert _level([0.051] * 5, "stuck", 0.05)["outcome"] == "FAIL"
    # tipped robots: a count against the limit, no interval
    assert check_level("tipped", 0.0, 0.0, 0.0, 3, 0.0)["outcome"] == "PASS"
    assert check_level("tipped", 1.0, 1.0, 1.0, 3, 0.0)["outcome"] == "FAIL"


def test_curve_monotone_and_not():
    c = curve(["PASS", "PASS", "FAIL", "FAIL"])
    assert (c["tolerated"], c["fails_at"], c["monotone"]) == (1, 2, True)
    c = curve(["PASS", "FAIL", "PASS", "FAIL"])
    assert (c["tolerated"], c["fails_at"], c["passes_again"], c["monotone"]) == (0, 1, [2], False)
    c = curve(["FAIL", "PASS"])
    assert (c["tolerated"], c["fails_at"], c["passes_again"]) == (None, 0, [1])
    c = curve(["PASS", "INCONCLUSIVE", "FAIL"])
    assert (c["tolerated"], c["fails_at"]) == (0, 2)
    assert curve(["PASS", "PASS"])["fails_at"] is None and curve(["PASS", "PASS"])["tolerated"] == 1


def test_crossing_interpolates_and_censors():
    x = [0.0, 1.0, 2.0, 4.0]
    assert crossing(x, np.array([1.0, 0.95, 0.85, 0.5]), 0.9, at_most=False)[0] == pytest.approx(1.5)
    assert crossing(x, np.array([0.8, 0.95, 0.85, 0.5]), 0.9, at_most=False)[0] == -math.inf
    assert crossing(x, np.array([1.0, 0.99, 0.95, 0.91]), 0.9, at_most=False)[0] == math.inf
    # non-monotone: the first crossing counts
    assert crossing(x, np.array([0.0, 2.0, 0.0, 2.0]), 1.0, at_most=True)[0] == pytest.approx(0.5)
    lo, hi = crossing_interval(x, np.array([[1.0, 0.95, 0.85, 0.5], [1.0, 1.0, 0.95, 0.5]]), 0.9, False)
    assert lo == pytest.approx(1.5) and hi == pytest.approx(2 + 2 * 0.05 / 0.45)


def _runs(values, **extra):
    base = {key: 0.0 for key, _, _ in FIGURES}
    base.update({"nav_impact_speeds_m_s": [], "tipped_robots": 0, "nav_min_distance_diameters": 1.0})
    return [{**base, "seed": s, "healthy_arrived_fraction": v, **extra} for s, v in enumerate(values)]


def _suite(levels, thresholds=None):
    return parse_suite({"thresholds": thresholds or {"healthy_arrived": 0.9},
                        "perturbation": [{"name": "loss", "label": "packet loss", "field": "perception.packet_loss",
                                          "levels": levels, "percent": True}]}, "hand-made")


def test_analyse_tolerates_just_within_and_fails_just_beyond():
    st = _suite([0.2, 0.4, 0.6])
    per_config = [_runs([1.0] * 5), _runs([0.905] * 5), _runs([0.91] * 5), _runs([0.895] * 5)]
    rep = analyse(st, per_config, [[1, 2, 3]], dict(st.thresholds), v=0.1, diameter=0.07)
    p = rep["perturbations"][0]
    assert p["outcomes"] == ["PASS", "PASS", "FAIL"]
    assert (p["curve"]["tolerated"], p["curve"]["fails_at"], p["failing_checks"]) == (1, 2, ["healthy_arrived"])
    assert 0.4 < p["checks"]["healthy_arrived"]["crossing"] < 0.6
    text = summary_text({**rep, "scenario": {"N": 8, "dt": 0.1}, "robot": {"name": "epuck"}, "seeds": [0, 1, 2, 3, 4],
                         "steps": 400, "suite": {"name": "hand-made"}})
    assert "tolerates packet loss up to 40%, failing at 60%" in text


def test_analyse_non_monotone_and_nominal_failures():
    st = _suite([0.2, 0.4, 0.6], {"healthy_arrived": 0.9, "stuck": 0.05})
    stuck_bad = {"nav_stuck_time_share": 0.2}  # fails without any perturbation: left out of the curves
    per_config = [_runs([1.0] * 5, **stuck_bad), _runs([0.5] * 5, **stuck_bad), _runs([1.0] * 5, **stuck_bad),
                  _runs([0.5] * 5, **stuck_bad)]
    rep = analyse(st, per_config, [[1, 2, 3]], dict(st.thresholds), v=0.1, diameter=0.07)
    p = rep["perturbations"][0]
    assert rep["nominal"]["checks"]["stuck"]["outcome"] == "FAIL" and p["checks"]["stuck"]["fails_nominally"]
    assert p["outcomes"] == ["FAIL", "PASS", "FAIL"]
    assert p["curve"]["passes_again"] == [1] and not p["curve"]["monotone"]
    text = summary_text({**rep, "scenario": {"N": 8, "dt": 0.1}, "robot": {"name": "epuck"}, "seeds": [0, 1, 2, 3, 4],
                         "steps": 400, "suite": {"name": "hand-made"}})
    assert "already fails" in text and "not monotone" in text and "at 20% already" in text


def test_a_check_undecided_without_perturbation_does_not_decide_the_curve():
    st = _suite([0.2], {"healthy_arrived": 0.9, "stuck": 0.05})
    # nominally the arrival share straddles its limit (undecided); at the level it is wholly below
    per_config = [_runs([0.80, 1.0, 0.85, 0.95, 0.9, 1.0]), _runs([0.8] * 6)]
    rep = analyse(st, per_config, [[1]], dict(st.thresholds), v=0.1, diameter=0.07)
    p = rep["perturbations"][0]
    assert rep["nominal"]["checks"]["healthy_arrived"]["outcome"] == "INCONCLUSIVE"
    assert p["checks"]["healthy_arrived"]["levels"][0]["outcome"] == "FAIL"
    assert p["checks"]["healthy_arrived"]["undecided_nominally"]
    assert p["outcomes"] == ["PASS"] and p["failing_checks"] == [] and p["curve"]["fails_at"] is None
    text = summary_text({**rep, "scenario": {"N": 8, "dt": 0.1}, "robot": {"name": "epuck"}, "seeds": list(range(6)),
                         "steps": 400, "suite": {"name": "hand-made"}})
    assert "undecided" in text and "left out of the curves below too" in text and "fails at" not in text
    # the same level against a nominal run that passes: now the perturbation breaks it
    rep = analyse(st, [_runs([1.0] * 6), _runs([0.8] * 6)], [[1]], dict(st.thresholds), v=0.1, diameter=0.07)
    assert rep["perturbations"][0]["outcomes"] == ["FAIL"]


def test_times_nominal_threshold():
    st = _suite([0.2], {"contacts": {"times_nominal": 2.0}})
    per_config = [_runs([1.0] * 4, nav_contacts_per_robot_minute=10.0),
                  _runs([1.0] * 4, nav_contacts_per_robot_minute=21.0)]
    rep = analyse(st, per_config, [[1]], dict(st.thresholds), v=0.1, diameter=0.07)
    assert rep["thresholds"]["contacts"]["bound"] == 20.0
    assert rep["perturbations"][0]["checks"]["contacts"]["levels"][0]["outcome"] == "FAIL"


def test_shipped_suites_parse_and_level_zero_is_the_nominal_run():
    from evaluation.stress import plan
    from robots.spec import load_robot

    st = load_suite("default")
    assert len(st.perturbations) >= 10 and all(len(p.levels) >= 2 for p in st.perturbations)
    scenario, _, d, levels = plan(st, load_robot("epuck"), 20, None)
    loss = [p.name for p in st.perturbations].index("packet_loss")
    assert levels[loss][0] == {} and levels[loss][1]["perception"]["model"] == "range_bearing"
    rng = [p.name for p in st.perturbations].index("range")
    assert levels[rng][2]["perception"]["range_m"] == pytest.approx(5 * d)  # body diameters
    q = load_suite("quick")
    assert len(q.perturbations) * max(len(p.levels) for p in q.perturbations) <= 6


# -- the same seed gives the same perturbed run ---------------------------------------------------------
def test_same_seed_same_perturbed_run():
    from evaluation.validate import run_job
    from evaluation.validate.scenario import decidable_scenario
    from pssim.policy import load_policy
    from robots.physics import PhysicsConfig
    from robots.spec import load_robot

    sc, _ = decidable_scenario(load_robot("epuck"), 9, steps=30, target=(1.0, 1.0), short_run="warn")
    job = {"kind": "pybullet", "scenario": sc.to_dict(), "policy": load_policy(None).to_dict(),
           "robot": {"path": "epuck", "overrides": {}}, "physics": PhysicsConfig().to_dict(), "steps": 30,
           "sigma_deg": 0.0, "perception": {"model": "range_bearing", "range_m": 1000.0, "packet_loss": 0.4},
           "actuation": {"wheel_gain_noise_pct": 10.0}, "faults": {"stop_share": 0.25, "stop_time_s": 1.0}}
    a, b, c = run_job({**job, "seed": 3}), run_job({**job, "seed": 3}), run_job({**job, "seed": 4})
    assert a["series"] == b["series"] and a["arrival_step"] == b["arrival_step"] and a["stopped"] == b["stopped"]
    assert len(a["stopped"]) == 2
    assert a["series"]["polarization"] != c["series"]["polarization"]


# -- end to end -----------------------------------------------------------------------------------------
def test_a_run_file_of_another_physics_version_is_not_kept(monkeypatch):
    """A run made before the PyBullet world drove differently has another key, so --resume
    refuses it instead of mixing two physics in one report."""
    import robots.physics
    from evaluation.stress import run_key

    job = {"config": 0, "seed": 1, "policy": "p", "save": "a.json"}
    key = run_key(job)
    assert run_key(dict(job, save="b.json")) == key
    monkeypatch.setattr(robots.physics, "PHYSICS_VERSION", robots.physics.PHYSICS_VERSION + 1)
    assert run_key(job) != key


def test_a_run_file_of_other_perception_draws_is_not_kept(monkeypatch):
    """Runs whose perception models drew other random numbers (pssim.perception.PERCEPTION_DRAWS_VERSION)
    have another key, so --resume does not mix two sets of draws in one report."""
    import pssim.perception
    from evaluation.stress import run_key

    job = {"config": 0, "seed": 1, "policy": "p"}
    key = run_key(job)
    monkeypatch.setattr(pssim.perception, "PERCEPTION_DRAWS_VERSION", pssim.perception.PERCEPTION_DRAWS_VERSION + 1)
    assert run_key(job) != key


def test_small_suite_end_to_end(tmp_path, capsys):
    suite = tmp_path / "tiny.toml"
    suite.write_text(TINY)
    out = tmp_path / "out"
    # the policy the measured outcomes below were measured with (the default before the protocol's
    # rule choice, which arrives too late for this 400-step suite): the test checks the suite, not a policy
    prev = Path(__file__).resolve().parents[1] / "docs" / "results" / "previous_default_policy.json"
    rc = main(["stress", "--suite", str(suite), "--workers", "2", "--out", str(out), "--policy", str(prev),
               "--no-progress", "--json"])
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    assert {p.name for p in out.iterdir()} - {".pssim-output.json"} == {"stress.json", "stress.md", "stress_latency.png",
                                                                      "runs"}
    rep = json.loads((out / "stress.json").read_text())
    assert rep["seeds"] == [0, 1, 2] and rep["cost"]["runs"] == 9 and rep["scenario"]["N"] == 9
    assert rep["steps"] == 400 and rep["scenario"]["target"] == [1.0, 1.0]  # target_seconds = 10
    # without --safety the robots run bare, and the report says so (issue 24)
    assert rep["safety"]["line"] == "avoidance layer: off" and rep["policy"]["m"] > 0
    assert rep["nominal"]["checks"]["healthy_arrived"]["outcome"] == "PASS"
    p = rep["perturbations"][0]
    # measured: with 2 periods of latency every robot arrives within the 400 steps, with 8 nobody
    # does, so the arrival check passes at one level and fails at the other
    assert [x["outcome"] for x in p["checks"]["healthy_arrived"]["levels"]] == ["PASS", "FAIL"]
    assert p["curve"]["tolerated"] == 0 and p["curve"]["fails_at"] == 1
    assert printed["perturbations"][0]["fails_at"] == 1
    md = (out / "stress.md").read_text()
    assert rep["summary"] in md and "percept latency" in rep["summary"] and "8 periods" in rep["summary"]
    # the same seeds at every level: the nominal runs are the ones of the nominal configuration
    assert [r["seed"] for r in rep["runs"][0]] == [r["seed"] for r in rep["runs"][2]] == [0, 1, 2]
    assert sorted(f.name for f in (out / "runs").iterdir()) == [f"c{c:03d}_s{s}.json" for c in range(3) for s in range(3)]

    # --resume after an interruption: only the runs without a file run, and the report is the same
    for f in ("c001_s2.json", "c002_s0.json"):
        (out / "runs" / f).unlink()
    (out / "stress.json").unlink()
    args = ["stress", "--suite", str(suite), "--workers", "2", "--out", str(out), "--policy", str(prev), "--no-progress"]
    assert main(args + ["--resume"]) == 0
    capsys.readouterr()
    rep2 = json.loads((out / "stress.json").read_text())
    assert rep2["cost"]["runs"] == 9 and rep2["cost"]["runs_resumed"] == 7
    strip = lambda rep: [[{k: v for k, v in r.items() if k != "wall_s"} for r in runs] for runs in rep["runs"]]
    assert strip(rep2) == strip(rep) and rep2["summary"] == rep["summary"]
    assert "(7 kept from an earlier start by --resume; 2 run now in" in (out / "stress.md").read_text()

    # other settings are refused in one line before any run; so are a foreign run file and --force
    def refused(extra, words):
        assert main(args + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    before = sorted((f.name, f.stat().st_mtime_ns) for f in (out / "runs").iterdir())
    refused(["--resume", "--steps", "300"], "holds runs made with other settings")
    refused(["--resume", "--force"], "choose one")
    (out / "runs" / "c000_s0.json").write_text("{not json")
    refused(["--resume"], "is not a stress run file")
    assert sorted(f.name for f in (out / "runs").iterdir()) == [b[0] for b in before]
    refused(["--resume", "--out", str(tmp_path / "elsewhere")], "is not a folder")


# -- bad input --------------------------------------------------------------------------------------------
BAD = [
    ('field = "perception.no_such"', "perception.no_such"),
    ('field = "scenario.N"', "the section must be one of"),
    ('field = "faults.stop_share"\nlevels = [0.2, 1.5]', "faults.stop_share must be in [0, 1]"),
    ('field = "perception.packet_loss"\nlevels = [0.2]', "applies to the range_bearing model only"),
    ('field = "perception.range_m"\nscale = "diameter"\nlevels = [0.5]\nbase = { perception = { model = "range_bearing" } }',
     "shorter than the start spacing"),
    ('field = "perception.latency_steps"\nlevels = [1.5]', "levels must be integers"),
    ('field = "faults.stop_share"\nlevels = [0.1, 0.1]', "lists a level twice"),
]


@pytest.mark.parametrize("body, words", BAD)
def test_bad_suite_is_one_line_exit_2(tmp_path, capsys, body, words):
    lines = [ln for ln in TINY.splitlines() if not ln.startswith(("field", "levels", "unit"))]
    suite = tmp_path / "bad.toml"
    suite.write_text("\n".join(lines) + "\n" + body + ("\nlevels = [1, 2]" if "levels" not in body else "") + "\n")
    out = tmp_path / "out"
    rc = main(["stress", "--suite", str(suite), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("pssim: error:") and words in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("argv, words", [
    (["--suite", "nope"], "unknown suite 'nope'"),
    (["--quick", "--suite", "default"], "--quick runs the quick suite"),
    (["--quick", "--n", "5"], "n must be larger than 8"),
])
def test_bad_arguments_are_one_line_exit_2(tmp_path, capsys, argv, words):
    rc = main(["stress", *argv, "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err


def test_interrupt_hint_repeats_the_stress_command_with_resume():
    import argparse

    from pssim.cli import _resume_hint

    ns = argparse.Namespace(command="stress", out="o d")
    assert _resume_hint(ns, ["stress", "--quick", "--out", "o d", "--force"]) == \
        "; resume with: pssim stress --quick --out 'o d' --resume"


def test_bad_thresholds():
    with pytest.raises(StressError, match="unknown threshold 'speed'"):
        parse_suite({"thresholds": {"speed": 1.0}, "perturbation": []}, "s")
    with pytest.raises(StressError, match="healthy_arrived is a share"):
        parse_suite({"thresholds": {"healthy_arrived": 2.0}, "perturbation": []}, "s")
    with pytest.raises(StressError, match="at least one"):
        parse_suite({"perturbation": []}, "s")
    assert Threshold(1.0).times_nominal is False
