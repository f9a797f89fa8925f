<?xml version="1.0"?>
<!--
  A second 2-link arm, for scenarios beyond the paper's: links of 0.35 m and
  0.25 m (joint to joint, joint to tip) with their own inertials (link 1:
  8 kg, centre of mass at 0.175 m; link 2: 6 kg, at 0.125 m; each inertia
  physically valid), the paper's joint damping, both joints about z (the arm
  moves in the horizontal plane). Its collision geometry is a capsule around
  each link's centre line; scenarios set its radius (arm.link_radius).
-->
<robot name="two_link_arm_b">
  <link name="base">
    <visual name="base_visual">
      <origin xyz="0 0 -0.05"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
  </link>
  <joint name="base_weld" type="fixed">
    <parent link="world"/>
    <child link="base"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/>
    </inertial>
    <visual name="link1_visual">
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.35"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <collision name="link1_collision">
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.21" length="0.35"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1e10" upper="1e10"/>
    <dynamics damping="0.2415"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.125 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.15"/>
    </inertial>
    <visual name="link2_visual">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.25"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision name="link2_collision">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.21" length="0.25"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1e10" upper="1e10"/>
    <dynamics damping="0.2457"/>
  </joint>

  <transmission name="joint1_transmission" type="SimpleTransmission">
    <joint name="joint1"/>
    <actuator name="joint1_motor"/>
  </transmission>
  <transmission name="joint2_transmission" type="SimpleTransmission">
    <joint name="joint2"/>
    <actuator name="joint2_motor"/>
  </transmission>
</robot>
