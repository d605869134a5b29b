"""The robot model read from the wheels' collision shapes (issue 8, item 2): rolled joint
frames, offset collisions, sphere wheels, flipped axes, per-side radii, skid steer's effective
track, and pybullet_data's husky."""

import json
import logging
import os

import numpy as np
import pybullet_data
import pytest
from robot_stage import drive_straight, far_apart, stage
from robot_urdfs import robot, variant_robot, wheel, write

from robots.errors import RobotError
from robots.spec import inspect_urdf, load_robot
from robots.world import PyBulletWorld, robot_scenario

HUSKY = os.path.join(pybullet_data.getDataPath(), "husky", "husky.urdf")


@pytest.mark.parametrize("rolled", [True, False])
@pytest.mark.parametrize("flip_right", [False, True])
def test_track_from_the_contact_points_not_the_joints(tmp_path, rolled, flip_right):
    # joints at +/-58 mm, wheel cylinders 12 mm outboard: the wheels touch the ground 140 mm apart
    text = variant_robot(y_joint=0.058, offset=0.012, radius=0.03, rolled=rolled, flip_right=flip_right)
    s = inspect_urdf(write(tmp_path, "a.urdf", text))
    assert s.track == pytest.approx(0.140, abs=1e-9) and s.effective_track_m == s.track
    assert s.track_joints_m == pytest.approx(0.116, abs=1e-9)
    assert s.wheel_radii == pytest.approx((0.03, 0.03)) and s.contact_z_m == pytest.approx(0.0, abs=1e-9)
    assert s.left_signs == (1,) and s.right_signs == ((-1,) if flip_right else (1,))
    assert not s.warnings


def test_sphere_wheels(tmp_path):
    s = inspect_urdf(write(tmp_path, "a.urdf", variant_robot(kind="sphere", radius=0.015, y_joint=0.04,
                                                             offset=0.005, rolled=True)))
    assert s.wheel_radius == pytest.approx(0.015) and s.track == pytest.approx(0.09)


def test_cylinder_across_the_axis_is_refused(tmp_path):
    # the wheel cylinder stands upright (no rotation onto the axis): not a wheel that rolls on its rim
    upright = '<cylinder radius="0.02" length="0.005"/>'
    text = robot(wheel("l", 0.03, geometry=upright), wheel("r", -0.03, geometry=upright)).replace(
        'rpy="1.5708 0 0"', 'rpy="0 0 0"')
    p = write(tmp_path, "a.urdf", text)
    with pytest.raises(RobotError, match="off the joint axis.*--wheel-radius") as err:
        inspect_urdf(p)
    assert "\n" not in str(err.value)
    assert inspect_urdf(p, wheel_radius=0.02).track == pytest.approx(0.06)


def test_unequal_radii_are_kept_per_side_with_a_warning(tmp_path, caplog):
    p = write(tmp_path, "a.urdf", variant_robot(radius=0.0300, radius_right=0.0305))
    with caplog.at_level(logging.WARNING, logger="robots.spec"):
        s = inspect_urdf(p)
    assert s.wheel_radii == (0.0300, 0.0305) and s.wheel_radius == pytest.approx(0.03025)
    assert s.max_speed == pytest.approx(10.0 * 0.0300)  # the smaller wheel reaches the limit first
    assert len(s.warnings) == 1 and "30.00 mm and 30.50 mm" in s.warnings[0]
    assert "radii differ" in caplog.text
    assert "wheel_radius_left_m" in s.to_dict() and s.to_dict()["warnings"] == list(s.warnings)
    assert not inspect_urdf(write(tmp_path, "b.urdf", variant_robot(radius=0.03))).warnings


def _straight(path, periods, **overrides):
    spec = inspect_urdf(path, **overrides)
    world = PyBulletWorld(robot_scenario(spec, 2, v=0.1, steps=periods), path, robot_overrides=overrides or None,
                          monitors=())
    try:
        world.reset(0)
        stage(world, far_apart(2))
        return drive_straight(world, periods)
    finally:
        world.close()


