"""Faults (issue 11, item 3; docs/physics.md, section 17): robots that stop (and stay perceived),
one-way turners, pushes, in both worlds; the draws are seeded; bad input is one line, exit 2."""

import math
import subprocess
import sys

import numpy as np
import pybullet as pb
import pytest

from pssim.config import Config, ConfigError, FaultConfig, PerceptionConfig
from pssim.faults import Faults, fault_count
from pssim.kinematic import KinematicWorld
from pssim.perception import Perception, sense
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario

SPEC = load_robot("epuck")
SC = robot_scenario(SPEC, n=4, steps=200, R0=0.6)
TRACK = SPEC.effective_track_m


def east(obs, limit=0.1):
    """Turns that steer every robot towards +x (parallel lanes: no robot drives into another)."""
    ang = np.arctan2(obs.headings[:, 1], obs.headings[:, 0])
    return np.clip(-ang, -limit, limit)


def drive(world, seed, steps, turns=east, contacts=False):
    obs = world.reset(np.random.SeedSequence(seed))
    P, O, C = [obs.positions], [obs], set()
    for _ in range(steps):
        world.apply_turns(turns(obs) if callable(turns) else turns)
        obs = world.step()
        P.append(obs.positions)
        O.append(obs)
        if contacts:
            C |= world.robot_contacts()
    return np.array(P), O, C


def _perceived_with_robot_3(obs, k):
    """The percept of the observation against sense() with and without robot 3."""
    pc = obs.percept
    rng = PerceptionConfig(model="range_bearing", range_m=10.0).range_m
    full = sense(obs.positions, obs.headings, obs.target, k, model="range_bearing", range_m=rng)
    np.testing.assert_array_equal(pc.neighbour, full.neighbour)
    keep = [0, 1, 2]
    without = sense(obs.positions[keep], obs.headings[keep], obs.target, k - 1 if k > 2 else 1,
                    model="range_bearing", range_m=rng)
    return pc, without


@pytest.mark.parametrize("world_kind", ["kinematic", "pybullet"])
def test_robot_3_stops_at_step_50_stays_put_and_is_still_perceived(world_kind):
    faults = FaultConfig(stop_robots=[3], stop_time_s=5.0)  # dt = 0.1 s: step 50
    perception = Perception(PerceptionConfig(model="range_bearing", range_m=10.0), k=3)
    if world_kind == "kinematic":
        world = KinematicWorld(SC, faults=faults, perception=perception)
    else:
        world = PyBulletWorld(SC, "epuck", faults=faults, perception=perception)
    try:
        P, O, C = drive(world, 2, 120, contacts=world_kind == "pybullet")
    finally:
        world.close()
    assert not any(3 in pair for pair in C)  # nobody shoved it: a still robot means the fault holds
    moved_before = np.hypot(*(P[50, 3] - P[0, 3]))
    assert moved_before > 0.5 * SC.v * 5.0
    # after the stop (PyBullet: the velocity motors brake within a few physics steps)
    settle = 50 if world_kind == "kinematic" else 52
    drift = np.hypot(*(P[settle:, 3] - P[settle, 3]).T).max()
    assert drift <= (0.0 if world_kind == "kinematic" else 1e-3)
    assert abs(O[-1].speeds[3]) < 1e-3
    # the others kept going
    assert np.hypot(*(P[-1, :3] - P[50, :3]).T).min() > 0.8 * SC.v * 7.0
    # every neighbour still hears robot 3: the percept is sense() over all four robots
    pc, _ = _perceived_with_robot_3(O[-1], 3)
    assert pc.n_heard.tolist() == [3, 3, 3, 3]


def test_one_way_turners_never_turn_the_forbidden_way_in_the_point_world():
    sc = robot_scenario(SPEC, n=6, steps=200, R0=0.6)
    world = KinematicWorld(sc, faults=FaultConfig(one_way_robots=[0, 1], one_way_direction="left"))
    rng = np.random.default_rng(0)
    world.reset(np.random.SeedSequence(1))
    for _ in range(200):
        cmd = rng.uniform(-0.1, 0.1, 6)
        h0 = world.observe().headings
        world.apply_turns(cmd)
        h1 = world.step().headings
        turn = np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], (h0 * h1).sum(1))
        np.testing.assert_allclose(turn[:2], np.where(cmd[:2] > 0, cmd[:2], 0.0), atol=1e-12)
        np.testing.assert_allclose(turn[2:], cmd[2:], atol=1e-12)


