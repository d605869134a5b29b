"""The PyBullet monitors (contacts, stuck, tipped, saturation): each counts what it should,
and attaching them never changes a trajectory."""

import logging
import math

import numpy as np
import pytest

from pssim.config import ScenarioConfig
from pssim.policy import Policy, target_seeking_H
from pssim.rollout import rollout
from robots._pb import pb
from robots.drive import wheel_speeds
from robots.monitors import (
    SUMMARY_KEYS,
    ContactMonitor,
    StuckMonitor,
    TippedMonitor,
    TurnMonitor,
    default_monitors,
)
from robots.physics import PhysicsConfig
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario

TWO = ScenarioConfig(N=2, R0=0.5, target=(3.0, 0.0), v=0.1, dt=0.1, steps=40, arrival_radius=0.2,
                     min_separation=0.08)


@pytest.fixture(scope="module")
def epuck():
    return load_robot("epuck")


def place(w, i, x, y, yaw=0.0, roll=0.0, z=None):
    """Put robot i at (x, y) facing yaw (its base height kept unless z is given)."""
    b = w.body_ids[i]
    z0 = pb.getBasePositionAndOrientation(b, physicsClientId=w.client)[0][2] if z is None else z
    pb.resetBasePositionAndOrientation(b, [x, y, z0], pb.getQuaternionFromEuler([roll, 0, yaw]),
                                       physicsClientId=w.client)


def drive(w, periods, turns=None):
    turns = np.zeros(w.n_agents) if turns is None else turns
    for _ in range(periods):
        w.apply_turns(turns)
        w.step()


def test_head_on_contact_onsets_match_a_per_pair_query():
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, -0.1, 0.0, 0.0)
        place(w, 1, 0.1, 0.0, math.pi)
        touching = []
        for _ in range(30):
            drive(w, 1)
            # an independent count: the per-pair query instead of the monitor's whole-world one
            pts = pb.getContactPoints(bodyA=w.body_ids[0], bodyB=w.body_ids[1], physicsClientId=w.client)
            touching.append(any(c[8] <= w.physics.contact_distance for c in pts))
        s = w.physics_summary()
    onsets = sum(1 for a, b in zip([False] + touching, touching) if b and not a)
    assert onsets >= 1 and sum(touching) >= 10  # they meet and stay nose to nose
    assert s["contact_onsets"] == onsets
    assert s["contact_pair_periods"] == sum(touching)
    minutes = 30 * TWO.dt / 60
    assert s["contacts_per_robot_minute"] == pytest.approx(2 * onsets / (2 * minutes))


def test_robots_apart_have_no_contacts():
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, 0.0, 0.3, 0.0)
        place(w, 1, 0.0, -0.3, 0.0)  # parallel lanes, 0.6 m apart
        drive(w, 20)
        s = w.physics_summary()
    assert s["contact_onsets"] == 0 and s["contact_pair_periods"] == 0 and s["contacts_per_robot_minute"] == 0.0


def test_saturation_share_counts_only_commands_beyond_the_limit(epuck):
    sc = robot_scenario(epuck, n=4, steps=10)
    limit = epuck.max_turn_per_period(sc.v, sc.dt)
    turns = np.array([2.0 * limit, -3.0 * limit, 0.5 * limit, 0.0])  # two beyond, two within
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        drive(w, 6, turns)
        s = w.physics_summary()
        w.reset(0)
        drive(w, 6, np.array([0.9, -0.9, 0.5, 0.0]) * limit)
        within = w.physics_summary()
    assert s["saturated_fraction"] == 0.5
    # the saturated turns are planned smaller: exactly what the wheel maths says
    _, _, sat, planned = wheel_speeds(sc.v, turns, sc.dt, epuck.wheel_radius, epuck.track, epuck.max_wheel_speed)
    assert sat.tolist() == [True, True, False, False]
    expected = np.sum(planned * np.sign(turns)) / np.sum(np.abs(turns))
    assert s["turn_planned_over_commanded"] == pytest.approx(expected, rel=1e-12) and expected < 0.9
    assert within["saturated_fraction"] == 0.0
    assert within["turn_planned_over_commanded"] == pytest.approx(1.0, rel=1e-12)
    assert within["feasible_turn_achieved_over_commanded"] == pytest.approx(1.0, abs=0.05)


def test_turn_monitor_ignores_a_step_without_a_command(epuck):
    sc = robot_scenario(epuck, n=2, steps=5)
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        w.step()  # the reset's straight-line start, not a policy command
        s = w.physics_summary()
    assert s["periods"] == 1 and s["saturated_fraction"] is None and s["turn_achieved_over_commanded"] is None


def test_robot_on_its_side_is_tipped(epuck, caplog):
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, 0.0, 0.3, roll=math.pi / 2, z=epuck.footprint_radius + 0.005)
        place(w, 1, 0.0, -0.3)
        with caplog.at_level(logging.WARNING, logger="robots.monitors"):
            drive(w, 10)
        tipped = next(m for m in w.monitors if isinstance(m, TippedMonitor))
        assert w.up_z[0] < math.cos(math.radians(30)) < w.up_z[1]
        s = w.physics_summary()
    assert tipped.tipped == {0} and s["tipped_robots"] == 1
    assert sum("robot 0 tipped over" in r.getMessage() for r in caplog.records) == 1  # logged once


