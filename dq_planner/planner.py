# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The seed notes' planning loop (page 11): a joint path that moves the tip along a screw.

1. The goal pose as a unit dual quaternion A_f.
2. From the current tip pose A_s, ScLERP a step towards A_f: A_n = sclerp(A_s, A_f, tau),
   tau chosen so the step is at most ``max_linear_step`` and ``max_angular_step``.
3. ``theta += beta * B (gamma(A_n) - gamma(A_s))`` with ``B = J^T (J J^T)^-1 J2``, solved as a
   damped, box-bounded least-squares step (:mod:`dq_planner.step`) so no joint leaves its
   limits.
4. Forward kinematics gives the new A_s.
5. Stop when A_s is within the tolerances of A_f (not of the previous A_s), when progress
   stalls, or at the iteration cap; otherwise go back to 2.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dq_planner.config import PlannerConfig
from dq_planner.differential import gamma_step, tip_twist
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.errors import InvalidInputError
from dq_planner.robot import RobotChain
from dq_planner.sclerp import sclerp
from dq_planner.step import bounded_step, posture_step

# Characteristic length [m per rad] that weighs rotation against translation in progress.
PROGRESS_LENGTH = 0.1
# A step must shrink the weighted error by this fraction to count as progress [-].
PROGRESS_FRACTION = 1e-3
# A joint this close to a limit counts as at the limit [rad or m].
AT_LIMIT = 1e-6
# Smallest singular value [m or rad per rad] below which a stall is called singular.
SINGULAR_VALUE = 1e-3
# Largest joint change of one step [rad or m]; keeps consecutive points close.
MAX_JOINT_STEP = 0.1


class PlanStatus(enum.Enum):
    """How a plan ended."""

    CONVERGED = 'converged'
    JOINT_LIMIT_STALL = 'joint_limit_stall'
    SINGULAR = 'singular'
    STALLED = 'stalled'
    ITERATION_CAP = 'iteration_cap'
    CANCELLED = 'cancelled'


@dataclass
class PlanResult:
    """A joint path from the start towards the goal.

    Attributes:
        success: the last configuration reaches the goal within the tolerances.
        status: how the loop ended; ``message`` says why in words.
        path: (k, dof) joint coordinates, the start first; all within the limits.
        poses: the k tip poses (base frame) along the path.
        position_error: distance [m] from the last pose to the goal.
        orientation_error: rotation angle [rad] from the last pose to the goal.
        iterations: loop iterations run.
    """

    success: bool
    status: PlanStatus
    message: str
    path: np.ndarray
    poses: list[DualQuaternion]
    position_error: float
    orientation_error: float
    iterations: int


