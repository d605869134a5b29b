"""Steering-to-wheels maths."""

import math

import numpy as np
import pytest

from robots.drive import body_motion, wheel_speeds

R, B, WMAX = 0.0205, 0.053, 2 * math.pi


def test_straight_line_gives_equal_wheels():
    wl, wr, sat, planned = wheel_speeds(0.1, np.zeros(3), 0.1, R, B, WMAX)
    assert np.allclose(wl, 0.1 / R) and np.array_equal(wl, wr)
    assert not sat.any() and np.allclose(planned, 0)


def test_turning_in_place_gives_opposite_wheels():
    wl, wr, sat, planned = wheel_speeds(0.0, np.array([0.05]), 0.1, R, B, WMAX)
    assert wl[0] == pytest.approx(-wr[0]) and wr[0] > 0
    assert planned[0] == pytest.approx(0.05)


def test_left_turn_speeds_up_the_right_wheel():
    # the policy's convention: + = left (counter-clockwise)
    wl, wr, _, _ = wheel_speeds(0.1, np.array([0.05, -0.05]), 0.1, R, B, WMAX)
    assert wr[0] > wl[0] and wr[1] < wl[1]
    v, omega = body_motion(wl, wr, R, B)
    assert np.allclose(v, 0.1) and np.allclose(omega, [0.5, -0.5])


def test_feasible_command_is_exact():
    d = math.radians(5)
    wl, wr, sat, planned = wheel_speeds(0.1, np.array([d]), 0.1, R, B, WMAX)
    assert not sat[0] and planned[0] == pytest.approx(d)


@pytest.mark.parametrize("mode", ["curvature", "clip"])
def test_saturation_keeps_the_wheel_limit(mode):
    d = np.radians([35.0, -35.0, 2.0])
    wl, wr, sat, planned = wheel_speeds(0.1, d, 0.1, R, B, WMAX, mode)
    assert list(sat) == [True, True, False]
    assert np.all(np.maximum(abs(wl), abs(wr)) <= WMAX + 1e-12)
    assert np.all(np.abs(planned[:2]) < np.abs(d[:2])) and np.all(np.sign(planned) == np.sign(d))
    if mode == "curvature":  # same curvature omega / v as commanded
        v, omega = body_motion(wl, wr, R, B)
        assert np.allclose(omega[:2] / v[:2], d[:2] / 0.1 / 0.1)
    else:  # the inner wheel keeps its commanded speed
        assert wl[0] == pytest.approx((0.1 - d[0] / 0.1 * B / 2) / R)


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="saturation"):
        wheel_speeds(0.1, np.zeros(1), 0.1, R, B, WMAX, "magic")


def test_per_robot_speeds_and_any_shape():
    turn_rad = np.radians([[2.0, -3.0], [35.0, 0.0]])
    v = np.array([[0.1, 0.05], [0.1, 0.0]])
    wl, wr, sat, planned = wheel_speeds(v, turn_rad, 0.1, R, B, WMAX)
    assert wl.shape == wr.shape == sat.shape == planned.shape == (2, 2)
    for i in range(2):
        for j in range(2):  # the same as one command at a time
            one = wheel_speeds(v[i, j], turn_rad[i:i + 1, j], 0.1, R, B, WMAX)
            assert (wl[i, j], wr[i, j], sat[i, j], planned[i, j]) == tuple(x[0] for x in one)
    assert sat.tolist() == [[False, False], [True, False]]


def test_clip_leaves_feasible_wheels_alone():
    d = np.radians([35.0, 2.0])
    wl, wr, sat, _ = wheel_speeds(0.1, d, 0.1, R, B, WMAX, "clip")
    ref_l, ref_r, _, _ = wheel_speeds(0.1, d[1:], 0.1, R, B, WMAX, "curvature")
    assert sat.tolist() == [True, False]
    assert wr[0] == WMAX and (wl[1], wr[1]) == (ref_l[0], ref_r[0])


def test_per_side_radii_drive_straight():
    # 30.0 and 30.5 mm wheels: each side gets v / r_side, so both contact points roll at v
    r = (0.0300, 0.0305)
    wl, wr, sat, planned = wheel_speeds(0.1, np.zeros(2), 0.1, r, B, 100.0)
    assert wl == pytest.approx(0.1 / r[0]) and wr == pytest.approx(0.1 / r[1])
    assert np.allclose(planned, 0.0, atol=1e-15)
    v, omega = body_motion(wl, wr, r, B)
    assert np.allclose(v, 0.1) and np.allclose(omega, 0.0, atol=1e-12)
    # the mean radius on both sides would turn: the check above can fail
    _, omega_mean = body_motion(*wheel_speeds(0.1, np.zeros(1), 0.1, 0.03025, B, 100.0)[:2], r, B)
    assert abs(omega_mean[0]) > 0.01


def test_per_side_radii_turns_are_exact():
    r = (0.0300, 0.0305)
    d = math.radians(3)
    wl, wr, sat, planned = wheel_speeds(0.1, np.array([d, -d]), 0.1, r, B, 100.0)
    v, omega = body_motion(wl, wr, r, B)
    assert np.allclose(v, 0.1) and np.allclose(omega * 0.1, [d, -d]) and np.allclose(planned, [d, -d])
    # one radius or an equal pair: the same numbers
    one = wheel_speeds(0.1, np.array([d]), 0.1, R, B, WMAX)
    pair = wheel_speeds(0.1, np.array([d]), 0.1, (R, R), B, WMAX)
    assert all(np.array_equal(a, b) for a, b in zip(one, pair))


def test_per_side_saturation_keeps_both_wheels_in_the_limit():
    r = (0.0300, 0.0305)
    wl, wr, sat, planned = wheel_speeds(0.1, np.radians([0.0, 30.0]), 0.1, r, B, 3.0)
    assert sat.all() and np.all(np.maximum(abs(wl), abs(wr)) <= 3.0 + 1e-12)
    # straight at the limit: the smaller wheel saturates, the curvature (0) is kept
    v, omega = body_motion(wl, wr, r, B)
    assert omega[0] == pytest.approx(0.0, abs=1e-12) and v[0] == pytest.approx(3.0 * r[0])
