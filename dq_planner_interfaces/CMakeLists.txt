# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
cmake_minimum_required(VERSION 3.8)
project(dq_planner_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/MoveToPose.action"
  "action/PickAndPlace.action"
  "msg/AllowedContact.msg"
  "msg/CollisionObject.msg"
  "msg/Motion.msg"
  "msg/PlannerErrorCode.msg"
  "srv/ApplyPlanningScene.srv"
  "srv/GetPlanningScene.srv"
  "srv/ComputeIK.srv"
  "srv/PlanToPose.srv"
  "srv/PlanCartesianPath.srv"
  "srv/PlanPickAndPlace.srv"
  DEPENDENCIES action_msgs geometry_msgs nav_msgs sensor_msgs shape_msgs std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
