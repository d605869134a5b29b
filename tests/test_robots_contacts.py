"""Contacts that match the shapes (issue 8, item 3): wheels collide with other robots, and every
non-wheel link that reaches the ground is a caster or skid with ``caster_friction``."""

import numpy as np
import pytest
from robot_stage import drive_straight, far_apart, stage
from robot_urdfs import support, variant_robot, write

from robots._pb import pb
from robots.physics import PhysicsConfig
from robots.spec import inspect_urdf
from robots.world import PyBulletWorld, robot_scenario

# TurtleBot-sized: 66 mm wheels, 18 mm wide, 160 mm track, on a 120 mm body: the wheels stick
# out to 89 mm from the centre line, 29 mm beyond the body
TB = dict(name="tb", radius=0.033, y_joint=0.08, length=0.018, body_radius=0.06,
          limit='<limit effort="0.1" velocity="6.67"/>')
WHEEL_OUTER = 0.08 + 0.009


def _old_filter(world):
    """The filter before issue 8: wheels and casters touch only the ground (a control)."""
    cid = world.client
    pb.setCollisionFilterGroupMask(world.ground_id, -1, 1, 7, physicsClientId=cid)
    for b in world.body_ids:
        pb.setCollisionFilterGroupMask(b, -1, 2, 3, physicsClientId=cid)
        for link in range(pb.getNumJoints(b, physicsClientId=cid)):
            pb.setCollisionFilterGroupMask(b, link, 4, 1, physicsClientId=cid)


def _pair(tmp_path, poses, periods, turns=(0.0, 0.0), old=False):
    p = write(tmp_path, "tb.urdf", variant_robot(**TB))
    world = PyBulletWorld(robot_scenario(inspect_urdf(p), 2, v=0.1, steps=periods), p, monitors=())
    try:
        world.reset(0)
        stage(world, poses)
        if old:
            _old_filter(world)
        touching, dist = 0, []
        for _ in range(periods):
            world.apply_turns(np.array(turns))
            o = world.step()
            touching += bool(world.robot_contacts())
            dist.append(float(np.linalg.norm(o.positions[0] - o.positions[1])))
        return touching, np.array(dist), world.up_z.copy()
    finally:
        world.close()


@pytest.mark.parametrize("old", [False, True])
def test_overlapping_protruding_wheels_are_pushed_apart(tmp_path, old):
    # side by side 170 mm apart: the wheels overlap by 8 mm, the bodies are 50 mm apart
    touching, dist, up = _pair(tmp_path, [(0, 0, 0), (0, 0.17, 0)], 10, old=old)
    if old:  # the old filter: no contact, the overlap stays (what this test exists to catch)
        assert touching == 0 and dist[-1] == pytest.approx(0.17, abs=1e-3)
    else:
        assert touching > 0 and dist[-1] > 2 * WHEEL_OUTER - 0.002 and np.all(up > 0.99)


@pytest.mark.parametrize("old", [False, True])
def test_converging_robots_meet_at_the_wheels(tmp_path, old):
    # 190 mm apart, each turned 3 degrees towards the other, driving straight for 4 s
    touching, dist, _ = _pair(tmp_path, [(0, 0, 0.05), (0, 0.19, -0.05)], 40, old=old)
    if old:
        assert touching == 0 and dist.min() < 0.165  # the wheels pass through each other
    else:
        assert touching > 0 and dist.min() > 2 * WHEEL_OUTER - 0.003


def _skid_robot(tmp_path, kind="box"):
    # a sphere caster in front (1 mm up) and an off-centre skid behind that touches the ground; the
    # centre of mass 15 mm behind the axle, so that the robot rests on its skid
    sk = [support("front_caster", 0.024), support("skid", -0.024, y=0.02, kind=kind, clearance=0.0, size=0.006)]
    return write(tmp_path, f"skid_{kind}.urdf", variant_robot(radius=0.02, y_joint=0.05, body_radius=0.04, supports=sk,
                                                             com_x=-0.015))


def _drive(path, periods, physics=None):
    world = PyBulletWorld(robot_scenario(inspect_urdf(path), 2, v=0.1, steps=periods), path, physics, monitors=())
    try:
        world.reset(0)
        stage(world, far_apart(2))
        friction = {c: pb.getDynamicsInfo(world.body_ids[0], c, physicsClientId=world.client)[1]
                    for c in world._casters}
        return (*drive_straight(world, periods), friction)
    finally:
        world.close()


def test_box_skid_is_a_frictionless_skid_by_default(tmp_path):
    p = _skid_robot(tmp_path)
    s = inspect_urdf(p)
    assert set(s.ground_links) == {"front_caster", "skid"} and dict(s.link_clearance_m)["skid"] == pytest.approx(0)
    assert "base_link" not in s.ground_links  # 4 mm above the ground
    yaw, lateral, friction = _drive(p, 300)
    assert len(friction) == 2 and all(f == 0.0 for f in friction.values())
    assert np.all(np.abs(yaw) < 3) and np.all(np.abs(lateral) < 0.1)  # measured: 0.9 degrees, 52 mm in 3 m


def test_caster_friction_makes_a_dragging_skid_veer(tmp_path):
    yaw, lateral, friction = _drive(_skid_robot(tmp_path), 300, PhysicsConfig(caster_friction=0.5))
    assert all(f == 0.5 for f in friction.values())
    assert np.all(np.abs(yaw) > 10) and np.all(np.abs(lateral) > 0.5)  # measured: 68 degrees, 2.0 m (docs/physics.md)


def test_mesh_and_cylinder_skids_are_found_by_their_lowest_point(tmp_path):
    stl = tmp_path / "skid.stl"  # a 10 mm tetrahedron whose lowest vertex is at its origin
    stl.write_text("solid s\nfacet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0.01 0 0\nvertex 0 0.01 0\n"
                   "endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 0.01 0\n"
                   "vertex 0 0 0.01\nendloop\nendfacet\nendsolid s\n")
    mesh = ('<link name="mesh_skid"><inertial><mass value="0.005"/><inertia ixx="1e-7" ixy="0" ixz="0" '
            'iyy="1e-7" iyz="0" izz="1e-7"/></inertial><collision><geometry><mesh filename="skid.stl"/>'
            '</geometry></collision></link><joint name="mesh_skid_joint" type="fixed"><parent link="base_link"/>'
            '<child link="mesh_skid"/><origin xyz="-0.03 0 0.0005"/></joint>')
    cyl = ('<link name="cyl_skid"><inertial><mass value="0.005"/><inertia ixx="1e-7" ixy="0" ixz="0" '
           'iyy="1e-7" iyz="0" izz="1e-7"/></inertial><collision><origin rpy="1.5708 0 0"/><geometry>'
           '<cylinder radius="0.005" length="0.01"/></geometry></collision></link><joint name="cyl_skid_joint" '
           'type="fixed"><parent link="base_link"/><child link="cyl_skid"/><origin xyz="0.03 0 0.0052"/></joint>'
           '<link name="high_sphere"><collision><geometry><sphere radius="0.004"/></geometry></collision></link>'
           '<joint name="high_joint" type="fixed"><parent link="base_link"/><child link="high_sphere"/>'
           '<origin xyz="0 0 0.05"/></joint>')
    s = inspect_urdf(write(tmp_path, "m.urdf", variant_robot(supports=[mesh, cyl])))
    clear = dict(s.link_clearance_m)
    assert clear["mesh_skid"] == pytest.approx(0.0005) and clear["cyl_skid"] == pytest.approx(0.0002, abs=1e-5)
    assert set(s.ground_links) == {"mesh_skid", "cyl_skid"}  # a sphere high on the body is no caster
