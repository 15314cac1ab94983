<?xml version="1.0"?>
<!-- Copyright 2026 The dq_planner Authors. SPDX-License-Identifier: Apache-2.0

     Franka Emika Panda (FR3 predecessor): kinematics and collision geometry (no visual
     meshes, no inertias).
     Written from Franka's published Denavit-Hartenberg parameters (Craig's convention):
       joint  a [m]    d [m]   alpha [rad]
       1      0        0.333   0
       2      0        0       -pi/2
       3      0        0.316   pi/2
       4      0.0825   0       pi/2
       5     -0.0825   0.384   -pi/2
       6      0        0       pi/2
       7      0.088    0       pi/2
       flange 0        0.107   0
     and its published limits: position [rad], velocity [rad/s]; joint effort [Nm].
     The hand frame is rotated -pi/4 about the flange axis; the TCP lies 0.1034 m beyond it.
     The links' and the hand's collision meshes are franka_description's (Apache-2.0, from
     franka_ros as example-robot-data ships them; urdf/meshes/panda/), the real robot's
     convex shells, so the node plans with geometry that contains the arm.
     The two fingers slide 0 to 0.04 m each along the hand's y axis (the second mimics the
     first); their collision boxes are franka_description's (Apache-2.0), as
     example-robot-data ships them. Acceleration limits are not URDF attributes: see
     config/panda.yaml. -->
<robot name="panda">
  <link name="panda_link0">
    <collision name="panda_link0_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link0.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link1">
    <collision name="panda_link1_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link1.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link2">
    <collision name="panda_link2_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link2.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link3">
    <collision name="panda_link3_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link3.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link4">
    <collision name="panda_link4_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link4.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link5">
    <collision name="panda_link5_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link5.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link6">
    <collision name="panda_link6_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link6.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link7">
    <collision name="panda_link7_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/link7.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_link8"/>
  <link name="panda_hand">
    <collision name="panda_hand_mesh">
      <geometry><mesh filename="package://dq_planner/urdf/meshes/panda/hand.stl"/></geometry>
    </collision>
  </link>
  <link name="panda_hand_tcp"/>
  <link name="panda_leftfinger">
    <collision name="panda_leftfinger_mount">
      <origin xyz="0 0.0185 0.011" rpy="0 0 0"/>
      <geometry><box size="0.022 0.015 0.02"/></geometry>
    </collision>
    <collision name="panda_leftfinger_sledge">
      <origin xyz="0 0.0068 0.0022" rpy="0 0 0"/>
      <geometry><box size="0.022 0.0088 0.0038"/></geometry>
    </collision>
    <collision name="panda_leftfinger_diagonal">
      <origin xyz="0 0.0159 0.02835" rpy="0.5236 0 0"/>
      <geometry><box size="0.0175 0.007 0.0235"/></geometry>
    </collision>
    <collision name="panda_leftfinger_tip">
      <origin xyz="0 0.00758 0.04525" rpy="0 0 0"/>
      <geometry><box size="0.0175 0.0152 0.0185"/></geometry>
    </collision>
  </link>
  <link name="panda_rightfinger">
    <collision name="panda_rightfinger_mount">
      <origin xyz="0 -0.0185 0.011" rpy="0 0 0"/>
      <geometry><box size="0.022 0.015 0.02"/></geometry>
    </collision>
    <collision name="panda_rightfinger_sledge">
      <origin xyz="0 -0.0068 0.0022" rpy="0 0 0"/>
      <geometry><box size="0.022 0.0088 0.0038"/></geometry>
    </collision>
    <collision name="panda_rightfinger_diagonal">
      <origin xyz="0 -0.0159 0.02835" rpy="-0.5236 0 0"/>
      <geometry><box size="0.0175 0.007 0.0235"/></geometry>
    </collision>
    <collision name="panda_rightfinger_tip">
      <origin xyz="0 -0.00758 0.04525" rpy="0 0 0"/>
      <geometry><box size="0.0175 0.0152 0.0185"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.1750" effort="87"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.1750" effort="87"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.1750" effort="87"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.1750" effort="87"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.6100" effort="12"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.6100" effort="12"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.6100" effort="12"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/><child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/><child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <parent link="panda_hand"/><child link="panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" velocity="0.2" effort="100"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" velocity="0.2" effort="100"/>
    <mimic joint="panda_finger_joint1"/>
  </joint>
</robot>
