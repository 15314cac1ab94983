# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Two arms side by side with the shipped files: a Panda in left_arm, a UR5e in right_arm.

Run it with ``ros2 launch dq_planner two_arms.launch.py``.
"""

from launch import LaunchDescription
from launch.actions import GroupAction, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Include dq_planner.launch.py once per arm, each in a scope of its own."""
    share = FindPackageShare('dq_planner')
    arms = (('left_arm', 'panda.yaml'), ('right_arm', 'ur5e.yaml'))
    return LaunchDescription([
        GroupAction([IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, 'launch',
                                                                'dq_planner.launch.py'])),
            launch_arguments={'namespace': namespace,
                              'params_file': PathJoinSubstitution([share, 'config', params])
                              }.items())], scoped=True)
        for namespace, params in arms
    ])