def test_unequal_radii_drive_straight_after_the_per_side_conversion(tmp_path):
    p = write(tmp_path, "a.urdf", variant_robot(radius=0.0300, radius_right=0.0305, y_joint=0.05))
    yaw, _ = _straight(p, 300)  # 30 s at 0.1 m/s
    assert np.all(np.abs(yaw) < 0.5)
    # the same robot driven with the mean radius on both wheels veers (about 28 degrees)
    yaw_mean, lateral = _straight(p, 300, wheel_radius=0.03025)
    assert np.all(np.abs(yaw_mean) > 10) and np.all(np.abs(lateral) > 0.3)


def test_effective_track_is_what_the_drive_uses(tmp_path):
    text = robot(*(wheel(f"w{i}", y, x=x) for i, (x, y) in enumerate([(0.03, 0.04), (-0.03, 0.04),
                                                                         (0.03, -0.04), (-0.03, -0.04)])))
    p = write(tmp_path, "skid.urdf", text)
    geo = inspect_urdf(p)
    assert geo.skid_steer and geo.effective_track_m == geo.track == pytest.approx(0.08)
    cal = inspect_urdf(p, effective_track=0.12)
    assert cal.track == pytest.approx(0.08) and cal.effective_track_m == 0.12
    assert cal.override_kwargs() == {"effective_track": 0.12}
    assert cal.max_turn_rate(0.0) == pytest.approx(geo.max_turn_rate(0.0) * 0.08 / 0.12)
    sc = robot_scenario(geo, 2, v=0.05, steps=10)
    for spec, b in ((geo, 0.08), (cal, 0.12)):
        world = PyBulletWorld(sc, spec, monitors=())  # a RobotSpec carries its overrides into the world
        try:
            world.reset(0)
            assert world.spec.effective_track_m == b
            world.apply_turns(np.array([0.02, -0.02]))
            wl, wr = world._sent[0, 0], world._sent[0, 2]
            assert (wr - wl) * geo.wheel_radius == pytest.approx(0.2 * b)  # omega b = (w_r - w_l) r
        finally:
            world.close()


@pytest.mark.parametrize("name", ["epuck", "thymio", "burger", "kilobot"])
def test_shipped_robots_contact_track_equals_joint_track(name):
    s = load_robot(name)  # their cylinders sit on the joint axes: nothing may move
    assert s.track == pytest.approx(s.track_joints_m) and s.wheel_radius_left_m == s.wheel_radius_right_m
    assert set(s.ground_links) == {"front_caster", "rear_caster"} and not s.warnings


def test_husky_from_pybullet_data_inspects():
    with pytest.raises(RobotError, match="--max-wheel-speed .*--max-effort") as err:
        inspect_urdf(HUSKY)
    assert "\n" not in str(err.value)
    s = inspect_urdf(HUSKY, max_wheel_speed=10.0, max_effort=50.0)
    assert s.skid_steer and s.wheel_radius == pytest.approx(0.17775) and s.track == pytest.approx(0.5708)
    assert len(s.substitutions) == 2 and all("imu_joint" in x for x in s.substitutions)
    assert "base_link" not in s.ground_links  # its box ends 136 mm above the ground
    assert dict(s.link_clearance_m)["base_link"] == pytest.approx(0.13616, abs=1e-5)


def test_husky_validates_at_a_tiny_size(tmp_path, capsys):
    from pssim.cli import main

    out = tmp_path / "v"
    args = ["validate", "--robot", HUSKY, "--n", "9", "--seeds", "1", "--steps", "10", "--out", str(out),
            "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "--max-wheel-speed" in err and "--max-effort" in err and len(err.splitlines()) == 1
    # a tiny run cannot decide anything: the scenario check is told to warn, not refuse
    assert main(args + ["--max-wheel-speed", "10", "--max-effort", "50", "--short-run", "warn"]) in (0, 1)
    assert (out / "validation.json").is_file()
    report = json.loads((out / "validation.json").read_text())
    # skid steer: the drive uses the calibrated effective track, and the calibration, checked
    # again with it, passes its track line
    note = report["scenario_notes"]["effective_track"]
    assert note.startswith("skid steer") and "geometric 570.8 mm" in note
    assert "Drive: skid steer" in (out / "validation.md").read_text()
    track_lines = [x for x in report["calibration"]["lines"] if "effective track" in x]
    assert track_lines and all(x.startswith("PASS") for x in track_lines), track_lines
