"""pssim validate: both worlds side by side, files, verdicts, bad input."""

import json

import pytest

from evaluation.validate import DEFAULT_TOLERANCES, ValidationError, _verdicts, validate
from pssim.cli import main
from pssim.policy import Policy, target_seeking_H


def target_seeker() -> Policy:
    """Turn 5 degrees towards the target; when it is ahead, follow the neighbours."""
    return Policy(target_seeking_H(15, turn=1, follow_neighbours_when_ahead=True),
                  provenance={"source": "hand-set target seeker"})


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("val")
    return validate(target_seeker(), "epuck", n=8, seeds=1, steps=120, out_dir=out, target=(0.6, 0.6),
                    progress=False, force=True)


def test_report_compares_both_worlds(report):
    assert set(report["runs"]) == {"kinematic", "pybullet"}
    k, p = report["aggregate"]["kinematic"], report["aggregate"]["pybullet"]
    assert k["polarization_aligned"]["n"] == 1 and p["polarization_aligned"]["n"] == 1
    assert k["success"]["mean"] == 1.0 and p["success"]["mean"] == 1.0
    for key in ("contacts_per_robot_minute", "saturated_fraction", "turn_achieved_over_commanded",
                "tipped_robots", "stuck_robots"):
        assert p[key]["n"] == 1
    assert report["scenario"]["v"] == 0.1 and report["scenario"]["dt"] == 0.1
    # the navigation phase (until the first arrival) is reported apart from the whole run
    run = report["runs"]["pybullet"][0]
    assert p["nav_saturated_fraction"]["n"] == 1
    assert run["nav_stuck_robots"] <= run["stuck_robots"]
    assert run["nav_contacts_per_robot_minute"] is not None
    assert {v["check"] for v in report["verdicts"]} >= {"polarization_aligned", "elongation_steady", "success"}


