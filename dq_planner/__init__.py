# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""dq_planner: dual-quaternion (ScLERP) motion planning and IK for robot arms.

The core imports no ROS: quaternions are (w, x, y, z), poses are 4x4 matrices or
:class:`DualQuaternion`, joint coordinates are one number per chain joint (rad or m).
"""

import importlib

# Each public name and the module it comes from, imported when first asked for (PEP 562):
# a process that needs only part of the core (the node's launcher, which starts the core
# server before anything else) does not pay for importing all of it.
_SOURCES = {
    'ConfigError': 'errors', 'DqPlannerError': 'errors', 'InvalidInputError': 'errors',
    'JointLimitError': 'errors', 'UrdfError': 'errors',
    'IkConfig': 'config', 'PlannerConfig': 'config', 'TimingConfig': 'config',
    'DualQuaternion': 'dual_quaternion', 'IkResult': 'ik', 'solve_ik': 'ik',
    'PlanResult': 'planner', 'PlanStatus': 'planner', 'plan_to_pose': 'planner',
    'RobotChain': 'robot', 'load_chain': 'robot', 'sclerp': 'sclerp', 'screw_path': 'sclerp',
}

__all__ = [
    'ConfigError', 'DqPlannerError', 'DualQuaternion', 'IkConfig', 'IkResult',
    'InvalidInputError', 'JointLimitError', 'PlanResult', 'PlanStatus', 'PlannerConfig',
    'RobotChain', 'TimingConfig', 'UrdfError', 'load_chain', 'plan_to_pose', 'sclerp',
    'screw_path', 'solve_ik',
]


def __getattr__(name: str) -> object:
    """Import a public name's module on first use."""
    if name not in _SOURCES:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'dq_planner.{_SOURCES[name]}'), name)


def __dir__() -> list[str]:
    """List the public names too (they are not attributes until first used)."""
    return sorted(set(globals()) | set(__all__))
