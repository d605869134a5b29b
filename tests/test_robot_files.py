"""Issue 23: robot files calibrated and validated as they are written.

Each test builds a synthetic URDF (tests/robot_urdfs.py builders) with one property a vendor
file may have: a caster or wheel with its own ``<contact>`` friction, a collision mesh that
cannot be found, wheels held off the ground, a robot that tips, motors too weak to move it,
a skid-steer robot too weak to skid."""

from __future__ import annotations

import json

import pytest

from pssim.cli import main
from robots import calibrate as cal
from robots.physics import PhysicsConfig
from robots.prepare import prepare_urdf
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario

from robot_urdfs import body, support, variant_robot, wheel_v, write

SHORT = {"settle_s": 0.5, "straight_s": 4.0, "spin_s": 2.0, "arc_s": 2.0}


def _run(path, tmp_path, **kw):
    return cal.calibrate(path, durations=SHORT, cache_path=tmp_path / "cache", **kw)


def _check(result, name):
    return next(c for c in result.checks if c["check"] == name)


def _with_contact(text: str, link: str, contact: str) -> str:
    """Insert a <contact> element into link ``link`` of a URDF text."""
    tag = f'<link name="{link}">'
    assert tag in text
    return text.replace(tag, f"{tag}<contact>{contact}</contact>", 1)


# -- item 1: contact parameters from the file -----------------------------------------------------
def _skid_file(tmp_path, contact: str | None):
    text = variant_robot(name="skidbot", supports=[support("skid", 0.03, kind="box", clearance=0.0)])
    if contact:
        text = _with_contact(text, "skid", contact)
        text = _with_contact(text, "left_wheel", '<lateral_friction value="0.02"/>')
    return write(tmp_path, "skidbot.urdf", text)


def _contacts(path, physics=None):
    spec = load_robot(path)
    w = PyBulletWorld(robot_scenario(spec, 2), path, physics or PhysicsConfig(), monitors=())
    try:
        w.reset(0)
        return {c["link"]: c for c in w.contacts}
    finally:
        w.close()


def test_file_contact_friction_is_used_and_reported(tmp_path):
    path = _skid_file(tmp_path, '<lateral_friction value="1.0"/><restitution value="0.3"/>')
    c = _contacts(path)
    assert c["skid"]["role"] == "caster"
    assert c["skid"]["lateral_friction"] == {"value": pytest.approx(1.0), "source": "file"}
    assert c["skid"]["restitution"] == {"value": pytest.approx(0.3), "source": "file"}
    assert c["left_wheel"]["lateral_friction"] == {"value": pytest.approx(0.02), "source": "file"}
    assert c["right_wheel"]["lateral_friction"] == {"value": pytest.approx(1.0), "source": "pssim default"}


def test_a_setting_overrides_the_file_and_says_so(tmp_path):
    path = _skid_file(tmp_path, '<lateral_friction value="1.0"/>')
    c = _contacts(path, PhysicsConfig(contact_overrides=("caster_friction",), wheel_friction=0.8))
    assert c["skid"]["lateral_friction"] == {"value": pytest.approx(0.0), "source": "setting"}
    assert c["left_wheel"]["lateral_friction"] == {"value": pytest.approx(0.8), "source": "setting"}
    ph = PhysicsConfig.from_dict(PhysicsConfig(contact_overrides=("caster_friction",)).to_dict())
    assert ph.contact_overrides == ("caster_friction",)


def test_a_dragging_skid_from_the_file_changes_the_calibration(tmp_path):
    """The skid's file friction 1.0 drags: the robot no longer drives like one with friction 0."""
    drag = _run(_skid_file(tmp_path, '<lateral_friction value="1.0"/>'), tmp_path, auto_solver=False)
    free = _run(write(tmp_path, "free.urdf", variant_robot(
        name="skidbot", supports=[support("skid", 0.03, kind="box", clearance=0.0)])), tmp_path, auto_solver=False)
    assert any(c["link"] == "skid" and c["lateral_friction"]["source"] == "file" for c in drag.contacts)
    moved = [abs(drag.measured[k] - free.measured[k]) for k in ("turn_gain", "speed_ratio")]
    assert max(moved) > 0.02 or abs(drag.measured["drift_deg_per_min"] - free.measured["drift_deg_per_min"]) > 1.0


# -- item 2: missing collision geometry -----------------------------------------------------------
def _ghost_file(tmp_path):
    text = variant_robot(name="ghost")
    start = text.index('<collision><origin xyz="0 0 0.019"/>')
    end = text.index("</collision>", start) + len("</collision>")
    text = text[:start] + ('<collision><geometry><mesh filename="package://nowhere_pkg/meshes/base.stl"/>'
                           '</geometry></collision>') + text[end:]
    return write(tmp_path, "ghost.urdf", text)


def test_missing_collision_mesh_is_listed_by_prepare(tmp_path):
    prep = prepare_urdf(_ghost_file(tmp_path))
    prep.cleanup()
    assert prep.missing_collision == [{"link": "base_link", "filename": "package://nowhere_pkg/meshes/base.stl",
                                       "left": 0}]


