"""robots.calibrate and ``pssim robots calibrate``: measured geometry, verdicts that can fail, cache, CLI."""

from __future__ import annotations

import json
import math

import pytest

from pssim.cli import main
from robots import calibrate as cal
from robots.errors import RobotError
from robots.spec import load_robot

from robot_urdfs import inertial, write

#: short segments keep the suite fast (the defaults drive 30 s straight)
SHORT = {"settle_s": 0.5, "straight_s": 6.0, "spin_s": 2.0, "arc_s": 3.0}


def _two_wheeler(name="calbot", *, y=0.045, r=0.025, r_right=None, comment=""):
    """A two-wheeled robot with other proportions than the shipped ones: wheels at y = +/- y,
    radius r (r_right for the right wheel), a cylinder body, two sphere casters raised 1 mm."""
    rr = r if r_right is None else r_right

    def wheel(side, radius):
        nm = "left_wheel" if side > 0 else "right_wheel"
        return (f'<link name="{nm}">{inertial(0.02)}<collision><origin rpy="1.5708 0 0"/><geometry>'
                f'<cylinder radius="{radius}" length="0.008"/></geometry></collision></link>'
                f'<joint name="{nm}_joint" type="continuous"><parent link="base_link"/><child link="{nm}"/>'
                f'<origin xyz="0 {side * y} {radius}"/><axis xyz="0 1 0"/>'
                f'<limit effort="0.05" velocity="10.0"/></joint>')

    def caster(nm, x):
        s = 0.005
        return (f'<link name="{nm}">{inertial(0.002)}<collision><geometry><sphere radius="{s}"/></geometry>'
                f'</collision></link><joint name="{nm}_joint" type="fixed"><parent link="base_link"/>'
                f'<child link="{nm}"/><origin xyz="{x} 0 {s + 0.001}"/></joint>')

    zc = 0.005 + 0.015
    base = (f'<link name="base_link"><inertial><origin xyz="0 0 {zc}"/><mass value="0.2"/>'
            f'<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1.5e-4"/></inertial>'
            f'<collision><origin xyz="0 0 {zc}"/><geometry><cylinder radius="0.04" length="0.03"/></geometry>'
            f'</collision></link>')
    return (f'<?xml version="1.0"?>\n<!-- {comment} -->\n<robot name="{name}">{base}{wheel(1, r)}{wheel(-1, rr)}'
            f'{caster("front_caster", 0.03)}{caster("rear_caster", -0.03)}</robot>\n')


def _run(robot, tmp_path, **kw):
    return cal.calibrate(robot, durations=SHORT, cache_path=tmp_path / "cache", **kw)


def _status(result, check):
    return next(c["status"] for c in result.checks if c["check"] == check)


@pytest.mark.parametrize("name", ["epuck", "burger"])
def test_recovers_radius_and_track_of_shipped_robots(name, tmp_path):
    spec = load_robot(name)
    r = _run(name, tmp_path)
    assert r.measured["radius_m"] == pytest.approx(spec.wheel_radius, rel=0.01)
    assert r.measured["track_m"] == pytest.approx(spec.track, rel=0.01)
    assert r.measured["speed_ratio"] == pytest.approx(1.0, abs=0.02)
    assert r.measured["turn_gain"] == pytest.approx(1.0, abs=0.02)
    assert _status(r, "radius_left") == _status(r, "track") == "PASS"


def test_recovers_a_synthetic_robot(tmp_path):
    path = write(tmp_path, "calbot.urdf", _two_wheeler())
    r = _run(path, tmp_path)
    assert r.measured["radius_m"] == pytest.approx(0.025, rel=0.01)
    assert r.measured["track_m"] == pytest.approx(0.09, rel=0.01)
    assert _status(r, "radius_right") == _status(r, "track") == _status(r, "speed_ratio") == "PASS"


def test_unequal_wheels_are_measured_per_side(tmp_path):
    path = write(tmp_path, "lopsided.urdf", _two_wheeler(r=0.025, r_right=0.0254))
    r = _run(path, tmp_path)
    assert r.measured["radius_left_m"] == pytest.approx(0.025, rel=0.005)
    assert r.measured["radius_right_m"] == pytest.approx(0.0254, rel=0.005)


def test_a_wrong_track_fails(tmp_path):
    wrong = load_robot("epuck", track=0.070)  # the true track is 0.053 m
    r = _run(wrong, tmp_path)
    assert _status(r, "track") == "FAIL"
    assert r.verdict == "FAIL"
    assert r.measured["track_m"] == pytest.approx(0.053, rel=0.01)  # measured from the physics, not the spec
    right = _run("epuck", tmp_path)
    assert _status(right, "track") == "PASS"


@pytest.mark.slow  # 11 s: a full calibration at zero tolerance (CI's budget); the drift figures' derivation
# is tests/test_planted_bugs.py's
def test_tolerances_decide_drift_and_unknown_ones_are_refused(tmp_path):
    r = _run("epuck", tmp_path, tolerances={"drift_pass_deg_per_min": 0.0, "drift_warn_deg_per_min": 0.0})
    assert _status(r, "drift") == "FAIL"  # any drift at all fails at zero tolerance
    with pytest.raises(RobotError, match="unknown calibration tolerance"):
        _run("epuck", tmp_path, tolerances={"radius": 0.1})