def test_files_are_written(report):
    files = report["files"]
    data = json.loads(open(files["json"]).read())
    assert data["format"] == "pssim-validation" and data["passed"] == report["passed"]
    md = open(files["markdown"]).read()
    assert "| polarization at t=100 |" in md and ("PASS" in md or "FAIL" in md)
    assert open(files["png"], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert open(files["csv"]).readline().startswith("step,time_s,kinematic_polarization")


def test_tolerances_decide_the_verdicts(tmp_path):
    r = validate(target_seeker(), "epuck", n=8, seeds=[3], steps=20, out_dir=None, progress=False,
                 tolerances={"polarization": 1.0, "elongation": 100.0, "arrival": 1.0, "success": 1.0, "path": 1.0})
    assert r["passed"]
    with pytest.raises(ValidationError, match="unknown tolerance"):
        validate(target_seeker(), "epuck", n=8, seeds=1, steps=5, tolerances={"speed": 1}, progress=False)


def test_out_dir_is_not_overwritten(tmp_path):
    (tmp_path / "x").write_text("keep")
    with pytest.raises(ValidationError, match="--force"):
        validate(target_seeker(), "epuck", n=8, seeds=1, steps=5, out_dir=tmp_path, progress=False)
    assert (tmp_path / "x").read_text() == "keep"


@pytest.mark.parametrize("argv, message", [
    (["--robot", "nope"], "unknown robot 'nope'"),
    (["--speed", "0.2"], "cannot drive at v = 0.2 m/s"),
    (["--n", "5"], "n must be larger than 7"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, capsys, argv, message):
    pol = tmp_path / "p.json"
    target_seeker().save(pol)
    rc = main(["validate", "--policy", str(pol), "--out", str(tmp_path / "o"), "--steps", "5", "--seeds", "1",
               "--no-progress"] + argv)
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
               "--n", "8", "--workers", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["seeds"] == [0, 1] and "pybullet" in out


# -- each verdict, just within and just beyond its tolerance -----------------------------------
TWIN = {"polarization_aligned": 0.90, "polarization_steady_mean": 0.80, "elongation_steady": 2.0,
        "first_arrival_s": 40.0, "success": 1.0, "mean_path_to_arrival": 5.0}


def _agg(pyb=None, twin=None, tipped=(0, 0)):
    """Aggregated figures of both worlds as validate() builds them; the PyBullet side equals the twin unless given."""
    k = {**TWIN, **(twin or {})}
    p = {**k, **(pyb or {})}
    return {"kinematic": {key: {"mean": v} for key, v in k.items()},
            "pybullet": {**{key: {"mean": v} for key, v in p.items()}, "tipped_robots": {"values": list(tipped)}}}


def _by_check(verdicts):
    return {v["check"]: v["passed"] for v in verdicts}


def test_identical_worlds_pass_every_verdict():
    got = _by_check(_verdicts(_agg(), DEFAULT_TOLERANCES))
    assert got == {"polarization_aligned": True, "polarization_steady_mean": True, "elongation_steady": True,
                   "first_arrival_s": True, "success": True, "mean_path_to_arrival": True, "tipped_robots": True}


# (check, PyBullet value just within, just beyond), with DEFAULT_TOLERANCES and the TWIN figures:
# absolute checks differ by tolerance -/+ 0.001, relative checks by (tolerance -/+ 0.005) x twin,
# on both sides of the twin value.
CASES = [
    ("polarization_aligned", 0.90 - 0.049, 0.90 - 0.051),  # polarization 0.05, absolute
    ("polarization_aligned", 0.90 + 0.049, 0.90 + 0.051),
    ("polarization_steady_mean", 0.80 - 0.049, 0.80 - 0.051),
    ("polarization_steady_mean", 0.80 + 0.049, 0.80 + 0.051),
    ("elongation_steady", 2.0 * 1.245, 2.0 * 1.255),  # elongation 0.25, relative to the twin
    ("elongation_steady", 2.0 * 0.755, 2.0 * 0.745),
    ("first_arrival_s", 40.0 * 1.195, 40.0 * 1.205),  # arrival 0.20, relative
    ("first_arrival_s", 40.0 * 0.805, 40.0 * 0.795),
    ("success", 1.0 - 0.199, 1.0 - 0.201),  # success 0.20, absolute (share of seeds)
    ("mean_path_to_arrival", 5.0 * 1.145, 5.0 * 1.155),  # path 0.15, relative
    ("mean_path_to_arrival", 5.0 * 0.855, 5.0 * 0.845),
]


@pytest.mark.parametrize("check, within, beyond", CASES)
def test_each_verdict_fails_just_beyond_its_tolerance(check, within, beyond):
    ok = _by_check(_verdicts(_agg({check: within}), DEFAULT_TOLERANCES))
    assert all(ok.values()), ok
    bad = _by_check(_verdicts(_agg({check: beyond}), DEFAULT_TOLERANCES))
    assert bad.pop(check) is False
    assert all(bad.values()), f"only {check} may fail: {bad}"


def test_relative_checks_are_relative_to_the_twin():
    # a difference of 0.3 is 15% of 2.0 (passes the 0.25 elongation tolerance) but 30% of 1.0
    assert _by_check(_verdicts(_agg({"elongation_steady": 2.3}), DEFAULT_TOLERANCES))["elongation_steady"]
    assert not _by_check(_verdicts(_agg({"elongation_steady": 1.3}, twin={"elongation_steady": 1.0}),
                                   DEFAULT_TOLERANCES))["elongation_steady"]


def test_the_tolerance_itself_passes():
    # exactly representable numbers: a difference equal to the tolerance passes (<=)
    tol = {**DEFAULT_TOLERANCES, "polarization": 0.0625}
    v = _by_check(_verdicts(_agg({"polarization_aligned": 0.5625}, twin={"polarization_aligned": 0.5}), tol))
    assert v["polarization_aligned"]


def test_a_given_tolerance_is_the_one_used():
    tol = {**DEFAULT_TOLERANCES, "success": 0.5}
    assert _by_check(_verdicts(_agg({"success": 0.6}), tol))["success"]
    assert not _by_check(_verdicts(_agg({"success": 0.4}), tol))["success"]


def test_a_figure_missing_in_one_world_fails_and_missing_in_both_passes():
    one = _by_check(_verdicts(_agg({"first_arrival_s": None}), DEFAULT_TOLERANCES))
    assert one["first_arrival_s"] is False
    both = _by_check(_verdicts(_agg({"first_arrival_s": None}, twin={"first_arrival_s": None}), DEFAULT_TOLERANCES))
    assert both["first_arrival_s"] is True


@pytest.mark.parametrize("tipped, allowed, passed", [
    ((0, 0), 0, True), ((0, 1), 0, False), ((1, None), 0, False), ((1, 1), 2, True), ((2, 1), 2, False)])
def test_tipped_robots_are_counted_over_all_seeds(tipped, allowed, passed):
    v = _by_check(_verdicts(_agg(tipped=tipped), {**DEFAULT_TOLERANCES, "tipped": allowed}))
    assert v["tipped_robots"] is passed


def test_verdict_lines_say_pass_or_fail():
    lines = {v["check"]: v["line"] for v in _verdicts(_agg({"success": 0.5}), DEFAULT_TOLERANCES)}
    assert lines["success"].startswith("FAIL success") and lines["polarization_aligned"].startswith("PASS")
