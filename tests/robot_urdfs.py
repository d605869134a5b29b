"""Small URDF builders for the robot tests (broken and vendor-style files)."""

from __future__ import annotations

from pathlib import Path


def inertial(mass=0.01):
    i = mass * 1e-3  # about a 5 cm body
    return (f'<inertial><mass value="{mass}"/>'
            f'<inertia ixx="{i:g}" ixy="0" ixz="0" iyy="{i:g}" iyz="0" izz="{i:g}"/></inertial>')


def wheel(name, y, *, geometry='<cylinder radius="0.02" length="0.005"/>', axis="0 1 0", x=0.0, z=0.02,
          limit='<limit effort="0.01" velocity="6.0"/>', jtype="continuous", with_inertial=True):
    return (f'<link name="{name}">{inertial() if with_inertial else ""}'
            f'<collision><origin rpy="1.5708 0 0"/><geometry>{geometry}</geometry></collision></link>'
            f'<joint name="{name}_joint" type="{jtype}"><parent link="base_link"/><child link="{name}"/>'
            f'<origin xyz="{x} {y} {z}"/><axis xyz="{axis}"/>{limit}</joint>')


def robot(*parts, name="test", base_inertial=True, extra_root=""):
    base = (f'<link name="base_link">{inertial(0.1) if base_inertial else ""}'
            '<collision><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.035" length="0.04"/></geometry>'
            '</collision></link>')
    return f'<?xml version="1.0"?>\n<robot name="{name}">{extra_root}{base}{"".join(parts)}</robot>\n'


def write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def diff_drive(**kw) -> str:
    return robot(wheel("left_wheel", 0.03), wheel("right_wheel", -0.03), **kw)


def vendor_style(mesh_dir: str) -> str:
    """A TurtleBot3-like file: a massless base_footprint root, package:// meshes (one missing)."""
    return f'''<?xml version="1.0"?>
<robot name="vendorbot">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed"><parent link="base_footprint"/><child link="base_link"/>
    <origin xyz="0 0 0.02"/></joint>
  <link name="base_link">
    {inertial(0.5)}
    <visual><geometry><mesh filename="package://vendorbot_description/meshes/body.stl"/></geometry></visual>
    <visual><geometry><mesh filename="package://missing_pkg/meshes/lidar.stl"/></geometry></visual>
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.1 0.1 0.05"/></geometry></collision>
  </link>
  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed"><parent link="base_link"/><child link="imu_link"/></joint>
  <link name="left_wheel">{inertial(0.02)}
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.01"/></geometry></collision></link>
  <joint name="wheel_left_joint" type="continuous"><parent link="base_link"/><child link="left_wheel"/>
    <origin xyz="0 0.06 0"/><axis xyz="0 1 0"/><limit effort="0.05" velocity="6.0"/></joint>
  <link name="right_wheel">{inertial(0.02)}
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.01"/></geometry></collision></link>
  <joint name="wheel_right_joint" type="continuous"><parent link="base_link"/><child link="right_wheel"/>
    <origin xyz="0 -0.06 0"/><axis xyz="0 1 0"/><limit effort="0.05" velocity="6.0"/></joint>
  <link name="caster">{inertial(0.005)}
    <collision><geometry><sphere radius="0.005"/></geometry></collision></link>
  <joint name="caster_joint" type="fixed"><parent link="base_link"/><child link="caster"/>
    <origin xyz="-0.04 0 -0.014"/></joint>
</robot>
'''


# --- geometry variants (issue 8): rolled joint frames, offset collisions, sphere wheels, skids -----
def wheel_inertial(mass, r, length):
    ia = 0.5 * mass * r * r  # about the wheel axis
    it = mass * (3 * r * r + length * length) / 12
    return ia, it