@pytest.mark.parametrize("direction,sign", [("right", -1.0), ("left", 1.0)])
def test_one_way_turners_never_turn_the_forbidden_way_in_pybullet(direction, sign):
    world = PyBulletWorld(SC, "epuck", faults=FaultConfig(one_way_robots=[0, 1], one_way_direction=direction))
    rng = np.random.default_rng(3)
    yaw, touched = [], []
    try:
        obs = world.reset(np.random.SeedSequence(4))
        yaw.append(np.arctan2(obs.headings[:, 1], obs.headings[:, 0]))
        for _ in range(150):
            world.apply_turns(rng.uniform(-0.1, 0.1, 4))
            obs = world.step()
            yaw.append(np.arctan2(obs.headings[:, 1], obs.headings[:, 0]))
            touched.append({i for pair in world.robot_contacts() for i in pair})
    finally:
        world.close()
    d = np.diff(np.unwrap(np.array(yaw), axis=0), axis=0)  # executed turn per period
    free = np.array([[r not in t for r in range(4)] for t in touched])  # a collision turns a robot too
    assert free[:, :2].mean() > 0.5
    forbidden = np.where(free, -sign * d, -np.inf)[2:]  # after the drop onto the ground has settled
    assert forbidden[:, :2].max() < math.radians(0.3)  # physics noise only
    assert forbidden[:, 2:].max() > math.radians(2.0)  # the healthy robots do turn that way
    assert (sign * d[2:, :2]).max() > math.radians(2.0)  # and the faulty ones the allowed way


def test_a_push_gives_the_velocity_change_it_names_in_pybullet():
    """Frictionless wheels: nothing resists, so right after the push the robot moves at dv,
    in the pushed direction (heading + 90 deg), and keeps it."""
    from robots.physics import PhysicsConfig

    dv = 0.4
    world = PyBulletWorld(SC, "epuck", PhysicsConfig(wheel_friction=0.0),
                          faults=FaultConfig(push_robots=[0], push_time_s=0.5, push_speed_m_s=dv))
    try:
        obs = world.reset(np.random.SeedSequence(5))
        for _ in range(5):
            world.apply_turns(np.zeros(4))
            obs = world.step()
        assert world.t == 5
        h = obs.headings[0]
        world.apply_turns(np.zeros(4))
        p0 = world.step().positions[0]
        vel = np.array(pb.getBaseVelocity(world.body_ids[0], physicsClientId=world.client)[0][:2])
        for _ in range(10):
            world.apply_turns(np.zeros(4))
            p1 = world.step().positions[0]
    finally:
        world.close()
    assert np.hypot(*vel) == pytest.approx(dv, rel=0.03)
    want = np.array([-h[1], h[0]])  # the heading turned 90 deg left
    assert vel @ want / np.hypot(*vel) > math.cos(math.radians(2.0))
    assert np.hypot(*(p1 - p0)) == pytest.approx(dv * 1.0, rel=0.05)  # 10 periods of 0.1 s


def test_a_push_moves_a_robot_about_the_sliding_distance_and_the_point_agent_by_it():
    dv = 0.5
    faults = FaultConfig(push_robots=[0], push_time_s=1.0, push_speed_m_s=dv)
    expected = Faults(faults, SC).point_push_distance()
    assert expected == pytest.approx(dv ** 2 / (2 * 9.81))

    def final(world):
        try:
            P, O, _ = drive(world, 5, 40, turns=np.zeros(4))
            return P, O
        finally:
            world.close()

    (base, bo), (pushed, po) = final(PyBulletWorld(SC, "epuck")), final(PyBulletWorld(SC, "epuck", faults=faults))
    d = pushed[-1, 0] - base[-1, 0]
    h = bo[10].headings[0]
    side = np.array([-h[1], h[0]])
    # measured: 4.9 mm against the sliding estimate 12.7 mm (6.9 mm before the torque fix;
    # docs/physics.md, section 17.3)
    assert 0.3 * expected < d @ side < 1.5 * expected
    np.testing.assert_array_equal(pushed[-1, 1:], base[-1, 1:])  # nobody else was touched
    # the point world: exactly that displacement, sideways, at the push step
    kb, _ = final(KinematicWorld(SC))
    kp, ko = final(KinematicWorld(SC, faults=faults))
    h = ko[10].headings[0]
    np.testing.assert_allclose(kp[11, 0] - kb[11, 0], expected * np.array([-h[1], h[0]]), atol=1e-12)
    np.testing.assert_array_equal(kp[10], kb[10])


