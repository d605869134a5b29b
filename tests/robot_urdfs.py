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
