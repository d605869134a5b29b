"""Short PyBullet runs: turn fidelity, determinism, contacts, bad scenarios, blow-up."""

import math

import numpy as np
import pytest
from robot_urdfs import vendor_style, write

from pssim.config import ScenarioConfig
from robots._pb import pb
from robots.errors import RobotError, SimulationError
from robots.spec import load_robot
from robots.physics import PhysicsConfig
from robots.world import PyBulletWorld, robot_scenario


@pytest.fixture(scope="module")
def epuck():
    return load_robot("epuck")


def heading_change(h0, h1):
    return np.arctan2(h0[:, 0] * h1[:, 1] - h0[:, 1] * h1[:, 0], np.einsum("ij,ij->i", h0, h1))


def test_achieved_turn_matches_command_within_4_percent(epuck):
    # 2 and -4 deg reach the command within 0.3%; 5 deg (80% of the e-puck's largest turn per
    # period) overshoots by 1-4% once the solver runs 30 or more iterations (0.1% at 10):
    # measured, not understood yet (docs/physics.md, section 9)
    sc = robot_scenario(epuck, n=3, steps=20)
    limit = math.degrees(epuck.max_turn_per_period(sc.v, sc.dt))
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(1)
        for _ in range(3):
            w.apply_turns(np.zeros(3))
            w.step()
        for deg in (2.0, 5.0, -4.0):
            assert abs(deg) < limit
            total = 0.0
            for _ in range(4):  # after the first period the wheels follow the command
                h0 = w.observe().headings
                w.apply_turns(np.full(3, math.radians(deg)))
                o = w.step()
                total = heading_change(h0, o.headings)
            assert np.degrees(total) == pytest.approx(np.full(3, deg), rel=0.04)
            assert o.speeds == pytest.approx(np.full(3, sc.v), rel=0.02)
        s = w.physics_summary()
        assert s["saturated_fraction"] == 0.0
        assert s["feasible_turn_achieved_over_commanded"] == pytest.approx(1.0, abs=0.03)


def test_infeasible_turn_is_saturated_and_reported(epuck):
    sc = robot_scenario(epuck, n=2, steps=10)
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        for _ in range(5):
            w.apply_turns(np.full(2, math.radians(35)))
            w.step()
        s = w.physics_summary()
    assert s["saturated_fraction"] == 1.0
    assert 0.3 < s["turn_achieved_over_commanded"] < 0.6  # curvature kept, speed halved


def test_same_seed_same_trajectory(epuck):
    sc = robot_scenario(epuck, n=4, steps=10)
    rng = np.random.default_rng(3)
    turns = rng.uniform(-0.1, 0.1, (8, 4))
    runs = []
    for _ in range(2):
        with PyBulletWorld(sc, "epuck") as w:
            traj = [w.reset(7).positions]
            for row in turns:
                w.apply_turns(row)
                traj.append(w.step().positions)
            runs.append(np.array(traj))
    assert np.array_equal(runs[0], runs[1])


def test_head_on_collision_is_counted(epuck):
    sc = ScenarioConfig(N=2, R0=0.5, target=(3.0, 0.0), v=0.1, dt=0.1, steps=40, arrival_radius=0.2,
                        min_separation=0.08)
    with PyBulletWorld(sc, "epuck", PhysicsConfig(stuck_window_periods=10)) as w:
        w.reset(0)
        for i, (x, yaw) in enumerate(((-0.1, 0.0), (0.1, math.pi))):
            pb.resetBasePositionAndOrientation(w.body_ids[i], [x, 0, 0.0001],
                                               pb.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=w.client)
        for _ in range(30):
            w.apply_turns(np.zeros(2))
            w.step()
        assert w.robot_contacts() == {(0, 1)}
        s = w.physics_summary()
    assert s["contact_onsets"] >= 1 and s["contacts_per_robot_minute"] > 0
    assert s["stuck_robots"] >= 1 and s["tipped_robots"] == 0  # nose to nose: one pushes the other slowly


def test_speed_above_the_wheel_limit_is_refused(epuck):
    sc = robot_scenario(epuck, n=2, v=0.2)
    with pytest.raises(RobotError, match="top speed is 0.1288"):
        PyBulletWorld(sc, "epuck")


def test_start_spacing_below_the_footprint_is_refused(epuck):
    sc = robot_scenario(epuck, n=2, min_separation=0.03)
    with pytest.raises(RobotError, match="inside each other"):
        PyBulletWorld(sc, "epuck")


