"""Issue 23, items 4 and 9: every bad robot file gets one clear line and exit 2, and a suspect one
a warning that names the link.

Each test writes a synthetic URDF (tests/robot_urdfs.py builders) and runs ``pssim robots inspect``
in-process (no PyBullet, cheap); the calibration ones are marked slow."""

from __future__ import annotations

import warnings

import pytest

from robots import calibrate as cal

from robot_urdfs import diff_drive, write
from cli_run import cli

SHORT = {"settle_s": 0.5, "straight_s": 4.0, "spin_s": 2.0, "arc_s": 2.0}
BASE_MASS, WHEEL_MASS = '<mass value="0.1"/>', '<mass value="0.01"/>'
BASE_COLLISION = ('<collision><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.035" length="0.04"/>'
                  '</geometry></collision>')


def refused(path, needle: str) -> str:
    rc, _, err = cli("robots", "inspect", str(path))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("pssim: error:"), err
    assert needle in lines[0], lines[0]
    return lines[0]


def _joint(name, parent, child, jtype="fixed"):
    return f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/></joint>'


# -- item 4: zero mass --------------------------------------------------------------------------
def test_every_link_of_zero_mass_is_refused_naming_the_links(tmp_path):
    text = diff_drive().replace(BASE_MASS, '<mass value="0"/>').replace(WHEEL_MASS, '<mass value="0"/>')
    line = refused(write(tmp_path, "zero.urdf", text), "every link has zero or no mass")
    assert "'base_link', 'left_wheel', 'right_wheel'" in line and "static" in line


def test_no_inertial_anywhere_is_refused(tmp_path):
    text = diff_drive(base_inertial=False)
    text = text.replace(text[text.index("<inertial>"):text.index("</inertial>") + len("</inertial>")], "")
    assert "<inertial>" not in text
    refused(write(tmp_path, "none.urdf", text), "every link has zero or no mass")


def test_a_base_of_mass_zero_is_refused_as_static(tmp_path):
    line = refused(write(tmp_path, "zb.urdf", diff_drive().replace(BASE_MASS, '<mass value="0"/>')),
                   "the base link 'base_link' has mass 0")
    assert "fix it in place" in line


def test_a_bare_root_frame_is_looked_through_to_a_massless_base(tmp_path):
    # a vendor-style base_footprint (no inertial, no geometry) fixed to a base_link of mass 0
    text = diff_drive().replace(BASE_MASS, '<mass value="0"/>').replace(
        '<link name="base_link">', '<link name="base_footprint"/>' + _joint("fp", "base_footprint", "base_link")
        + '<link name="base_link">')
    refused(write(tmp_path, "fp.urdf", text), "the base link 'base_link' has mass 0")


def test_massless_wheels_on_a_heavy_base_are_accepted(tmp_path):
    rc, out, err = cli("robots", "inspect", str(write(tmp_path, "w.urdf",
                                                          diff_drive().replace(WHEEL_MASS, '<mass value="0"/>'))))
    assert rc == 0 and "mass            0.1 kg" in out, err


@pytest.mark.parametrize("case, edit, needle", [
    ("negative mass", (BASE_MASS, '<mass value="-0.1"/>'), "out of range"),
    ("NaN mass", (BASE_MASS, '<mass value="nan"/>'), "not finite"),
    ("inf radius", ('radius="0.02"', 'radius="inf"'), "not finite"),
    ("NaN joint origin", ('xyz="0.0 0.03 0.02"', 'xyz="0.0 nan 0.02"'), "not finite"),
    ("NaN axis", ('<axis xyz="0 1 0"/>', '<axis xyz="0 nan 0"/>'), "not finite"),
    ("NaN limit", ('velocity="6.0"', 'velocity="nan"'), "not finite"),
    ("loop to the root", ("</robot>", _joint("loop", "left_wheel", "base_link") + "</robot>"), "loop"),
    ("loop off the tree", ("</robot>", '<link name="a"/><link name="b"/>' + _joint("ab", "a", "b")
                           + _joint("ba", "b", "a") + "</robot>"), "loop"),
    ("self loop", ("</robot>", '<link name="a"/>' + _joint("aa", "a", "a") + "</robot>"), "to itself"),
    ("missing base", ('<parent link="base_link"/>', '<parent link="chassis"/>'), "does not declare"),
    ("two roots", ("</robot>", '<link name="orphan"/></robot>'), "2 root links"),
    ("duplicated child", ("</robot>", _joint("dup", "base_link", "left_wheel") + "</robot>"),
     "link 'left_wheel' is the child of two joints"),
])
def test_bad_files_get_one_line_and_exit_2(tmp_path, case, edit, needle):
    text = diff_drive()
    assert edit[0] in text, case
    refused(write(tmp_path, "bad.urdf", text.replace(edit[0], edit[1], 1)), needle)


# -- item 9: a collision shape much larger than the visual one ------------------------------------
def _big_collision(scale: float) -> str:
    visual = BASE_COLLISION.replace("collision>", "visual>")
    big = BASE_COLLISION.replace('radius="0.035"', f'radius="{0.035 * scale:g}"')
    return diff_drive().replace(BASE_COLLISION, visual + big)


def test_a_collision_shape_50_percent_larger_than_the_visual_is_warned_of(tmp_path):
    rc, out, _ = cli("robots", "inspect", str(write(tmp_path, "big.urdf", _big_collision(1.5))))
    warned = [ln for ln in out.splitlines() if "WARNING" in ln and "collision cylinder" in ln]
    assert rc == 0 and len(warned) == 1, out
    assert "link 'base_link'" in warned[0] and "52.5 mm" in warned[0] and "35.0 mm" in warned[0]
    assert "50% larger" in warned[0]


def test_matching_collision_and_visual_shapes_are_not_warned_of(tmp_path):
    rc, out, _ = cli("robots", "inspect", str(write(tmp_path, "same.urdf", _big_collision(1.1))))
    assert rc == 0 and "collision cylinder" not in out
    for name in ("epuck", "burger", "thymio", "kilobot"):
        rc, out, _ = cli("robots", "inspect", name)
        assert rc == 0 and "than the visual" not in out, name


@pytest.mark.slow
def test_calibration_repeats_the_collision_size_warning(tmp_path):
    r = cal.calibrate(write(tmp_path, "big.urdf", _big_collision(1.5)), durations=SHORT,
                      cache_path=tmp_path / "cache", auto_solver=False)
    lines = [c["line"] for c in r.checks if c["check"] == "collision_size"]
    assert lines and lines[0].startswith("WARN collision_size: link 'base_link'") and "52.5 mm" in lines[0]
    assert r.verdict in ("WARN", "FAIL")


@pytest.mark.slow
def test_calibration_of_a_static_robot_refuses_before_measuring(tmp_path):
    from robots.errors import RobotError
    text = diff_drive().replace(BASE_MASS, '<mass value="0"/>')
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(RobotError, match="has mass 0"):
            cal.calibrate(write(tmp_path, "zb.urdf", text), durations=SHORT, cache_path=tmp_path / "cache")