@pytest.mark.slow  # 19 s: two full calibrations at 10 and 100 iterations (CI's 10-minute budget)
def test_compare_iterations_warns_when_results_move(tmp_path):
    r = _run("epuck", tmp_path, compare_iterations=True, tolerances={"compare_rel": 0.0,
                                                                    "compare_drift_deg_per_min": 0.0})
    assert r.compare["solver_iterations"] == 2 * r.settings["physics"]["solver_iterations"]
    assert _status(r, "iterations_drift") == "WARN"
    assert r.verdict in ("WARN", "FAIL")


def test_cache_hit_then_miss_when_the_file_changes(tmp_path):
    path = write(tmp_path, "calbot.urdf", _two_wheeler())
    first = _run(path, tmp_path)
    second = _run(path, tmp_path)
    assert (first.cached, second.cached) == (False, True)
    assert second.measured["track_m"] == first.measured["track_m"]
    files = list((tmp_path / "cache").iterdir())
    assert [f.suffix for f in files] == [".json"]
    json.loads(files[0].read_text())  # plain JSON, no pickle
    path.write_text(_two_wheeler(comment="edited"))
    assert _run(path, tmp_path).cached is False
    assert _run(path, tmp_path, cache=False).cached is False


def test_a_new_physics_version_measures_again(tmp_path, monkeypatch):
    """A calibration cached before the world drove differently (robots.physics.PHYSICS_VERSION)
    is not reused."""
    import robots.calibrate as cal

    path = write(tmp_path, "calbot.urdf", _two_wheeler())
    assert _run(path, tmp_path).cached is False
    assert _run(path, tmp_path).cached is True
    monkeypatch.setattr(cal, "PHYSICS_VERSION", cal.PHYSICS_VERSION + 1)
    assert _run(path, tmp_path).cached is False


def test_cli_json_has_the_required_keys(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PSSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cal, "DEFAULT_DURATIONS", SHORT)
    assert main(["robots", "calibrate", "epuck", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("radius_m", "track_m"):
        assert set(d[key]) >= {"file", "measured"}
    # the figures are the ones the JSON's own segments give (issue 27: only their types were checked)
    spec = load_robot("epuck")
    assert d["radius_m"]["file"] == pytest.approx(spec.wheel_radius) and d["track_m"]["file"] == pytest.approx(spec.track)
    assert d["radius_m"]["measured"] == pytest.approx(spec.wheel_radius, rel=0.02)
    segs, v = d["segments"], d["settings"]["v"]
    st = segs[0]
    assert st["kind"] == "straight" and st["seconds"] == pytest.approx(SHORT["straight_s"])
    drifts = [math.degrees(th) / (st["seconds"] / 60.0) for th in st["dtheta"]]  # deg/min per robot
    assert d["drift_deg_per_min"] == pytest.approx(max(drifts, key=abs), rel=1e-9, abs=1e-12)  # the worse robot
    assert d["lateral_drift_m"] == pytest.approx(max(st["lateral"], key=abs), rel=1e-9, abs=1e-15)
    assert d["speed_ratio"] == pytest.approx(sum(ds / (v * st["seconds"]) for ds in st["ds"]) / len(st["ds"]),
                                             rel=1e-9)
    arcs = [sg for sg in segs if sg["kind"] == "arc"]
    gains = [sum(abs(sg["dtheta"][i]) for sg in arcs) / sum(abs(sg["planned_turn"]) for sg in arcs)
             for i in range(len(st["ds"]))]
    assert d["turn_gain"] == pytest.approx(sum(gains) / len(gains), rel=1e-9)
    order = {"PASS": 0, "SKIP": 0, "WARN": 1, "FAIL": 2}  # the worst line is the verdict
    assert d["verdict"] == max((c["status"] for c in d["checks"]), key=order.__getitem__)
    assert d["lines"] == [c["line"] for c in d["checks"]] and all(
        ln.startswith(f"{c['status']} ") for ln, c in zip(d["lines"], d["checks"]))
    drift_line = next(ln for ln in d["lines"] if " drift: " in ln)
    assert f"{d['drift_deg_per_min']:+.3f} deg/min" in drift_line
    assert (tmp_path / "calibrate").is_dir()  # the cache went under PSSIM_CACHE_DIR
    assert main(["robots", "calibrate", "epuck", "--track", "0.07", "--strict"]) == 1
    out = capsys.readouterr().out
    assert "FAIL track" in out and "None" not in out


@pytest.mark.parametrize("argv, message", [
    (["robots", "calibrate", "nosuchbot"], "unknown robot 'nosuchbot'"),
    (["robots", "calibrate", "missing/bot.urdf"], "does not exist"),
    (["robots", "calibrate", "epuck", "--tol", "drift=1"], "--tol"),
    (["robots", "calibrate", "epuck", "--speed", "5"], "cannot drive"),
])
def test_cli_bad_input_is_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
