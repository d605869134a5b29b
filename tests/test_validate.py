"""pssim validate: both worlds side by side, files, verdicts, bad input."""

import json

import pytest

from pssim.config.safety import SafetyConfig
from evaluation.validate import FAIL, INCONCLUSIVE, PASS, ValidationError, validate
from robots.spec import resolve_robot
from pssim.cli import main
from pssim.policy import Policy, target_seeking_H


def target_seeker() -> Policy:
    """Turn 5 degrees towards the target; when it is ahead, follow the neighbours."""
    return Policy(target_seeking_H(15, turn=1, follow_neighbours_when_ahead=True),
                  provenance={"source": "hand-set target seeker"})


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("val")
    # 3 seeds, a target far enough for a steady window before the first arrival (~175 steps)
    return validate(target_seeker(), "epuck", n=8, seeds=3, steps=300, out_dir=out, target=(1.5, 1.5),
                    progress=False, force=True, workers=1)


def test_report_compares_both_worlds(report):
    assert set(report["runs"]) == {"kinematic", "pybullet"}
    k, p = report["aggregate"]["kinematic"], report["aggregate"]["pybullet"]
    assert k["polarization_aligned"]["n"] == 3 and p["polarization_aligned"]["n"] == 3
    # the twin always arrives; in PyBullet at the solver calibration chose (50 iterations for the
    # e-puck, issue 23) one robot of one seed of 3 arrives after step 300
    assert k["success"]["mean"] == 1.0 and p["success"]["mean"] >= 2 / 3
    for key in ("contacts_per_robot_minute", "saturated_fraction", "turn_achieved_over_commanded",
                "tipped_robots", "stuck_robots"):
        assert p[key]["n"] == 3
    assert report["scenario"]["v"] == 0.1 and report["scenario"]["dt"] == 0.1
    # the navigation phase (until the first arrival) is reported apart from the whole run
    run = report["runs"]["pybullet"][0]
    assert p["nav_saturated_fraction"]["n"] == 3
    assert run["nav_stuck_robots"] <= run["stuck_robots"]
    assert run["nav_contacts_per_robot_minute"] is not None
    checks = {v["check"]: v["outcome"] for v in report["verdicts"]}
    assert set(checks) >= {"polarization_aligned", "elongation_steady", "success", "nav_mean_speed_m_s",
                           "contacts_per_robot_minute", "impact_speed_p95", "min_centre_distance",
                           "saturated_fraction", "turn_achieved_over_planned", "stuck_time_share", "tipped_robots"}
    # the nominal run: the swarm figures and the feasibility of a 5-degree seeker hold
    nominal = ("polarization_aligned", "elongation_steady", "first_arrival_s", "success", "nav_mean_speed_m_s",
               "saturated_fraction", "turn_achieved_over_planned", "tipped_robots")
    # at 50 solver iterations some intervals over 3 seeds straddle their tolerance (t = 100
    # polarization, success, achieved turn): none may FAIL, and most must PASS
    assert all(checks[c] != FAIL for c in nominal), checks
    assert sum(checks[c] == PASS for c in nominal) >= 5, checks
    for c in ("elongation_steady", "nav_mean_speed_m_s", "saturated_fraction", "tipped_robots"):
        assert checks[c] == PASS, c
    # new monitor figures reach the report
    assert run["impact_speeds_m_s"] is not None and run["stuck_time_share"] is not None
    assert 0 < run["nav_min_centre_distance_p5_m"] and run["nav_mean_speed_m_s"] > 0.05
    # the run's outcome is the worst verdict (calibration included): FAIL if any fails, else
    # INCONCLUSIVE if any is, else PASS (issue 27: "one of the three" could not fail)
    outcomes = [v["outcome"] for v in report["verdicts"]]
    assert set(outcomes) <= {PASS, INCONCLUSIVE, FAIL} and outcomes.count(PASS) >= 8
    worst = FAIL if FAIL in outcomes else INCONCLUSIVE if INCONCLUSIVE in outcomes else PASS
    assert report["outcome"] == worst and report["passed"] == (worst == PASS)
    assert all(v["line"].startswith(v["outcome"] + " ") for v in report["verdicts"])


