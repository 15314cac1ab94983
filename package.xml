<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dq_planner</name>
  <version>0.1.0</version>
  <description>
    Dual-quaternion (ScLERP) motion planning and inverse kinematics for robot arms: a goal
    pose in, a joint trajectory that joint_trajectory_controller accepts out.
  </description>
  <maintainer email="dev@dq-planner.invalid">dq_planner developers</maintainer>
  <license>Apache-2.0</license>

  <build_depend>cython3</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>dq_planner_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-lxml</exec_depend>
  <!-- Not in rosdep for every platform: installed from PyPI (requirements.txt). -->
  <!-- pin (Pinocchio, with coal), yourdfpy, toppra, daqp -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
