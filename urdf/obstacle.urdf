<?xml version="1.0"?>
<!--
  The paper's obstacle (Section 4.1): a vertical cylinder of diameter 0.18 m
  1 m tall, centred on the arm's plane z = 0. The diagram factory welds it to
  the world with its axis at the scenario's obstacle centre (the paper's
  (x, y) = (0, 0.70) by default) and sets its radius.
-->
<robot name="obstacle">
  <link name="obstacle">
    <visual name="obstacle_visual">
      <geometry><cylinder radius="0.09" length="1.0"/></geometry>
      <material name="red"><color rgba="0.8 0.1 0.1 1"/></material>
    </visual>
    <collision name="obstacle_collision">
      <geometry><cylinder radius="0.09" length="1.0"/></geometry>
    </collision>
  </link>
</robot>