def test_missing_collision_fails_calibration_unless_allowed(tmp_path, capsys, monkeypatch):
    path = _ghost_file(tmp_path)
    r = _run(path, tmp_path, auto_solver=False)
    assert r.checks[0]["check"] == "collision_geometry" and r.checks[0]["status"] == "FAIL"
    assert r.verdict == "FAIL" and "ghost" not in r.checks[0]["line"]
    ok = _run(path, tmp_path, auto_solver=False, allow_missing_collision=True)
    assert ok.checks[0]["status"] == "WARN" and ok.checks[0]["line"].startswith("WARN collision_geometry: ALLOWED")
    monkeypatch.setattr(cal, "DEFAULT_DURATIONS", SHORT)
    monkeypatch.setenv("PSSIM_CACHE_DIR", str(tmp_path))
    main(["robots", "calibrate", str(path), "--allow-missing-collision", "--fixed-solver"])
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("WARN collision_geometry: ALLOWED by --allow-missing-collision")
    main(["robots", "inspect", str(path)])
    assert "WARNING         collision mesh not found" in capsys.readouterr().out


def test_missing_collision_is_the_first_verdict_of_a_validation(tmp_path):
    from evaluation.validate import validate
    from pssim.policy import load_policy

    path = _ghost_file(tmp_path)
    kw = dict(n=9, seeds=1, steps=20, target=(1.5, 1.5), progress=False, calibrate=False, short_run="warn")
    rep = validate(load_policy(None), str(path), **kw)
    assert rep["verdicts"][0]["check"] == "collision_geometry" and rep["verdicts"][0]["outcome"] == "FAIL"
    assert rep["outcome"] == "FAIL"
    rep = validate(load_policy(None), str(path), allow_missing_collision=True, **kw)
    assert rep["verdicts"][0]["line"].startswith("PASS collision geometry: ALLOWED")


# -- item 3: health checks --------------------------------------------------------------------------
def _derived_skipped(r):
    return all(_check(r, k)["status"] == "SKIP" for k in ("radius_left", "track", "drift", "speed_ratio"))


def test_wheels_held_off_the_ground_fail_with_a_plain_cause(tmp_path):
    text = variant_robot(name="stilts", supports=[support("front_caster", 0.024, clearance=-0.004),
                                                  support("rear_caster", -0.024, clearance=-0.004)])
    r = _run(write(tmp_path, "stilts.urdf", text), tmp_path, auto_solver=False)
    c = _check(r, "wheels_on_ground")
    assert c["status"] == "FAIL" and "wheels not on the ground" in c["line"]
    assert r.verdict == "FAIL" and not r.health_ok and _derived_skipped(r)


def test_a_robot_that_tips_fails_upright(tmp_path):
    """A tall pole on two wheels, no casters: it falls over."""
    pole = ('<link name="base_link"><inertial><origin xyz="0.0 0 0.25"/><mass value="0.5"/>'
            '<inertia ixx="4e-3" ixy="0" ixz="0" iyy="4e-3" iyz="0" izz="1e-5"/></inertial>'
            '<collision><origin xyz="0 0 0.17"/><geometry><cylinder radius="0.01" length="0.3"/></geometry>'
            '</collision></link>')
    text = (f'<?xml version="1.0"?>\n<robot name="pole">{pole}'
            f'{wheel_v("left_wheel", 1, y_joint=0.05)}{wheel_v("right_wheel", -1, y_joint=0.05)}</robot>\n')
    r = _run(write(tmp_path, "pole.urdf", text), tmp_path, auto_solver=False)
    c = _check(r, "upright")
    assert c["status"] == "FAIL" and "tipped" in c["line"]
    assert r.verdict == "FAIL" and _derived_skipped(r)


def test_motors_too_weak_to_move_the_robot_stall(tmp_path, capsys, monkeypatch):
    text = variant_robot(name="weak", limit='<limit effort="0.00002" velocity="10.0"/>')
    path = write(tmp_path, "weak.urdf", text)
    r = _run(path, tmp_path, auto_solver=False)
    c = _check(r, "wheels_follow_commands")
    assert c["status"] == "FAIL" and "stalled: the wheels do not follow their commands" in c["line"]
    assert _check(r, "moving")["status"] == "FAIL" and _derived_skipped(r)
    monkeypatch.setattr(cal, "DEFAULT_DURATIONS", SHORT)
    monkeypatch.setenv("PSSIM_CACHE_DIR", str(tmp_path))
    main(["robots", "calibrate", str(path), "--fixed-solver"])
    out = capsys.readouterr().out
    assert "track, mm" in out and "n/a" in out and "diagnosis: stalled" in out


def test_a_healthy_robot_passes_every_health_check(tmp_path):
    r = _run(write(tmp_path, "ok.urdf", variant_robot(name="ok")), tmp_path, auto_solver=False)
    assert all(_check(r, k)["status"] == "PASS" for k in ("wheels_on_ground", "upright", "wheels_follow_commands",
                                                           "moving"))
    assert r.health_ok and r.measured["radius_m"] == pytest.approx(0.02, rel=0.02)


