<?xml version="1.0"?>
<!-- Copyright 2026 The dq_planner Authors. SPDX-License-Identifier: Apache-2.0

     Universal Robots UR5e, kinematics only (no meshes, no inertias). Written from
     Universal Robots' published standard Denavit-Hartenberg parameters
     (T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)):
       joint  a [m]      d [m]    alpha [rad]
       1      0          0.1625   pi/2
       2     -0.425      0        0
       3     -0.3922     0        0
       4      0          0.1333   pi/2
       5      0          0.0997   -pi/2
       6      0          0.0996   0
     so base_link is DH frame 0 and tool0 is the flange (DH frame 6). Limits as Universal
     Robots' ROS 2 description gives them (config/ur5e/joint_limits.yaml): +-360 deg on
     every joint but the elbow, +-180 deg there; 180 deg/s on every joint; effort [Nm].
     Acceleration limits are not URDF attributes: see config/ur5e.yaml. -->
<robot name="ur5e">
  <link name="base_link">
    <collision name="base_capsule">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder length="0.09" radius="0.075"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="base_capsule"/>
    </collision_checking>
  </link>
  <link name="shoulder_link">
    <collision name="shoulder_capsule">
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><cylinder length="0.07" radius="0.06"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="shoulder_capsule"/>
    </collision_checking>
  </link>
  <link name="upper_arm_link">
    <collision name="shoulder_joint_capsule">
      <origin xyz="0 0 0.069" rpy="0 0 0"/>
      <geometry><cylinder length="0.138" radius="0.06"/></geometry>
    </collision>
    <collision name="upper_arm_capsule">
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder length="0.425" radius="0.054"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="shoulder_joint_capsule"/>
      <capsule name="upper_arm_capsule"/>
    </collision_checking>
  </link>
  <link name="forearm_link">
    <collision name="elbow_capsule">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder length="0.12" radius="0.05"/></geometry>
    </collision>
    <collision name="forearm_capsule">
      <origin xyz="-0.196 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder length="0.3922" radius="0.04"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="elbow_capsule"/>
      <capsule name="forearm_capsule"/>
    </collision_checking>
  </link>
  <link name="wrist_1_link">
    <collision name="wrist_1_capsule">
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder length="0.1" radius="0.045"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="wrist_1_capsule"/>
    </collision_checking>
  </link>
  <link name="wrist_2_link">
    <collision name="wrist_2_capsule">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder length="0.09" radius="0.045"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="wrist_2_capsule"/>
    </collision_checking>
  </link>
  <link name="wrist_3_link">
    <collision name="wrist_3_capsule">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder length="0.07" radius="0.045"/></geometry>
    </collision>
    <collision_checking>
      <capsule name="wrist_3_capsule"/>
    </collision_checking>
  </link>
  <link name="tool0"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793"
           effort="150"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.1625" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793"
           effort="150"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <!-- +-pi: Universal_Robots_ROS2_Description, config/ur5e/joint_limits.yaml -->
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793"
           effort="150"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793"
           effort="28"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793"
           effort="28"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793"
           effort="28"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
</robot>
