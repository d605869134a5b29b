"""Actuation and body variation (issue 11, item 2; docs/physics.md, section 17): the defaults are
today's runs bit for bit, the draws are seeded and leave the other streams alone, mass and
friction are really set in the engine, the torque limit and the speed drop act, wheel bias
curves the path in both worlds."""

import hashlib
import math

import numpy as np
import pybullet as pb
import pytest

from pssim.config import ActuationConfig, ConfigError, FaultConfig, PerceptionConfig
from pssim.faults import Actuation
from pssim.kinematic import KinematicWorld
from pssim.perception import Perception
from robots.actuation import link_indices
from robots.physics import PhysicsConfig
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario

SPEC = load_robot("epuck")
TRACK = SPEC.effective_track_m

#: sha256 of positions, headings and speeds of a fixed-turn run (tests/test_actuation.py:_digest),
#: recorded with the code before actuation and faults existed (commit 9a085ea); PyBullet's again
#: when the motors' force became the torque it names (24 x less with sub-steps, commit e7fd6f1)
DIGEST_KINEMATIC = "ff00539fe60306b514231adf4c0c6779ec0f82233b8d0c732a99e8ab4b44330f"
DIGEST_PYBULLET = "a30cb88449cff418190035edc12eec94b1468c2b05858818ffdbcf106af855ee"


def _digest(world, steps):
    rng = np.random.default_rng(7)
    obs = world.reset(np.random.SeedSequence(11))
    buf = [obs.positions, obs.headings]
    try:
        for _ in range(steps):
            world.apply_turns(rng.uniform(-0.1, 0.1, world.n_agents))
            o = world.step()
            buf += [o.positions, o.headings, o.speeds]
    finally:
        world.close()
    return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in buf)).hexdigest()


def test_the_defaults_are_todays_runs_bit_for_bit():
    sc = robot_scenario(SPEC, n=5, steps=200)
    for kw in ({}, {"actuation": ActuationConfig(), "faults": FaultConfig()}):
        assert _digest(KinematicWorld(sc, track_m=TRACK, **kw), 200) == DIGEST_KINEMATIC
        assert _digest(PyBulletWorld(sc, "epuck", **kw), 100) == DIGEST_PYBULLET
    # and a perturbation does change them (the digest can fail)
    assert _digest(KinematicWorld(sc, actuation=ActuationConfig(final_speed_frac=0.9)), 200) != DIGEST_KINEMATIC


def test_actuation_leaves_the_start_and_perception_streams_alone():
    sc = robot_scenario(SPEC, n=5, steps=100)
    pc = PerceptionConfig(model="range_bearing", range_m=0.5, packet_loss=0.3)
    act = ActuationConfig(wheel_gain_noise_pct=5, wheel_radius_bias_pct=2, mass_spread_pct=20)
    flt = FaultConfig(stop_share=0.4, one_way_share=0.2)
    a = KinematicWorld(sc, perception=Perception(pc, 3)).reset(np.random.SeedSequence(4))
    b = KinematicWorld(sc, perception=Perception(pc, 3), actuation=act, faults=flt,
                       track_m=TRACK).reset(np.random.SeedSequence(4))
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.headings, b.headings)
    np.testing.assert_array_equal(a.percept.neighbour, b.percept.neighbour)


