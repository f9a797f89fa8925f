<?xml version="1.0"?>
<!--
  The planar 2-link direct-drive arm of the paper, Section 4.1.

  The arm moves in the horizontal plane: both joints turn about z, so gravity
  (along -z) gives no joint torque. The inertials reproduce the paper's
  identifiable parameters exactly (../shared/SPEC.md section 1):

    rho1 = I1 + m1 lg1^2 + m2 l1^2 = 2.55
    rho2 = I2 + m2 lg2^2           = 0.72
    rho3 = m2 lg2                  = 2.60

  with l1 = 0.25, lg1 = 0.125, m1 = 10, lg2 = 0.15, m2 = 2.6 / 0.15,
  I1,zz = 2.55 - m2 l1^2 - m1 lg1^2, I2,zz = 0.72 - m2 lg2^2. Ixx = Iyy = 0.6 Izz
  keeps each rotational inertia physically valid (triangle inequality); they
  play no part in planar motion.

  Collision geometry: capsules of radius 0.21 m around each link's centre line
  (joint to tip), the link half-width by which the paper pads the obstacle
  (0.30 = 0.09 + 0.21). The diagram factory changes the radius when a scenario
  asks for another.
-->
<robot name="two_link_arm">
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
      <origin xyz="0.125 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.78625" ixy="0" ixz="0" iyy="0.78625" iyz="0" izz="1.3104166666666667"/>
    </inertial>
    <visual name="link1_visual">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.25"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <collision name="link1_collision">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.21" length="0.25"/></geometry>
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
      <origin xyz="0.15 0 0"/>
      <mass value="17.333333333333333"/>
      <inertia ixx="0.198" ixy="0" ixz="0" iyy="0.198" iyz="0" izz="0.33"/>
    </inertial>
    <visual name="link2_visual">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.30"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision name="link2_collision">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.21" length="0.30"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.25 0 0"/>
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
