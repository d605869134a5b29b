"""pssim validate: both worlds side by side, files, verdicts, bad input."""

import json

import pytest

pytest.importorskip("pybullet")

from evaluation.validate import ValidationError, validate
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