def test_period_not_a_multiple_of_the_timestep(epuck):
    sc = robot_scenario(epuck, n=2, dt=0.1013)
    with pytest.raises(RobotError, match="whole number"):
        PyBulletWorld(sc, "epuck")


def test_blow_up_ends_the_run(epuck):
    sc = robot_scenario(epuck, n=2)
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        pb.resetBaseVelocity(w.body_ids[1], [1e3, 0, 0], physicsClientId=w.client)
        with pytest.raises(SimulationError, match="robot 1"):
            for _ in range(30):
                w.apply_turns(np.zeros(2))
                w.step()


def test_vendor_file_drives(tmp_path):
    pkg = tmp_path / "vendorbot_description"
    (pkg / "meshes").mkdir(parents=True)
    p = write(tmp_path, "vendorbot.urdf", vendor_style(str(pkg)))  # body mesh missing too: dropped
    spec = load_robot(p)
    sc = robot_scenario(spec, n=2, steps=10, v=0.08)
    with PyBulletWorld(sc, p) as w:
        assert any("base_footprint" in c for c in w.prepared.changes)
        w.reset(0)
        for _ in range(10):
            w.apply_turns(np.zeros(2))
            o = w.step()
    assert o.speeds == pytest.approx(np.full(2, 0.08), rel=0.05)


def _offset_inertia_robot(tmp_path):
    """A diff-drive robot whose base inertial frame is rotated and shifted off the link frame
    (x, y and z), so the pose read-out must undo both."""
    from robot_urdfs import robot, wheel
    text = robot(wheel("left_wheel", 0.03), wheel("right_wheel", -0.03), base_inertial=False)
    i = 1e-4
    inert = (f'<inertial><origin xyz="0.006 0.004 0.02" rpy="0.3 -0.2 0.7"/><mass value="0.1"/>'
             f'<inertia ixx="{i:g}" ixy="0" ixz="0" iyy="{i:g}" iyz="0" izz="{i:g}"/></inertial>')
    text = text.replace('<link name="base_link">', f'<link name="base_link">{inert}', 1)
    return write(tmp_path, "offset_inertia.urdf", text)


def test_pose_is_the_link_frame_for_an_offset_rotated_inertial(tmp_path):
    p = _offset_inertia_robot(tmp_path)
    spec = load_robot(p)
    sc = robot_scenario(spec, n=3, steps=10, v=0.05)
    with PyBulletWorld(sc, p) as w:
        w.reset(4)
        for _ in range(5):
            w.apply_turns(np.full(3, 0.05))
            o = w.step()
        info = pb.getDynamicsInfo(w.body_ids[0], -1, physicsClientId=w.client)
        assert np.abs(info[3][:2]).min() > 1e-3 and abs(info[4][3]) < 0.999  # the case is really exercised
        inv = pb.invertTransform(info[3], info[4])
        for i, b in enumerate(w.body_ids):
            com, orn = pb.getBasePositionAndOrientation(b, physicsClientId=w.client)
            link_pos, link_orn = pb.multiplyTransforms(com, orn, *inv)
            x_axis = np.array(pb.getMatrixFromQuaternion(link_orn)).reshape(3, 3)[:, 0]
            assert o.positions[i] == pytest.approx(link_pos[:2], abs=1e-6)  # pybullet maths in float32
            assert o.headings[i] == pytest.approx(x_axis[:2] / np.hypot(*x_axis[:2]), abs=1e-6)


@pytest.mark.parametrize("kind, message", [("thrown", "thrown to"), ("nan", "non-finite")])
def test_blow_up_kinds_are_named(epuck, kind, message):
    sc = robot_scenario(epuck, n=3)
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        if kind == "thrown":
            pb.resetBasePositionAndOrientation(w.body_ids[2], [2e4, 0, 0.03], [0, 0, 0, 1], physicsClientId=w.client)
        else:
            pb.resetBaseVelocity(w.body_ids[2], [math.nan, 0, 0], physicsClientId=w.client)
        # a NaN spreads through the solver: any robot may be the first one found
        with pytest.raises(SimulationError, match="robot 2 was thrown to" if kind == "thrown" else "has a non-finite"):
            w.step()


def test_non_finite_turns_are_refused(epuck):
    sc = robot_scenario(epuck, n=2)
    with PyBulletWorld(sc, "epuck") as w:
        w.reset(0)
        with pytest.raises(ValueError, match="finite"):
            w.apply_turns(np.array([0.0, math.nan]))


def test_physics_must_be_a_config(epuck):
    sc = robot_scenario(epuck, n=2)
    with pytest.raises(RobotError, match="PhysicsConfig"):
        PyBulletWorld(sc, "epuck", {"timestep": 0.01})
