<?xml version="1.0"?>
<!--
  KUKA KR5 sixx R850 in the KUKA controller's axis convention (as ROS-Industrial's KUKA
  descriptions): A1 about -z, A2 and A3 about +y, A4 about -x, A5 about +y, A6 about -x.
  All zeros: arm stretched horizontally forward, the 0.090 m A3 offset pointing up.
  Kinematic dimensions: base to A2 height 0.335, A1-A2 offset 0.075, upper arm 0.365,
  A3 offset 0.090, forearm 0.405, wrist point to flange 0.080 (metres).
  Limits: positions and speeds (5 kg payload) from the KR5 manual, in rad and rad/s.
  Collision geometry: primitives that cover the arm's volume (cylinders for the links,
  spheres for the joint housings). The vacuum gripper (cylinder r 0.06, length 0.10) is
  the link "gripper"; its suction face is the frame "tcp", z out of the flange.
-->
<robot name="kuka_kr5_r850">
  <material name="kuka_orange"><color rgba="0.96 0.47 0.0 1"/></material>
  <material name="kuka_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="gripper_grey"><color rgba="0.6 0.6 0.65 1"/></material>

  <link name="base_link">
    <visual><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.14"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.14"/></geometry></collision>
  </link>

  <link name="link_1">
    <visual><origin xyz="0.02 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.105" length="0.19"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.02 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.105" length="0.19"/></geometry></collision>
  </link>

  <link name="link_2">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.085"/></geometry><material name="kuka_orange"/></visual>
    <visual><origin xyz="0.1825 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.365"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.085"/></geometry></collision>
    <collision><origin xyz="0.1825 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.365"/></geometry></collision>
  </link>

  <link name="link_3">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.075"/></geometry><material name="kuka_orange"/></visual>
    <visual><origin xyz="0.03 0 0.09" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.18"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.075"/></geometry></collision>
    <collision><origin xyz="0.03 0 0.09" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.18"/></geometry></collision>
  </link>

  <link name="link_4">
    <visual><origin xyz="0.21 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.18"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.21 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.18"/></geometry></collision>
  </link>

  <link name="link_5">
    <visual><origin xyz="-0.03 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="-0.03 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></collision>
  </link>

  <link name="link_6">
    <visual><origin xyz="-0.02 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="-0.02 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry></collision>
  </link>

  <!-- flange frame, z out of the flange -->
  <link name="tool0"/>

  <link name="gripper">
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.10"/></geometry><material name="gripper_grey"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.10"/></geometry></collision>
  </link>

  <!-- suction face of the gripper: the tool frame -->
  <link name="tcp"/>

  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.335" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0" velocity="4.363323129985824"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.075 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.3161255787892263" upper="0.7853981633974483" effort="0" velocity="4.363323129985824"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.365 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.076941809873252" upper="2.8797932657906435" effort="0" velocity="4.363323129985824"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0.09" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" effort="0" velocity="7.155849933176751"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.405 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="0" velocity="7.155849933176751"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-6.2482787221397" upper="6.2482787221397" effort="0" velocity="11.344640137963141"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="tool0-gripper" type="fixed">
    <parent link="tool0"/><child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="gripper-tcp" type="fixed">
    <parent link="gripper"/><child link="tcp"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
  </joint>
</robot>
