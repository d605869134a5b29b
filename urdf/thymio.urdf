<?xml version="1.0"?>
<!-- Thymio-II-sized differential drive (Mobsya figures): 110 x 112 mm footprint, wheel diameter 43 mm, wheel spacing 95 mm, mass 270 g, top speed about 0.2 m/s (9.3 rad/s); a simplified model. -->
<robot name="thymio">
  <material name="body"><color rgba="0.95 0.95 0.95 1"/></material>
  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <mass value="0.24"/>
      <inertia ixx="0.0002914" ixy="0" ixz="0" iyy="0.0002825" iyz="0" izz="0.0004929"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <geometry><box size="0.11 0.112 0.045"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <geometry><box size="0.11 0.112 0.045"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.012"/>
      <inertia ixx="1.451e-06" ixy="0" ixz="0" iyy="2.773e-06" iyz="0" izz="1.451e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0215" length="0.008"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0215" length="0.008"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.0475 0.0215" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.02" velocity="9.3"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.012"/>
      <inertia ixx="1.451e-06" ixy="0" ixz="0" iyy="2.773e-06" iyz="0" izz="1.451e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0215" length="0.008"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0215" length="0.008"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.0475 0.0215" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.02" velocity="9.3"/>
  </joint>
  <link name="front_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.003"/>
      <inertia ixx="3e-08" ixy="0" ixz="0" iyy="3e-08" iyz="0" izz="3e-08"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.005"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.005"/></geometry>
    </collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.04 0 0.006" rpy="0 0 0"/>
  </joint>
  <link name="rear_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.003"/>
      <inertia ixx="3e-08" ixy="0" ixz="0" iyy="3e-08" iyz="0" izz="3e-08"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.005"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.005"/></geometry>
    </collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.04 0 0.006" rpy="0 0 0"/>
  </joint>
</robot>