def test_mass_and_friction_are_set_per_robot_in_the_engine():
    sc = robot_scenario(SPEC, n=4, steps=50)
    act = ActuationConfig(mass_spread_pct=30, wheel_friction_spread_pct=40)
    nominal = PyBulletWorld(sc, "epuck")
    world = PyBulletWorld(sc, "epuck", actuation=act)
    try:
        nominal.reset(1)
        world.reset(1)
        cid, ncid = world.client, nominal.client
        base = [pb.getDynamicsInfo(nominal.body_ids[0], j, physicsClientId=ncid) for j in link_indices(ncid, nominal.body_ids[0])]
        mf, ff = world.actuation.mass_factor, world.actuation.friction_factor
        assert np.all(np.abs(mf - 1) <= 0.3) and np.all(np.abs(ff - 1) <= 0.4) and np.ptp(mf) > 0.05 and np.ptp(ff) > 0.05
        for i, b in enumerate(world.body_ids):
            for j, b0 in zip(link_indices(cid, b), base):
                info = pb.getDynamicsInfo(b, j, physicsClientId=cid)
                assert info[0] == pytest.approx(b0[0] * mf[i], rel=1e-9)
                np.testing.assert_allclose(info[2], np.array(b0[2]) * mf[i], rtol=1e-6)
            for j in world._joints:  # the wheels
                assert pb.getDynamicsInfo(b, j, physicsClientId=cid)[1] == pytest.approx(1.0 * ff[i], rel=1e-9)
        total = sum(x[0] for x in base)
        assert total == pytest.approx(SPEC.mass, rel=1e-6)
    finally:
        world.close()
        nominal.close()


def _first_period_speeds(sc, frac, **physics):
    world = PyBulletWorld(sc, "epuck", PhysicsConfig(**physics), actuation=ActuationConfig(motor_force_frac=frac))
    try:
        world.reset(1)
        world.apply_turns(np.zeros(sc.N))
        return world.step().speeds
    finally:
        world.close()


def test_the_torque_limit_sets_the_acceleration_from_rest():
    """From rest, a robot whose motors give at most tau per wheel accelerates at about
    2 tau / (r m) (wheel inertia and rolling ignored): measured after the first period.
    tau is the force in N m, whichever way the period is stepped: before the fix, sub-steps
    (the default) gave 24 x tau, since Bullet turns the force into an impulse over the whole
    period and applies it in each sub-step."""
    sc = robot_scenario(SPEC, n=2, steps=50)
    slow = _first_period_speeds(sc, 0.02)
    tau = 0.02 * SPEC.max_effort
    want = 2 * tau / (SPEC.wheel_radius * SPEC.mass) * sc.dt
    np.testing.assert_allclose(slow, want, rtol=0.3)
    assert _first_period_speeds(sc, 1.0) == pytest.approx(np.full(2, sc.v), rel=0.05)  # the nominal motor is at speed


def test_sub_steps_and_single_steps_give_the_motors_the_same_torque():
    """One stepSimulation with 24 sub-steps and 24 calls of one physics step move a
    torque-limited robot alike (fails with the force handed to Bullet unchanged: 24 x faster)."""
    sc = robot_scenario(SPEC, n=2, steps=50)
    for frac in (0.02, 0.1):
        sub = _first_period_speeds(sc, frac, engine_substeps=True)
        one = _first_period_speeds(sc, frac, engine_substeps=False)
        assert np.all(sub < 0.9 * sc.v)  # limited by the torque, not at speed yet
        np.testing.assert_allclose(sub, one, rtol=1e-6)


def test_the_speed_drop_is_linear_to_the_final_fraction_in_both_worlds():
    sc = robot_scenario(SPEC, n=3, steps=100, R0=0.6)
    act = ActuationConfig(final_speed_frac=0.5, speed_drop_duration_s=5.0)
    a = Actuation(act, sc)
    assert [a.speed_factor(t) for t in (0, 25, 50, 90)] == pytest.approx([1.0, 0.75, 0.5, 0.5])
    assert Actuation(ActuationConfig(final_speed_frac=0.5), sc).speed_factor(50) == pytest.approx(0.75)
    k = KinematicWorld(sc, actuation=act)
    k.reset(0)
    speeds = []
    for _ in range(80):
        k.apply_turns(np.zeros(3))
        speeds.append(k.step().speeds.copy())
    np.testing.assert_allclose(speeds[25], 0.1 * 0.75)
    np.testing.assert_allclose(speeds[-1], 0.05)
    world = PyBulletWorld(sc, "epuck", actuation=act)
    try:
        world.reset(0)
        for _ in range(80):
            world.apply_turns(np.zeros(3))
            obs = world.step()
        assert obs.speeds == pytest.approx(np.full(3, 0.05), rel=0.05)  # measured
    finally:
        world.close()


