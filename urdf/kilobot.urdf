<?xml version="1.0"?>
<!-- Kilobot-sized robot, 33 mm diameter, 17 g. WHEELED APPROXIMATION: the real Kilobot has no wheels; it moves by two vibration motors at about 1 cm/s and 45 deg/s. Here two 5 mm wheels 24 mm apart, limited to 0.012 m/s. -->
<robot name="kilobot">
  <material name="body"><color rgba="0.8 0.8 0.2 1"/></material>
  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="1.521e-06" ixy="0" ixz="0" iyy="1.521e-06" iyz="0" izz="2.042e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0165" length="0.02"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0165" length="0.02"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0008"/>
      <inertia ixx="5.6e-09" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="5.6e-09"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.005" length="0.003"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.005" length="0.003"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.012 0.005" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.0004" velocity="2.4"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0008"/>
      <inertia ixx="5.6e-09" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="5.6e-09"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.005" length="0.003"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.005" length="0.003"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.012 0.005" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.0004" velocity="2.4"/>
  </joint>
  <link name="front_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0002"/>
      <inertia ixx="3.2e-10" ixy="0" ixz="0" iyy="3.2e-10" iyz="0" izz="3.2e-10"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.002"/></geometry>
    </collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.01 0 0.003" rpy="0 0 0"/>
  </joint>
  <link name="rear_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0002"/>
      <inertia ixx="3.2e-10" ixy="0" ixz="0" iyy="3.2e-10" iyz="0" izz="3.2e-10"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.002"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.002"/></geometry>
    </collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.01 0 0.003" rpy="0 0 0"/>
  </joint>
</robot>
