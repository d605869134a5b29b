<?xml version="1.0"?>
<!-- TurtleBot3-Burger-sized differential drive (ROBOTIS figures): wheel diameter 66 mm, track 160 mm, footprint 138 x 178 mm (here a 140 x 140 mm body), mass about 1 kg, top speed 0.22 m/s; a simplified model, not the vendor file. -->
<robot name="burger">
  <material name="body"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.003638" ixy="0" ixz="0" iyy="0.003638" iyz="0" izz="0.00294"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.17"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.17"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.197e-05" ixy="0" ixz="0" iyy="2.178e-05" iyz="0" izz="1.197e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.08 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.1" velocity="6.67"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1.197e-05" ixy="0" ixz="0" iyy="2.178e-05" iyz="0" izz="1.197e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.08 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.1" velocity="6.67"/>
  </joint>
  <link name="front_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="2.56e-07" ixy="0" ixz="0" iyy="2.56e-07" iyz="0" izz="2.56e-07"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.008"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.055 0 0.009" rpy="0 0 0"/>
  </joint>
  <link name="rear_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="2.56e-07" ixy="0" ixz="0" iyy="2.56e-07" iyz="0" izz="2.56e-07"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.008"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.055 0 0.009" rpy="0 0 0"/>
  </joint>
</robot>