def test_a_wheel_radius_bias_curves_the_path_as_the_wheel_model_says():
    sc = robot_scenario(SPEC, n=3, steps=200, R0=0.6)
    act = ActuationConfig(wheel_radius_bias_pct=2.0)
    k = KinematicWorld(sc, actuation=act, track_m=TRACK)
    k.reset(3)
    rf = k.actuation.radius_factor
    h0 = k.observe().headings
    k.apply_turns(np.zeros(3))
    h1 = k.step().headings
    turn = np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], (h0 * h1).sum(1))
    want = sc.v * (rf[:, 1] - rf[:, 0]) / TRACK * sc.dt
    np.testing.assert_allclose(turn, want, rtol=1e-9, atol=1e-15)
    assert np.abs(want).max() > math.radians(0.1)
    with pytest.raises(ValueError, match="track"):
        KinematicWorld(sc, actuation=act)
    # PyBullet: straight commands, the same draws: each robot yaws the way its wheels say, at
    # about the rate the wheel model gives (measured over 10 s after the first second)
    world = PyBulletWorld(sc, "epuck", actuation=act)
    yaw = []
    try:
        world.reset(3)
        np.testing.assert_array_equal(world.actuation.radius_factor, rf)
        for _ in range(110):
            world.apply_turns(np.zeros(3))
            h = world.step().headings
            yaw.append(np.arctan2(h[:, 1], h[:, 0]))
    finally:
        world.close()
    yaw = np.unwrap(np.array(yaw), axis=0)
    rate = (yaw[-1] - yaw[9]) / 100  # per period
    np.testing.assert_allclose(rate, want, rtol=0.15)


def test_gain_noise_is_seeded_and_the_same_in_both_worlds():
    sc = robot_scenario(SPEC, n=3, steps=100, R0=0.6)
    act = ActuationConfig(wheel_gain_noise_pct=10.0, wheel_radius_bias_pct=1.0)

    def run(make, seed):
        w = make()
        w.reset(seed)
        P, G = [], []
        try:
            for _ in range(30):
                w.apply_turns(np.full(3, 0.02))
                P.append(w.step().positions)
        finally:
            w.close()
        return np.array(P)

    for make in (lambda: KinematicWorld(sc, actuation=act, track_m=TRACK), lambda: PyBulletWorld(sc, "epuck", actuation=act)):
        a, b, c = run(make, 5), run(make, 5), run(make, 6)
        np.testing.assert_array_equal(a, b)
        assert np.abs(a - c).max() > 1e-3 or not np.array_equal(a[0], c[0])
    # the same per-period gains in both worlds' generators
    g = []
    for make in (lambda: KinematicWorld(sc, actuation=act, track_m=TRACK), lambda: PyBulletWorld(sc, "epuck", actuation=act)):
        w = make()
        w.reset(5)
        g.append((w.actuation.radius_factor.copy(), w.actuation.gain_noise(0)))
        w.close()
    np.testing.assert_array_equal(g[0][0], g[1][0])
    np.testing.assert_array_equal(g[0][1], g[1][1])
    # a nominal twin drives a straight line exactly; the noisy one wanders
    k = KinematicWorld(sc, actuation=ActuationConfig(wheel_gain_noise_pct=10.0), track_m=TRACK)
    k.reset(5)
    h0 = k.observe().headings.copy()
    for _ in range(30):
        k.apply_turns(np.zeros(3))
        k.step()
    assert np.abs(k.observe().headings - h0).max() > 1e-3


@pytest.mark.parametrize("bad", [dict(wheel_gain_noise_pct=60.0), dict(wheel_radius_bias_pct=-1.0),
                                 dict(motor_force_frac=0.0), dict(final_speed_frac=1.5),
                                 dict(speed_drop_duration_s=-2.0), dict(mass_spread_pct=95.0),
                                 dict(wheel_friction_spread_pct=float("inf"))])
def test_levels_outside_their_range_are_one_line_naming_the_field(bad):
    (name,) = bad
    with pytest.raises(ConfigError, match=f"^actuation.{name} "):
        ActuationConfig(**bad)
