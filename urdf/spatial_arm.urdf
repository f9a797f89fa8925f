<?xml version="1.0"?>
<!--
  A 3-joint spatial arm: a base yaw, a shoulder pitch and an elbow pitch, the
  simplest arm whose tip leaves the horizontal plane.

  Kinematics (all joints at zero: the arm horizontal, along the world +x):
    joint1  yaw about z, at the base (z = 0);
    joint2  pitch about y, 0.3 m above the base, on top of the column;
    joint3  pitch about y, at the end of the upper arm (0.35 m along its +x);
    tip     at the end of the forearm (0.30 m along its +x).
  A positive pitch turns the arm's +x towards -z (down).

  Bodies:
    column  a fixed housing, 0.3 m tall, welded to the base (it never moves).
            It has a visual only: a capsule there would overlap the upper
            arm's at the shoulder in every pose, and its clearance could not
            be changed by any joint.
    link1   the yaw shaft inside the column (1 kg, a solid cylinder of radius
            0.04 m from z = 0 to the shoulder); no collision geometry, it
            stays inside the column.
    link2   the upper arm, 3 kg;  link3  the forearm, 2 kg.
  The upper arm and the forearm are uniform solid cylinders of radius 0.05 m:
  centre of mass halfway along, Ixx = m r^2 / 2 about the axis and
  Iyy = Izz = m (3 r^2 + l^2) / 12 across it, all physically valid. Gravity
  (along -z) loads the two pitch joints.

  Every joint has a viscous damping of 0.1 N m s/rad, an actuator
  (transmission), an effort limit of 200 N m, a speed limit of 10 rad/s and
  position limits: joint1 [-2.9, 2.9], joint2 [-1.6, 1.6], joint3 [-2.6, 2.6].

  Collision geometry: a capsule of radius 0.05 m around the upper arm's and
  the forearm's centre lines (joint to next joint, joint to tip).
-->
<robot name="spatial_arm">
  <link name="base">
    <visual name="base_visual">
      <origin xyz="0 0 -0.05"/>
      <geometry><cylinder radius="0.1" length="0.1"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
  </link>
  <joint name="base_weld" type="fixed">
    <parent link="world"/>
    <child link="base"/>
  </joint>

  <link name="column">
    <visual name="column_visual">
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.06" length="0.3"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>
  <joint name="column_mount" type="fixed">
    <parent link="base"/>
    <child link="column"/>
  </joint>

  <!-- link1: the yaw shaft, m = 1, r = 0.04, h = 0.3 along z -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="1.0"/>
      <inertia ixx="0.0079" ixy="0" ixz="0" iyy="0.0079" iyz="0" izz="0.0008"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="200" velocity="10" lower="-2.9" upper="2.9"/>
    <dynamics damping="0.1"/>
  </joint>

  <!-- link2: the upper arm, l = 0.35, m = 3, r = 0.05 -->
  <link name="link2">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.0325" iyz="0" izz="0.0325"/>
    </inertial>
    <visual name="link2_visual">
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.35"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <collision name="link2_collision">
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.35"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/>
    <limit effort="200" velocity="10" lower="-1.6" upper="1.6"/>
    <dynamics damping="0.1"/>
  </joint>

  <!-- link3: the forearm, l = 0.30, m = 2, r = 0.05 -->
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.01625" iyz="0" izz="0.01625"/>
    </inertial>
    <visual name="link3_visual">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.30"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision name="link3_collision">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.30"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="200" velocity="10" lower="-2.6" upper="2.6"/>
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