# -- item 5: solver settings chosen by calibration --------------------------------------------------
def test_calibration_raises_the_solver_until_the_drift_passes(tmp_path):
    path = write(tmp_path, "ok.urdf", variant_robot(name="ok"))
    r = _run(path, tmp_path, tolerances={"drift_pass_deg_per_min": 0.0})  # never passes: the whole ladder
    assert r.solver["raised"] and [t["solver_iterations"] for t in r.solver["tried"]][:2] == [30, 50]
    assert r.solver["chosen"]["solver_iterations"] >= 50
    assert r.settings["physics"]["solver_iterations"] == r.solver["chosen"]["solver_iterations"]
    assert _check(r, "solver")["line"].startswith("WARN solver: solver raised from 30 iterations")
    fixed = _run(path, tmp_path, tolerances={"drift_pass_deg_per_min": 0.0}, auto_solver=False)
    assert not fixed.solver["raised"] and fixed.settings["physics"]["solver_iterations"] == 30


def test_validate_runs_with_the_solver_calibration_chose():
    from evaluation.validate.calibration import calibrated_physics

    notes: dict = {}
    calib = {"result": {"solver": {"raised": True, "line": "solver raised from 30 iterations to 50",
                                   "chosen": {"solver_iterations": 50, "solver_residual_threshold": 1e-7}}}}
    ph = calibrated_physics(calib, PhysicsConfig(), notes)
    assert ph.solver_iterations == 50 and "solver raised" in notes["solver"]
    assert calibrated_physics({"result": {"solver": {"raised": False}}}, PhysicsConfig(), {}) == PhysicsConfig()


def test_residual_threshold_is_a_setting():
    assert PhysicsConfig().solver_residual_threshold == 1e-7
    assert PhysicsConfig(solver_residual_threshold=0.0).to_dict()["solver_residual_threshold"] == 0.0
    with pytest.raises(Exception, match="solver_residual_threshold"):
        PhysicsConfig(solver_residual_threshold=-1.0)


# -- item 6: skid steer, too little torque vs effective track --------------------------------------
def _skid4(effort: float) -> str:
    lim = f'<limit effort="{effort}" velocity="10.0"/>'
    wheels = "".join(wheel_v(f"{nm}_wheel", side, y_joint=0.05, limit=lim).replace(
        f'<origin xyz="0 {side * 0.05} 0.02"', f'<origin xyz="{x} {side * 0.05} 0.02"')
        for nm, side, x in (("fl", 1, 0.035), ("rl", 1, -0.035), ("fr", -1, 0.035), ("rr", -1, -0.035)))
    return f'<?xml version="1.0"?>\n<robot name="skid4">{body(radius=0.04, mass=0.3)}{wheels}</robot>\n'


def test_skid_steer_with_too_little_torque_is_told_apart_from_an_effective_track(tmp_path):
    weak = _run(write(tmp_path, "weak4.urdf", _skid4(0.002)), tmp_path, auto_solver=False)
    assert load_robot(tmp_path / "weak4.urdf").skid_steer
    assert "too little torque to skid" in weak.diagnosis
    assert weak.verdict == "FAIL"
    import re

    from cli_run import cli

    named = set(re.findall(r"--[a-z-]+", weak.diagnosis))  # the option the hint names exists on calibrate
    help_text = cli("robots", "calibrate", "--help")[1]
    assert named and all(re.search(rf"{o}\b", help_text) for o in named), named
    strong = _run(write(tmp_path, "strong4.urdf", _skid4(0.5)), tmp_path, auto_solver=False)
    assert strong.health_ok and "effective track" in strong.diagnosis
    assert _check(strong, "spread_track")["status"] in ("PASS", "WARN")
    json.dumps(strong.to_dict())


def test_unequal_wheels_on_parallel_axles_are_allowed_with_a_warning(tmp_path):
    """Issue 23 item 7: wheels of 30 and 35 mm, each joint at its own radius (a 5 mm height
    offset), both touching the ground: read, warned, each side converted with its own radius.
    The same offset with equal wheels (one wheel in the air) is still refused."""
    from robots.spec import RobotError, inspect_urdf
    from robot_urdfs import robot, wheel

    ok = robot(wheel("left_wheel", 0.04, geometry='<cylinder radius="0.030" length="0.005"/>', z=0.030),
               wheel("right_wheel", -0.04, geometry='<cylinder radius="0.035" length="0.005"/>', z=0.035))
    spec = inspect_urdf(write(tmp_path, "unequal.urdf", ok))
    assert spec.wheel_radius_left_m == pytest.approx(0.030) and spec.wheel_radius_right_m == pytest.approx(0.035)
    assert any("axles parallel but not common" in w for w in spec.warnings)
    bad = robot(wheel("left_wheel", 0.04, geometry='<cylinder radius="0.030" length="0.005"/>', z=0.030),
                wheel("right_wheel", -0.04, geometry='<cylinder radius="0.030" length="0.005"/>', z=0.035))
    with pytest.raises(RobotError, match="would not touch the ground"):
        inspect_urdf(write(tmp_path, "lifted.urdf", bad))