def wheel_v(name, side, *, y_joint, radius=0.02, length=0.006, offset=0.0, rolled=False, kind="cylinder",
            flip=False, z=None, limit='<limit effort="0.05" velocity="10.0"/>', mass=0.02):
    """A wheel on side +1 (left) / -1 (right) with its joint at y = side * y_joint.

    rolled: the joint frame is rolled 90 degrees (xacro style) so that its z axis points
    outboard, the axis is "0 0 1" and the collision cylinder needs no rotation; otherwise the
    joint frame is the root's, the axis "0 1 0" and the cylinder is rotated onto y. offset: the
    collision (and visual) shape sits this far outboard of the joint origin. flip: the axis
    points the other way (a negative joint speed drives forward)."""
    z = radius if z is None else z
    ia, it = wheel_inertial(mass, radius, length)
    geom = (f'<cylinder radius="{radius}" length="{length}"/>' if kind == "cylinder"
            else f'<sphere radius="{radius}"/>')
    if rolled:
        joint_rpy = f"{-side * 1.5707963267948966} 0 0"  # z -> outboard
        axis = "0 0 -1" if (side < 0) != flip else "0 0 1"
        shape_origin = f'<origin xyz="0 0 {offset}" rpy="0 0 0"/>'
        inertia = f'<inertia ixx="{it:g}" ixy="0" ixz="0" iyy="{it:g}" iyz="0" izz="{ia:g}"/>'
    else:
        joint_rpy = "0 0 0"
        axis = "0 -1 0" if flip else "0 1 0"
        shape_origin = f'<origin xyz="0 {side * offset} 0" rpy="1.5707963267948966 0 0"/>'
        inertia = f'<inertia ixx="{it:g}" ixy="0" ixz="0" iyy="{ia:g}" iyz="0" izz="{it:g}"/>'
    return (f'<link name="{name}"><inertial><mass value="{mass}"/>{inertia}</inertial>'
            f'<visual>{shape_origin}<geometry>{geom}</geometry></visual>'
            f'<collision>{shape_origin}<geometry>{geom}</geometry></collision></link>'
            f'<joint name="{name}_joint" type="continuous"><parent link="base_link"/><child link="{name}"/>'
            f'<origin xyz="0 {side * y_joint} {z}" rpy="{joint_rpy}"/><axis xyz="{axis}"/>{limit}</joint>')


def body(radius=0.035, height=0.03, bottom=0.004, mass=0.15, com_x=0.0):
    """A cylinder base whose bottom is ``bottom`` above the ground (root origin on the ground)."""
    i_xy = mass * (3 * radius ** 2 + height ** 2) / 12
    i_z = 0.5 * mass * radius ** 2
    zc = bottom + height / 2
    return (f'<link name="base_link"><inertial><origin xyz="{com_x} 0 {zc}"/><mass value="{mass}"/>'
            f'<inertia ixx="{i_xy:g}" ixy="0" ixz="0" iyy="{i_xy:g}" iyz="0" izz="{i_z:g}"/></inertial>'
            f'<visual><origin xyz="0 0 {zc}"/><geometry><cylinder radius="{radius}" length="{height}"/></geometry>'
            f'</visual><collision><origin xyz="0 0 {zc}"/><geometry><cylinder radius="{radius}" '
            f'length="{height}"/></geometry></collision></link>')


def support(name, x, *, y=0.0, kind="sphere", clearance=0.001, size=0.004, mass=0.005):
    """A fixed caster or skid at x whose lowest point is ``clearance`` above the ground: a sphere
    of radius ``size`` or a box ``2 size`` long and wide, ``size`` high."""
    if kind == "sphere":
        geom, zc = f'<sphere radius="{size}"/>', clearance + size
    else:
        geom, zc = f'<box size="{2 * size} {2 * size} {size}"/>', clearance + size / 2
    i = mass * size * size / 5
    return (f'<link name="{name}"><inertial><mass value="{mass}"/>'
            f'<inertia ixx="{i:g}" ixy="0" ixz="0" iyy="{i:g}" iyz="0" izz="{i:g}"/></inertial>'
            f'<visual><geometry>{geom}</geometry></visual><collision><geometry>{geom}</geometry></collision></link>'
            f'<joint name="{name}_joint" type="fixed"><parent link="base_link"/><child link="{name}"/>'
            f'<origin xyz="{x} {y} {zc}"/></joint>')


def variant_robot(*, name="variant", y_joint=0.05, radius=0.02, radius_right=None, body_radius=0.04, supports=None,
                  com_x=0.0, **wheel_kw) -> str:
    """Two-wheeled robot from :func:`wheel_v` wheels, a cylinder body and (default) sphere casters
    raised 1 mm at the front and back."""
    rr = radius if radius_right is None else radius_right
    supports = supports if supports is not None else [support("front_caster", 0.6 * body_radius),
                                                      support("rear_caster", -0.6 * body_radius)]
    flip_right = wheel_kw.pop("flip_right", False)
    left = wheel_v("left_wheel", +1, y_joint=y_joint, radius=radius, **wheel_kw)
    right = wheel_v("right_wheel", -1, y_joint=y_joint, radius=rr, **{**wheel_kw, "flip": flip_right})
    return (f'<?xml version="1.0"?>\n<robot name="{name}">{body(radius=body_radius, com_x=com_x)}{left}{right}'
            f'{"".join(supports)}</robot>\n')