def as_goal(goal: np.ndarray | DualQuaternion, field: str = 'goal') -> DualQuaternion:
    """Return a goal given as a 4x4 pose or a dual quaternion as a unit dual quaternion."""
    if isinstance(goal, DualQuaternion):
        if not (np.isfinite(goal.real).all() and np.isfinite(goal.dual).all()):
            raise InvalidInputError(field, 'pose has non-finite components')
        if not goal.is_unit(1e-6):
            raise InvalidInputError(field, 'dual quaternion is not unit')
        return goal
    pose = np.asarray(goal, dtype=float)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InvalidInputError(field, 'expected a finite 4x4 homogeneous matrix')
    rotation = pose[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
        raise InvalidInputError(field, 'the 3x3 block is not a rotation matrix')
    return DualQuaternion.from_matrix(pose)


def screw_fraction(position_step: float, angle_step: float, config: PlannerConfig) -> float:
    """Return the tau in (0, 1] that keeps a screw step within the configured step sizes."""
    tau = 1.0
    if position_step > config.max_linear_step:
        tau = config.max_linear_step / position_step
    if angle_step > config.max_angular_step:
        tau = min(tau, config.max_angular_step / angle_step)
    return tau


def _rotation_angle(twist: np.ndarray) -> float:
    """Return the angle [rad] of the rotation step in a tip twist ``[dp; 2 vec(a_n a*)]``."""
    return 2.0 * float(np.arcsin(min(1.0, 0.5 * np.linalg.norm(twist[3:]))))


def plan_to_pose(chain: RobotChain, q_start: np.ndarray, goal: np.ndarray | DualQuaternion,
                 config: PlannerConfig | None = None,
                 should_stop: Callable[[], bool] | None = None) -> PlanResult:
    """Plan a joint path from ``q_start`` that moves the tip to ``goal`` along a screw.

    Args:
        chain: the robot.
        q_start: start joint coordinates (dof,), within the limits.
        goal: tip goal in the base frame, a 4x4 pose or a unit dual quaternion.
        config: loop settings; defaults converge on ordinary arms.
        should_stop: polled every iteration; returning True cancels the plan.
    """
    config = config or PlannerConfig()
    goal = as_goal(goal)
    q = chain.check_configuration(q_start, field='q_start')
    path = [q.copy()]
    poses = []
    best = np.inf
    last_progress = 0
    status = PlanStatus.ITERATION_CAP
    iteration = 0
    for iteration in range(config.max_iterations + 1):
        p, a, jacobian = chain.pose_and_jacobian(q)
        pose = DualQuaternion.from_pose(p, a)
        poses.append(pose)
        error = tip_twist(a, gamma_step(p, a, goal))
        position_error, orientation_error = float(np.linalg.norm(error[:3])), _rotation_angle(error)
        if (position_error <= config.position_tolerance
                and orientation_error <= config.orientation_tolerance):
            status = PlanStatus.CONVERGED
            break
        weighted = position_error + PROGRESS_LENGTH * orientation_error
        if weighted < best * (1.0 - PROGRESS_FRACTION):
            best, last_progress = weighted, iteration
        elif iteration - last_progress >= config.stall_iterations:
            status = _stall_reason(chain, q, jacobian)
            break
        if should_stop is not None and should_stop():
            status = PlanStatus.CANCELLED
            break
        if iteration == config.max_iterations:
            break
        tau = screw_fraction(position_error, orientation_error, config)
        target = goal if tau >= 1.0 else sclerp(pose, goal, tau)
        twist = config.beta * tip_twist(a, gamma_step(p, a, target))
        lower = np.maximum(chain.lower - q, -MAX_JOINT_STEP)
        upper = np.minimum(chain.upper - q, MAX_JOINT_STEP)
        dq = bounded_step(jacobian, twist, lower, upper, config.damping, config.posture_weight,
                          posture_step(q, chain.lower, chain.upper))
        q = chain.clip(q + dq)
        path.append(q.copy())
    if len(path) > len(poses):  # the loop stopped before evaluating the last step
        path.pop()
    return PlanResult(status is PlanStatus.CONVERGED, status,
                      _message(chain, status, q, position_error, orientation_error, iteration),
                      np.array(path), poses, position_error, orientation_error, iteration)


def _stall_reason(chain: RobotChain, q: np.ndarray, jacobian: np.ndarray) -> PlanStatus:
    at_limit = (q <= chain.lower + AT_LIMIT) | (q >= chain.upper - AT_LIMIT)
    if at_limit.any():
        return PlanStatus.JOINT_LIMIT_STALL
    if np.linalg.svd(jacobian, compute_uv=False)[-1] < SINGULAR_VALUE:
        return PlanStatus.SINGULAR
    return PlanStatus.STALLED


def _message(chain: RobotChain, status: PlanStatus, q: np.ndarray, position_error: float,
             orientation_error: float, iterations: int) -> str:
    errors = (f'position error {position_error * 1e3:.3g} mm, orientation error '
              f'{orientation_error * 1e3:.3g} mrad after {iterations} iterations')
    if status is PlanStatus.CONVERGED:
        return f'reached the goal: {errors}'
    if status is PlanStatus.JOINT_LIMIT_STALL:
        at_limit = [name for name, value, low, high in zip(chain.joint_names, q, chain.lower,
                                                           chain.upper)
                    if value <= low + AT_LIMIT or value >= high - AT_LIMIT]
        return f'stalled with joints at their limits ({", ".join(at_limit)}): {errors}'
    if status is PlanStatus.SINGULAR:
        return f'stalled at a singular configuration: {errors}'
    if status is PlanStatus.STALLED:
        return f'stopped making progress (goal out of reach?): {errors}'
    if status is PlanStatus.CANCELLED:
        return f'cancelled: {errors}'
    return f'iteration cap reached: {errors}'
