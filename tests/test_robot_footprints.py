"""Issue 23, item 8: distances between robots are measured between their collision footprints
(convex hulls of the collision shapes in the ground plane), and a robot's reference point is its
axle midpoint.

Synthetic URDFs written by the tests: a TurtleBot3-like robot whose body box sits behind the root
origin (two of them nose to nose read 0.35 diameters by centre distance) and a sphere-wheel robot
whose axle is 20 mm ahead of the root origin (spinning in place drew a circle)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.validate.verdicts import DEFAULT_TOLERANCES, FAIL, PASS, closeness, verdicts
from robots.monitors import DistanceMonitor, footprint_gaps
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario

from robot_urdfs import support, variant_robot, write

SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)


def _boxbot(tmp_path):
    """Wheels at the root origin, a 140 x 140 mm body box centred 32 mm behind it (a TurtleBot3
    burger's collision box): its front face is 38 mm ahead of the origin."""
    text = variant_robot(name="boxbot", y_joint=0.08, body_radius=0.03,
                         supports=[support("rear_caster", -0.08)])
    box = '<origin xyz="-0.032 0 0.06"/><geometry><box size="0.14 0.14 0.08"/></geometry>'
    text = text.replace('<link name="base_link">', f'<link name="base_link"><visual>{box}</visual>'
                        f'<collision>{box}</collision>', 1)
    return write(tmp_path, "boxbot.urdf", text)


def _ahead_axle(tmp_path, ahead=0.02):
    """Sphere wheels whose axle is ``ahead`` metres ahead of the root origin."""
    text = variant_robot(name="ahead", kind="sphere", y_joint=0.05,
                         supports=[support("rear_caster", -0.03), support("front_caster", 0.045)])
    for y in ("0.05", "-0.05"):
        old = f'<origin xyz="0 {y} 0.02"'
        assert old in text
        text = text.replace(old, f'<origin xyz="{ahead} {y} 0.02"')
    return write(tmp_path, "ahead.urdf", text)


def test_footprint_gaps_apart_touching_and_overlapping():
    a = np.repeat(SQUARE[None], 5, axis=0)
    b = a + np.array([[2, 0], [1, 0], [0.8, 0], [2, 2], [0.5, 0.5]])[:, None, :]
    assert footprint_gaps(a, b) == pytest.approx([1.0, 0.0, -0.2, math.sqrt(2), -0.5])


def test_the_hull_covers_the_collision_shapes_and_the_axle_midpoint_is_read(tmp_path):
    spec = load_robot(_boxbot(tmp_path))
    hull = np.array(spec.footprint_hull_m)
    assert hull[:, 0].max() == pytest.approx(0.038) and hull[:, 0].min() < -0.08  # box front, caster back
    assert spec.axle_midpoint_m == pytest.approx((0.0, 0.0))
    assert load_robot(_ahead_axle(tmp_path)).axle_midpoint_m == pytest.approx((0.02, 0.0))
    for name in ("epuck", "burger", "thymio", "kilobot"):  # the shipped robots turn about their root origin
        assert load_robot(name).axle_midpoint_m == (0.0, 0.0)


def _monitor(world, poses):
    world.place_robots([p[:2] for p in poses], [p[2] for p in poses])
    m = DistanceMonitor()
    obs = world.observe()
    m.on_reset(world, obs)
    m.on_step(world, obs)
    return m.result()


def test_two_robots_nose_to_nose_are_measured_between_their_footprints(tmp_path):
    path = _boxbot(tmp_path)
    spec = load_robot(path)
    world = PyBulletWorld(robot_scenario(spec, 2), path, monitors=())
    try:
        world.reset(0)
        # noses 10 mm apart: root origins 2 x 38 + 10 = 86 mm apart, facing each other
        r = _monitor(world, [(0.0, 0.0, 0.0), (0.086, 0.0, math.pi)])
    finally:
        world.close()
    diameter = 2 * spec.footprint_radius
    assert r["min_centre_distance_min_m"] / diameter < 0.5  # what the old check judged: "overlapping"
    assert r["min_gap_min_m"] == pytest.approx(0.010, abs=1e-6)
    assert closeness({"nav_min_gap_p5_m": r["min_gap_min_m"]}, diameter) > 1.0


def test_the_reference_point_is_the_axle_midpoint_and_a_spin_stays_on_it(tmp_path):
    path = _ahead_axle(tmp_path)
    spec = load_robot(path)
    sc = robot_scenario(spec, 2, v=0.5 * spec.max_speed)
    world = PyBulletWorld(sc, path, monitors=())
    try:
        world.reset(0)
        world.place_robots([(0.0, 0.0), (0.5, 0.0)], [0.0, 1.0])
        world.set_speed_command(np.zeros(2))
        turn = 0.9 * spec.max_turn_per_period(0.0, sc.dt)
        pts = []
        for _ in range(20):
            world.apply_turns(np.array([turn, -turn]))
            pts.append(world.step().positions.copy())
        spun = math.degrees(20 * turn)
    finally:
        world.close()
    pts = np.array(pts[3:])  # (periods, 2, 2)
    spread = float(np.max(np.hypot(*np.moveaxis(pts - pts.mean(axis=0), -1, 0))))
    assert pts[0, 0] == pytest.approx([0.0, 0.0], abs=0.003)  # placed by its axle midpoint
    assert spun > 180 and spread < 0.003, spread  # the root origin, 20 mm behind, swings by 20 mm


def _runs(gap_d, centre_d, diameter, n=10):
    base = {"nav_contacts_per_robot_minute": 0.0, "nav_impact_speeds_m_s": [], "nav_saturated_fraction": 0.0,
            "nav_turn_achieved_over_planned": 1.0, "nav_stuck_time_share": 0.0, "tipped_robots": 0}
    rng = np.random.default_rng(0)
    p = [{**base, "nav_min_gap_p5_m": (gap_d + 0.01 * rng.standard_normal()) * diameter,
          "nav_min_centre_distance_p5_m": centre_d * diameter} for _ in range(n)]
    return {"kinematic": [dict(s) for s in p], "pybullet": p}


@pytest.mark.parametrize("gap_d, expected", [(0.0, PASS), (-0.3, FAIL)])
def test_the_verdict_judges_the_footprint_gap_and_can_fail(gap_d, expected):
    d = 0.2
    got = {v["check"]: v for v in verdicts(_runs(gap_d, 0.35, d), DEFAULT_TOLERANCES, v=0.05, diameter=d)}
    # touching robots whose centres are 0.35 diameters apart pass; overlapping ones fail
    assert got["min_centre_distance"]["outcome"] == expected, got["min_centre_distance"]["line"]
    assert "gap between collision footprints" in got["min_centre_distance"]["label"]


def test_a_summary_without_gaps_falls_back_to_centre_distance():
    assert closeness({"nav_min_centre_distance_p5_m": 0.18}, 0.2) == pytest.approx(0.9)
    assert closeness({}, 0.2) is None


def test_fifty_robots_broad_phase_agrees_with_every_pair():
    # the cost (about 0.1 ms per period for 50 e-pucks, against ~80 ms of PyBullet) is a
    # benchmark's to measure (benchmarks/bench_pybullet.py), not a timed assertion
    rng = np.random.default_rng(1)
    hull = np.array(load_robot("epuck").footprint_hull_m)

    class W:
        footprint_hull = hull

    class O:
        positions = rng.uniform(-0.4, 0.4, (50, 2))
        headings = np.stack([np.cos(a := rng.uniform(0, 6.3, 50)), np.sin(a)], axis=1)

    m = DistanceMonitor()
    m.on_reset(W(), O())
    m.on_step(W(), O())
    # brute force over every pair agrees with the broad phase
    pos, head = O.positions, O.headings
    world = pos[:, None, :] + np.stack([head[:, None, 0] * hull[:, 0] - head[:, None, 1] * hull[:, 1],
                                        head[:, None, 1] * hull[:, 0] + head[:, None, 0] * hull[:, 1]], axis=-1)
    iu, ju = np.triu_indices(50, 1)
    assert m.gap_per_period[-1] == pytest.approx(float(footprint_gaps(world[iu], world[ju]).min()))
