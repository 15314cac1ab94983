# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""dq_planner: dual-quaternion (ScLERP) motion planning and IK for robot arms.

The core imports no ROS: quaternions are (w, x, y, z), poses are 4x4 matrices or
:class:`DualQuaternion`, joint coordinates are one number per chain joint (rad or m).
"""

from dq_planner.config import IkConfig, PlannerConfig, TimingConfig
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.errors import (ConfigError, DqPlannerError, InvalidInputError, JointLimitError,
                               UrdfError)
from dq_planner.ik import IkResult, solve_ik
from dq_planner.planner import plan_to_pose, PlanResult, PlanStatus
from dq_planner.robot import load_chain, RobotChain
from dq_planner.sclerp import sclerp, screw_path


__all__ = [
    'ConfigError', 'DqPlannerError', 'DualQuaternion', 'IkConfig', 'IkResult',
    'InvalidInputError', 'JointLimitError', 'PlanResult', 'PlanStatus', 'PlannerConfig',
    'RobotChain', 'TimingConfig', 'UrdfError', 'load_chain', 'plan_to_pose', 'sclerp',
    'screw_path', 'solve_ik',
]
