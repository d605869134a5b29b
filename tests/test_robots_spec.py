"""URDF introspection of the shipped robots and of broken files."""

import math

import pytest
from robot_urdfs import diff_drive, robot, wheel, write

from robots.errors import RobotError
from robots.spec import inspect_urdf, load_robot, resolve_robot, shipped_robots

EXPECTED = {  # name: (wheel radius, track, top speed)
    "epuck": (0.0205, 0.053, 0.1288),
    "thymio": (0.0215, 0.095, 0.200),
    "burger": (0.033, 0.160, 0.220),
    "kilobot": (0.005, 0.024, 0.012),
}


def test_ships_at_least_three_robots():
    assert {"epuck", "thymio", "burger"} <= set(shipped_robots())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shipped_robot(name):
    s = load_robot(name)
    r, b, vmax = EXPECTED[name]
    assert s.name == name
    assert s.wheel_radius == pytest.approx(r) and s.track == pytest.approx(b)
    assert s.max_speed == pytest.approx(vmax, rel=2e-3)
    assert s.left_joints == ("left_wheel_joint",) and s.right_joints == ("right_wheel_joint",)
    assert s.left_signs == (1,) and s.right_signs == (1,)
    assert s.footprint_radius > b / 2 and not s.massless_links and s.mass > 0


def test_epuck_official_figures():
    s = load_robot("epuck")
    assert s.mass == pytest.approx(0.150)
    assert 2 * s.footprint_radius == pytest.approx(0.070, abs=0.002)
    assert s.max_effort == pytest.approx(0.01)
    # physics.md: about 6.5 degrees per 0.1 s at 0.1 m/s
    assert math.degrees(s.max_turn_per_period(0.1, 0.1)) == pytest.approx(6.2, abs=0.3)
    assert s.max_turn_rate(0.2) < 0


def test_unknown_robot_name():
    with pytest.raises(RobotError, match="unknown robot 'nope'"):
        resolve_robot("nope")
    with pytest.raises(RobotError, match="does not exist"):
        resolve_robot("missing/file.urdf")


def test_no_wheels(tmp_path):
    p = write(tmp_path, "a.urdf", robot())
    with pytest.raises(RobotError, match="no continuous"):
        inspect_urdf(p)


def test_one_wheel(tmp_path):
    p = write(tmp_path, "a.urdf", robot(wheel("w", 0.03)))
    with pytest.raises(RobotError, match="only one wheel"):
        inspect_urdf(p)


def test_three_wheels_need_names(tmp_path):
    text = robot(wheel("l", 0.03), wheel("r", -0.03), wheel("c", 0.0, x=-0.03))
    p = write(tmp_path, "a.urdf", text)
    with pytest.raises(RobotError, match="3 lateral wheel joints.*left_joint"):
        inspect_urdf(p)
    s = inspect_urdf(p, left_joint="l_joint", right_joint="r_joint")
    assert s.track == pytest.approx(0.06) and "left_joint" in s.overrides


def test_four_wheels_are_skid_steer(tmp_path):
    text = robot(*(wheel(f"w{i}", y, x=x) for i, (x, y) in enumerate([(0.03, 0.04), (-0.03, 0.04),
                                                                         (0.03, -0.04), (-0.03, -0.04)])))
    s = inspect_urdf(write(tmp_path, "a.urdf", text))
    assert s.skid_steer and len(s.left_joints) == 2 and s.track == pytest.approx(0.08)


def test_flipped_axis_and_sides_by_position(tmp_path):
    text = robot(wheel("b", -0.03, axis="0 -1 0"), wheel("a", 0.03))
    s = inspect_urdf(write(tmp_path, "a.urdf", text))
    assert s.left_joints == ("a_joint",) and s.right_joints == ("b_joint",)
    assert s.right_signs == (-1,) and s.left_signs == (1,)


def test_mesh_wheels_need_an_override(tmp_path):
    mesh = '<mesh filename="wheel.stl"/>'
    text = robot(wheel("l", 0.03, geometry=mesh), wheel("r", -0.03, geometry=mesh))
    p = write(tmp_path, "a.urdf", text)
    with pytest.raises(RobotError, match="--wheel-radius"):
        inspect_urdf(p)
    assert inspect_urdf(p, wheel_radius=0.02).wheel_radius == 0.02


def test_missing_limits_need_overrides(tmp_path):
    text = robot(wheel("l", 0.03, limit=""), wheel("r", -0.03, limit=""))
    p = write(tmp_path, "a.urdf", text)
    with pytest.raises(RobotError, match="--max-wheel-speed"):
        inspect_urdf(p)
    s = inspect_urdf(p, max_wheel_speed=5.0, max_effort=0.02)
    assert s.max_wheel_speed == 5.0 and s.max_effort == 0.02


def test_wheels_not_on_a_common_axis(tmp_path):
    p = write(tmp_path, "a.urdf", robot(wheel("l", 0.03, x=0.03), wheel("r", -0.03, x=-0.03)))
    with pytest.raises(RobotError, match="common axis"):
        inspect_urdf(p)


def test_vertical_continuous_joint_is_not_a_wheel(tmp_path):
    p = write(tmp_path, "a.urdf", robot(wheel("turret", 0.0, axis="0 0 1")))
    with pytest.raises(RobotError, match="not a differential-drive"):
        inspect_urdf(p)


def test_missing_inertials_are_listed(tmp_path):
    p = write(tmp_path, "a.urdf", diff_drive(base_inertial=False))
    assert "base_link" in inspect_urdf(p).massless_links


def test_entity_expansion_is_refused(tmp_path):
    bomb = ('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">'
            '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;">]>\n<robot name="&c;"><link name="base_link"/></robot>\n')
    with pytest.raises(RobotError, match="entit"):
        inspect_urdf(write(tmp_path, "bomb.urdf", bomb))


def test_external_entity_is_refused(tmp_path):
    xxe = ('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
           '<robot name="x"><link name="&x;"/></robot>\n')
    with pytest.raises(RobotError):
        inspect_urdf(write(tmp_path, "xxe.urdf", xxe))


def test_not_a_urdf(tmp_path):
    with pytest.raises(RobotError, match="expected <robot>"):
        inspect_urdf(write(tmp_path, "a.urdf", "<sdf/>"))
    with pytest.raises(RobotError, match="well-formed"):
        inspect_urdf(write(tmp_path, "b.urdf", "<robot>"))
