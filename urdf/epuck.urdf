<?xml version="1.0"?>
<!-- e-puck (GCtronic/EPFL): body diameter 70 mm, wheel diameter 41 mm, wheel spacing 53 mm, total mass 150 g; wheel speed limit 1 rev/s (0.129 m/s); motor effort 0.01 N m. -->
<robot name="epuck">
  <material name="body"><color rgba="0.2 0.6 0.2 1"/></material>
  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.028" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="6.69e-05" ixy="0" ixz="0" iyy="6.69e-05" iyz="0" izz="7.963e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.028" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.028" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.008"/>
      <inertia ixx="8.512e-07" ixy="0" ixz="0" iyy="1.681e-06" iyz="0" izz="8.512e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.004"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.004"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.0265 0.0205" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.01" velocity="6.2832"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.008"/>
      <inertia ixx="8.512e-07" ixy="0" ixz="0" iyy="1.681e-06" iyz="0" izz="8.512e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.004"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.004"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.0265 0.0205" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.01" velocity="6.2832"/>
  </joint>
  <link name="front_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="1.28e-08" ixy="0" ixz="0" iyy="1.28e-08" iyz="0" izz="1.28e-08"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.004"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.025 0 0.005" rpy="0 0 0"/>
  </joint>
  <link name="rear_caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="1.28e-08" ixy="0" ixz="0" iyy="1.28e-08" iyz="0" izz="1.28e-08"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.004"/></geometry>
    </visual>
    <collision>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.025 0 0.005" rpy="0 0 0"/>
  </joint>
</robot>