def test_robot_against_a_fixed_box_is_stuck():
    with PyBulletWorld(TWO, "epuck", PhysicsConfig(stuck_window_periods=10)) as w:
        w.reset(0)
        cid = w.client
        wall = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02, 0.2, 0.05], physicsClientId=cid)
        pb.createMultiBody(0, wall, basePosition=[0.06, 0.3, 0.05], physicsClientId=cid)  # Bullet's default groups
        place(w, 0, 0.0, 0.3, 0.0)  # nose against the wall
        place(w, 1, 0.0, -0.3, 0.0)  # free road
        drive(w, 30)
        stuck = next(m for m in w.monitors if isinstance(m, StuckMonitor))
        s = w.physics_summary()
        x0 = w.observe().positions[0, 0]
    assert x0 < 0.03  # the wall held it
    assert stuck.stuck.tolist() == [True, False]
    assert s["stuck_robots"] == 1 and 10 <= s["stuck_robot_periods"] <= 21


def _run(world_monitors, observers, seed=2):
    spec = load_robot("epuck")
    sc = robot_scenario(spec, n=8, steps=60)
    pol = Policy(target_seeking_H(15, turn=3))
    kw = {} if world_monitors else {"monitors": ()}
    with PyBulletWorld(sc, "epuck", **kw) as w:
        obs = observers(w)
        res = rollout(w, pol, 60, seed, observers=obs, record_positions_every=1)
        return res, w.physics_summary()


def test_attaching_monitors_changes_neither_trajectory_nor_figures():
    own, own_summary = _run(True, lambda w: [])  # the world runs its monitors itself
    bare, bare_summary = _run(False, lambda w: [])  # no monitors at all
    attached, _ = _run(False, default_monitors)  # the same monitors as rollout observers
    both, both_summary = _run(True, default_monitors)  # both at once
    for r in (bare, attached, both):
        assert np.array_equal(r.positions, own.positions) and np.array_equal(r.headings, own.headings)
    figures = {k: attached.extra[k] for k in SUMMARY_KEYS}
    assert figures == own_summary == both_summary
    assert {k: both.extra[k] for k in SUMMARY_KEYS} == own_summary
    assert own_summary["periods"] == 60 and own_summary["saturated_fraction"] > 0  # turn=3: beyond the limit
    assert bare_summary["periods"] == 60 and all(bare_summary[k] is None for k in SUMMARY_KEYS if k != "periods")


def test_summary_keeps_every_key_when_contacts_are_off(epuck):
    sc = robot_scenario(epuck, n=2, steps=5)
    with PyBulletWorld(sc, "epuck", PhysicsConfig(count_contacts=False)) as w:
        assert not any(isinstance(m, ContactMonitor) for m in w.monitors)
        assert any(isinstance(m, TurnMonitor) for m in w.monitors)
        w.reset(0)
        drive(w, 3)
        s = w.physics_summary()
    assert list(s) == list(SUMMARY_KEYS)
    assert s["contact_onsets"] is None and s["stuck_robots"] == 0 and s["saturated_fraction"] == 0.0


def test_reset_clears_the_monitors():
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, -0.1, 0.0, 0.0)
        place(w, 1, 0.1, 0.0, math.pi)
        drive(w, 25)
        assert w.physics_summary()["contact_onsets"] >= 1
        w.reset(0)
        s = w.physics_summary()
    assert s["periods"] == 0 and s["contact_onsets"] == 0 and s["stuck_robot_periods"] == 0


class FakeWorld:
    """What the monitors read from a world, set by hand (no physics)."""

    def __init__(self, n, v=0.1, dt=0.1):
        self.n_agents = n
        self.scenario = ScenarioConfig(N=n, R0=1.0, v=v, dt=dt, min_separation=0.01, arrival_radius=0.1)
        self.command = None
        self.up_z = np.ones(n)


def obs_at(t, positions, headings):
    from pssim.world import Observation
    p = np.asarray(positions, dtype=float)
    return Observation(t, p, np.asarray(headings, dtype=float), np.zeros(len(p)), np.zeros(2))


def unit(angles):
    a = np.asarray(angles, dtype=float)
    return np.column_stack([np.cos(a), np.sin(a)])


