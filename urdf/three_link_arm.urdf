<?xml version="1.0"?>
<!--
  A planar 3-link direct-drive arm, the smallest arm with more joints than the
  plane has dimensions (one redundant degree of freedom for the tip).

  The arm moves in the horizontal plane: all three joints turn about z, so
  gravity (along -z) gives no joint torque. Links of 0.25, 0.20 and 0.15 m
  (joint to joint, the last one joint to tip) lie along each link's +x, with
  masses of 4, 3 and 2 kg.

  Each link is a uniform rod: its centre of mass halfway along it and
  Izz = m l^2 / 12 about that point. Ixx = Iyy = 0.6 Izz keeps each rotational
  inertia physically valid (triangle inequality: Ixx + Iyy >= Izz); they play
  no part in planar motion.

  Every joint has a viscous damping of 0.1 N m s/rad, an actuator
  (transmission), and no position limit (continuous).

  Collision geometry: a capsule of radius 0.05 m around each link's centre
  line (joint to next joint, or to the tip). The diagram factory changes the
  radius when a scenario asks for another.
-->
<robot name="three_link_arm">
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

  <!-- link1: l = 0.25, m = 4, Izz = 4 * 0.25^2 / 12 -->
  <link name="link1">
    <inertial>
      <origin xyz="0.125 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.0125" iyz="0" izz="0.020833333333333332"/>
    </inertial>
    <visual name="link1_visual">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.25"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <collision name="link1_collision">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.25"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1e10" upper="1e10"/>
    <dynamics damping="0.1"/>
  </joint>

  <!-- link2: l = 0.20, m = 3, Izz = 3 * 0.20^2 / 12 -->
  <link name="link2">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.01"/>
    </inertial>
    <visual name="link2_visual">
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.20"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision name="link2_collision">
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.25 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1e10" upper="1e10"/>
    <dynamics damping="0.1"/>
  </joint>

  <!-- link3: l = 0.15, m = 2, Izz = 2 * 0.15^2 / 12 -->
  <link name="link3">
    <inertial>
      <origin xyz="0.075 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00225" ixy="0" ixz="0" iyy="0.00225" iyz="0" izz="0.00375"/>
    </inertial>
    <visual name="link3_visual">
      <origin xyz="0.075 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
      <material name="green"><color rgba="0.3 0.7 0.3 1"/></material>
    </visual>
    <collision name="link3_collision">
      <origin xyz="0.075 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.20 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="1000" lower="-1e10" upper="1e10"/>
    <dynamics damping="0.1"/>
  </joint>

  <transmission name="joint1_transmission" type="SimpleTransmission">
    <joint name="joint1"/>
    <actuator name="joint1_motor"/>
  </transmission>
  <transmission name="joint2_transmission" type="SimpleTransmission">
    <joint name="joint2"/>
    <actuator name="joint2_motor"/>
  </transmission>
  <transmission name="joint3_transmission" type="SimpleTransmission">
    <joint name="joint3"/>
    <actuator name="joint3_motor"/>
  </transmission>
</robot>