def test_files_are_written(report):
    files = report["files"]
    data = json.loads(open(files["json"]).read())
    assert data["format"] == "pssim-validation" and data["passed"] == report["passed"]
    # the JSON names the user's robot file (here the shipped one), which still exists
    assert data["robot"]["urdf"] == str(resolve_robot("epuck")) and open(data["robot"]["urdf"]).read(5)
    md = open(files["markdown"]).read()
    assert md.startswith("# Validation") and f"**{report['outcome']}.** Verdict: {report['outcome']}" in md
    assert "| polarization at t=100 |" in md and "95% CI" in md and "None" not in md
    # robots.calibrate ran first: its lines are in the report, its verdict is the first line
    cal = report["calibration"]
    assert cal["lines"] and "## Calibration of the robot" in md and cal["lines"][0] in md
    assert report["verdicts"][0]["check"] == "calibration"
    assert (report["verdicts"][0]["outcome"] == FAIL) == (cal["verdict"] == FAIL)
    assert open(files["png"], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert open(files["csv"]).readline().startswith("step,time_s,kinematic_polarization")


def test_tolerances_decide_the_verdicts():
    with pytest.raises(ValidationError, match="unknown tolerance"):
        validate(target_seeker(), "epuck", n=8, seeds=1, steps=5, tolerances={"speed": 1}, progress=False)


def test_out_dir_is_not_overwritten(tmp_path):
    (tmp_path / "x").write_text("keep")
    with pytest.raises(ValidationError, match="--force"):
        validate(target_seeker(), "epuck", n=8, seeds=1, steps=5, out_dir=tmp_path, progress=False,
                 short_run="warn", calibrate=False)
    assert (tmp_path / "x").read_text() == "keep"


@pytest.mark.parametrize("argv, message", [
    (["--robot", "nope"], "unknown robot 'nope'"),
    (["--speed", "0.2"], "cannot drive at v = 0.2 m/s"),
    (["--n", "5"], "n must be larger than 7"),
    (["--target", "0.3", "0.3"], "within the start disc plus the arrival radius"),
    (["--short-run", "refuse"], "too few for the twin to arrive"),
    (["--tol-contacts", "-1"], "tolerance contacts must be a number >= 0"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, capsys, argv, message):
    pol = tmp_path / "p.json"
    target_seeker().save(pol)
    rc = main(["validate", "--policy", str(pol), "--out", str(tmp_path / "o"), "--steps", "5", "--seeds", "1",
               "--no-progress", "--short-run", "warn", "--no-calibrate"] + argv)
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err and err.count("\n") == 1


def test_not_a_differential_drive_robot(tmp_path, capsys):
    f = tmp_path / "arm.urdf"
    f.write_text('<robot name="arm"><link name="base_link"/><link name="a"/>'
                 '<joint name="j" type="revolute"><parent link="base_link"/><child link="a"/>'
                 '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>')
    assert main(["robots", "inspect", str(f)]) == 2
    assert "not a differential-drive robot" in capsys.readouterr().err


def test_robots_list_and_inspect(capsys):
    assert main(["robots", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} >= {"epuck", "thymio", "burger"}
    assert main(["robots", "inspect", "epuck", "--speed", "0.1", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["max_turn_per_period_deg"] == pytest.approx(6.23, abs=0.02)


def test_validate_json_on_stdout(tmp_path, capsys):
    pol = tmp_path / "p.json"
    target_seeker().save(pol)
    rc = main(["validate", "--policy", str(pol), "--out", str(tmp_path / "o"), "--steps", "10", "--seeds", "2",
               "--n", "8", "--workers", "2", "--json", "--short-run", "warn", "--no-calibrate"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["seeds"] == [0, 1] and "pybullet" in out
    assert out["outcome"] == INCONCLUSIVE  # 2 seeds give no interval
    assert all(v["outcome"] in (PASS, INCONCLUSIVE) for v in out["verdicts"])


# -- each verdict can fail on physics: staged robots ------------------------------------------------
def _staged(policy=None, **kw):
    # the verdicts' teeth on the bare robots: the avoidance layer (on by default) is off here
    args = dict(n=8, seeds=3, steps=150, target=(0.6, 0.6), progress=False, calibrate=False, workers=1,
                safety=SafetyConfig(enabled=False))
    args.update(kw)
    return validate(policy or target_seeker(), "epuck", **args)


def _outcomes(r):
    return {v["check"]: v["outcome"] for v in r["verdicts"]}


def test_a_wrong_track_fails_the_turn():
    r = _staged(robot_overrides={"track": 0.106})  # twice the e-puck's 53 mm
    got = _outcomes(r)
    assert got["turn_achieved_over_planned"] == FAIL and r["outcome"] == FAIL
    assert "Dominant cause: the robots turned" in r["summary"] and "track 106.0 mm" in r["summary"]


def test_a_slowed_robot_fails_the_speed_ratio():
    # a wheel limit that leaves no room to turn at 0.1 m/s: every turn slows the robot down
    hard = Policy(target_seeking_H(15, follow_neighbours_when_ahead=True))
    r = _staged(hard, v=0.1, robot_overrides={"max_wheel_speed": 4.9})
    got = _outcomes(r)
    assert got["nav_mean_speed_m_s"] == FAIL and got["saturated_fraction"] == FAIL
    assert "wheel limit" in r["summary"] and "slowed the robots to" in r["summary"]


def test_a_dense_start_fails_the_contacts_and_the_layer_mends_it():
    r = _staged(R0=0.18, min_separation=0.0703)  # 8 e-pucks packed at one diameter
    got = _outcomes(r)
    assert got["contacts_per_robot_minute"] == FAIL
    assert "Dominant cause: robots touched each other" in r["summary"]
    assert r["safety"]["line"] == "avoidance layer: off" and r["safety"]["acted_share_pybullet"] is None
    # the same start with the layer (validate's default): it acts, and the contacts no longer fail
    on = _staged(R0=0.18, min_separation=0.0703, safety=None)
    assert on["safety"]["enabled"] and on["safety"]["line"].startswith("avoidance layer: on (8 proximity sensors")
    assert on["safety"]["acted_share_pybullet"] > 0 and on["safety"]["acted_share_kinematic"] > 0
    assert _outcomes(on)["contacts_per_robot_minute"] != FAIL
    assert on["aggregate"]["pybullet"]["nav_contacts_per_robot_minute"]["mean"] < \
        r["aggregate"]["pybullet"]["nav_contacts_per_robot_minute"]["mean"]


def test_nobody_arriving_is_inconclusive_and_strict_exits_1(tmp_path, capsys):
    pol = tmp_path / "p.json"
    target_seeker().save(pol)
    argv = ["validate", "--policy", str(pol), "--out", str(tmp_path / "o"), "--steps", "30", "--seeds", "3",
            "--n", "8", "--target", "0.6", "0.6", "--short-run", "warn", "--no-calibrate", "--no-progress",
            "--workers", "1"]
    rc = main(argv + ["--strict"])
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert rc == 1 and lines[-1].startswith("INCONCLUSIVE")
    assert "INCONCLUSIVE first arrival: nobody arrived in either world" in out
    assert "None" not in out and not any(line.startswith("FAIL") for line in lines)
    rep = json.loads((tmp_path / "o" / "validation.json").read_text())
    assert "Nobody arrived in either world within 30 steps" in rep["summary"]
    assert main(argv + ["--force"]) == 0  # without --strict the run itself succeeds


def test_calibration_runs_first_and_its_failure_fails_the_validation(monkeypatch):
    import evaluation.validate.plan as val

    calls = []

    def fake(*args, **kw):
        calls.append(kw)
        return {"verdict": FAIL, "lines": ["PASS track: fine", "FAIL drift: straight-line yaw drift 3 deg/min"],
                "result": {}}

    monkeypatch.setattr(val, "robot_calibration", fake)
    r = validate(target_seeker(), "epuck", n=8, seeds=1, steps=20, target=(0.6, 0.6), progress=False,
                 short_run="warn")
    assert calls and r["verdicts"][0]["check"] == "calibration" and r["verdicts"][0]["outcome"] == FAIL
    assert "drift" in r["verdicts"][0]["line"] and r["outcome"] == FAIL
    assert "failed its calibration" in r["summary"]