def test_turn_monitor_signs_the_achieved_turn_along_the_command():
    from robots.monitors import DriveCommand
    w = FakeWorld(3)
    m = TurnMonitor()
    m.on_reset(w, obs_at(0, np.zeros((3, 2)), unit([0.0, 1.0, 2.0])))
    cmd = np.array([0.05, -0.05, 0.05])
    w.command = DriveCommand(cmd, np.array([0.05, -0.05, 0.04]), np.array([False, False, True]))
    # robot 0 turns as asked, robot 1 the wrong way, robot 2 (saturated) half of it
    m.on_step(w, obs_at(1, np.zeros((3, 2)), unit([0.05, 1.05, 2.025])))
    r = m.result()
    assert r["saturated_fraction"] == pytest.approx(1 / 3)
    assert r["turn_achieved_over_commanded"] == pytest.approx((0.05 - 0.05 + 0.025) / 0.15)
    assert r["turn_planned_over_commanded"] == pytest.approx(0.14 / 0.15)
    assert r["turn_achieved_over_planned"] == pytest.approx(0.025 / 0.14)
    assert r["feasible_turn_achieved_over_commanded"] == pytest.approx(0.0, abs=1e-12)  # +0.05 and -0.05


def test_stuck_monitor_threshold_and_window():
    w = FakeWorld(2, v=0.1, dt=0.1)  # v T = 0.01 m per period
    m = StuckMonitor(window_periods=5, fraction=0.1)  # stuck: < 0.1 * 0.01 * 5 = 5 mm in 5 periods
    heads = unit([0.0, 0.0])
    m.on_reset(w, obs_at(0, np.zeros((2, 2)), heads))
    for t in range(1, 11):  # robot 0 crawls 0.9 mm per period (4.5 mm per window), robot 1 1.1 mm
        m.on_step(w, obs_at(t, [[0.0009 * t, 0.0], [0.0011 * t, 0.0]], heads))
        if t == 4:
            assert m.result()["stuck_robot_periods"] == 0  # not judged before a whole window
    r = m.result()
    assert m.stuck.tolist() == [True, False]
    assert r["stuck_robots"] == 1 and r["stuck_robot_periods"] == 6  # periods 5..10


def test_head_on_impact_speed_is_the_approach_speed():
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, -0.1, 0.0, 0.0)
        place(w, 1, 0.1, 0.0, math.pi)
        drive(w, 30)
        s = w.physics_summary()
    assert s["contact_onsets"] >= 1 and len(s["impact_speeds_m_s"]) == s["contact_onsets"]
    # both drive at 0.1 m/s towards each other: about 2 v at the first touch, never above 2.5 v
    assert 0.15 < s["impact_speeds_m_s"][0] < 0.25
    assert s["impact_speed_median_m_s"] <= s["impact_speed_p95_m_s"] <= max(s["impact_speeds_m_s"])


def test_apart_robots_have_no_impacts_and_keep_their_distance():
    with PyBulletWorld(TWO, "epuck") as w:
        w.reset(0)
        place(w, 0, 0.0, 0.3, 0.0)
        place(w, 1, 0.0, -0.3, 0.0)
        drive(w, 20)
        s = w.physics_summary()
    assert s["impact_speeds_m_s"] == [] and s["impact_speed_p95_m_s"] is None
    assert s["min_centre_distance_min_m"] == pytest.approx(0.6, abs=0.01)
    assert s["mean_speed_m_s"] == pytest.approx(0.1, rel=0.05) and s["stuck_time_share"] == 0.0


def test_distance_and_speed_monitors_on_any_world():
    from robots.monitors import DistanceMonitor, SpeedMonitor
    w = FakeWorld(3)
    d, sp = DistanceMonitor(), SpeedMonitor()
    heads = unit([0.0, 0.0, 0.0])
    for m in (d, sp):
        m.on_reset(w, obs_at(0, np.zeros((3, 2)), heads))
    from pssim.world import Observation
    for t, gap in enumerate([0.5, 0.2, 0.1, 0.3], start=1):
        o = Observation(t, np.array([[0.0, 0.0], [gap, 0.0], [0.0, 2.0]]), heads, np.array([0.1, 0.05, 0.0]),
                        np.zeros(2))
        d.on_step(w, o)
        sp.on_step(w, o)
    r = d.result()
    assert d.per_period == pytest.approx([0.5, 0.2, 0.1, 0.3])
    assert r["min_centre_distance_min_m"] == pytest.approx(0.1)
    assert r["min_centre_distance_median_m"] == pytest.approx(0.25)
    assert r["min_centre_distance_p5_m"] == pytest.approx(np.quantile([0.5, 0.2, 0.1, 0.3], 0.05))
    assert sp.result()["mean_speed_m_s"] == pytest.approx(0.05)


def test_stuck_time_share_counts_robot_time_not_robots():
    w = FakeWorld(2, v=0.1, dt=0.1)
    m = StuckMonitor(window_periods=5, fraction=0.1)
    heads = unit([0.0, 0.0])
    m.on_reset(w, obs_at(0, np.zeros((2, 2)), heads))
    for t in range(1, 11):  # robot 0 never moves, robot 1 drives at v
        m.on_step(w, obs_at(t, [[0.0, 0.0], [0.01 * t, 0.0]], heads))
    r = m.result()
    # periods 5..10 are judged (6), robot 0 stuck in all of them: 6 of 12 robot-periods
    assert r["stuck_robots"] == 1 and r["stuck_time_share"] == pytest.approx(0.5)