def test_drawn_faults_are_seeded_and_independent_of_each_other():
    sc = robot_scenario(SPEC, n=20, steps=100)
    cfg = FaultConfig(stop_share=0.2, one_way_share=0.1, push_share=0.15, push_speed_m_s=0.2)
    a, b, c = Faults(cfg, sc), Faults(cfg, sc), Faults(cfg, sc)
    a.reset(np.random.SeedSequence(7))
    b.reset(np.random.SeedSequence(7))
    c.reset(np.random.SeedSequence(8))
    assert a.stopped.tolist() == b.stopped.tolist() and a.one_way.tolist() == b.one_way.tolist()
    assert (len(a.stopped), len(a.one_way), len(a.pushed)) == (4, 2, 3)
    assert a.stopped.tolist() != c.stopped.tolist()
    # the stop draw does not depend on the other kinds' levels (common random numbers in a sweep)
    d = Faults(FaultConfig(stop_share=0.2), sc)
    d.reset(np.random.SeedSequence(7))
    assert d.stopped.tolist() == a.stopped.tolist()
    assert fault_count(0.05, 20) == 1 and fault_count(0.025, 20) == 1 and fault_count(0.02, 20) == 0


def test_the_same_seed_gives_the_same_faulty_run_in_both_worlds():
    cfg = FaultConfig(stop_share=0.25, stop_time_s=3.0, one_way_share=0.25, push_share=0.25, push_time_s=2.0,
                      push_speed_m_s=0.3)
    for make in (lambda: KinematicWorld(SC, faults=cfg), lambda: PyBulletWorld(SC, "epuck", faults=cfg)):
        runs = []
        for _ in range(2):
            w = make()
            try:
                P, _, _ = drive(w, 9, 60, turns=lambda o: 0.05 * np.sin(np.arange(4) + o.t))
                runs.append((P, w.faults.stopped.tolist(), w.faults.pushed.tolist()))
            finally:
                w.close()
        np.testing.assert_array_equal(runs[0][0], runs[1][0])
        assert runs[0][1:] == runs[1][1:] and len(runs[0][1]) == 1


@pytest.mark.parametrize("section,key,value,field", [
    ("faults", "stop_share", 1.5, "faults.stop_share"),
    ("faults", "push_time_s", -1.0, "faults.push_time_s"),
    ("faults", "stop_robots", [25], "faults.stop_robots"),
    ("actuation", "wheel_radius_bias_pct", 30.0, "actuation.wheel_radius_bias_pct"),
])
def test_bad_input_is_one_line_naming_the_field_and_exit_2(tmp_path, section, key, value, field):
    val = "[" + ", ".join(map(str, value)) + "]" if isinstance(value, list) else repr(value)
    preset = tmp_path / "bad.toml"
    preset.write_text(f"[scenario]\nN = 20\n\n[{section}]\n{key} = {val}\n")
    r = subprocess.run([sys.executable, "-m", "pssim", "validate", "--preset", str(preset), "--seeds", "1",
                        "--out", str(tmp_path / "out"), "--no-progress"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "compiling" not in ln]
    assert len(lines) == 1 and field in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_bad_fault_configs_raise_config_errors():
    for bad in (dict(one_way_share=-0.1), dict(stop_time_s=float("nan")), dict(stop_robots=[1, 1]),
                dict(one_way_direction="up"), dict(push_speed_m_s=11.0), dict(push_share=0.1, push_robots=[2])):
        with pytest.raises(ConfigError, match="faults."):
            FaultConfig(**bad)
    with pytest.raises(ConfigError, match="faults.stop_robots"):
        Config().replace(faults={"stop_robots": [50]})  # the paper's N = 50: indices 0..49


def test_evaluate_plumbs_faults_and_actuation_into_the_point_world(tmp_path):
    from evaluation.evaluate import evaluate_policy
    from pssim.config import ActuationConfig, FaultConfig, ScenarioConfig
    from pssim.policy import Policy, target_seeking_H

    pol = Policy(target_seeking_H(15))
    sc = ScenarioConfig(N=12, R0=30.0, target=(150.0, 150.0), steps=400, arrival_radius=20.0)
    nominal = evaluate_policy(pol, sc, 2, 400, tmp_path / "a", figures=False, progress=False)
    stopped = evaluate_policy(pol, sc, 2, 400, tmp_path / "b", figures=False, progress=False,
                              faults=FaultConfig(stop_share=0.5, stop_time_s=0.0))
    assert nominal["arrived_fraction"]["median"] == 1.0
    assert stopped["arrived_fraction"]["median"] <= 0.5 + 1e-9
    assert stopped["faults"]["stop_share"] == 0.5 and "faults" not in nominal
    slow = evaluate_policy(pol, sc, 2, 400, tmp_path / "c", figures=False, progress=False,
                           actuation=ActuationConfig(final_speed_frac=0.5))
    assert slow["actuation"]["final_speed_frac"] == 0.5
    assert slow["first_arrival"]["median"] > nominal["first_arrival"]["median"]
