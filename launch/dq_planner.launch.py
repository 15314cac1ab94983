# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Start one dq_planner node from a params file, in a namespace.

For example ``ros2 launch dq_planner dq_planner.launch.py namespace:=right_arm
params_file:=$(ros2 pkg prefix dq_planner)/share/dq_planner/config/ur5e.yaml``; without
arguments, the shipped Panda at the root. The shipped params files match the node under
any namespace (their key is ``/**``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments params_file and namespace, and the node."""
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare('dq_planner'), 'config',
                                                'panda.yaml']),
            description='the node parameters (default: the shipped Panda)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node, its topics and services'),
        Node(package='dq_planner', executable='dq_planner_node', name='dq_planner',
             namespace=LaunchConfiguration('namespace'),
             parameters=[LaunchConfiguration('params_file')], output='screen'),
    ])
