# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One-shot inverse kinematics on the planning loop's machinery (seed notes, note 2).

Each attempt runs the loop with the whole remaining screw per step (tau = 1): the step
``J dq = X^-1 J2 (gamma_goal - gamma)`` is a Gauss-Newton step on the pose, damped
Levenberg-Marquardt style and bounded by the joint limits. The first attempt starts from
the seed; later ones from random configurations, until the time budget is spent.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
import time

from dq_planner.config import IkConfig
from dq_planner.differential import pose_error
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.planner import as_goal
from dq_planner.robot import RobotChain
from dq_planner.step import bounded_step
import numpy as np


# An attempt restarts when its error has not halved within this many iterations...
PROGRESS_WINDOW = 5
# ... unless it is this close [m + rad]: near a singular solution convergence is only linear.
CLOSE_ENOUGH_TO_CONTINUE = 1e-3


@dataclass
class IkResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        success: ``q`` reaches the target within the tolerances (checked by forward
            kinematics) and lies within the joint limits.
        q: the solution, or the best configuration found when ``success`` is False.
        position_error: tip distance [m] from the target at ``q``.
        orientation_error: tip rotation angle [rad] from the target at ``q``.
        iterations: loop iterations over all attempts.
        attempts: starts tried (the seed, then random restarts).
        message: what happened, in words.
    """

    success: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    attempts: int
    message: str


def solve_ik(chain: RobotChain, target: np.ndarray | DualQuaternion,
             seed: np.ndarray | None = None, timeout: float | None = None,
             config: IkConfig | None = None, **overrides: object) -> IkResult:
    """Return joint coordinates that put the tip at ``target`` (base frame).

    Args:
        chain: the robot.
        target: tip pose, a 4x4 matrix or a unit dual quaternion.
        seed: first start (dof,); None means the middle of the limits.
        timeout: time budget [s]; None means ``config.timeout``.
        config: solver settings; ``overrides`` replace single fields (e.g. ``mode``).
    """
    config = config or IkConfig()
    if timeout is not None:
        overrides['timeout'] = timeout
    if overrides:
        config = dataclasses.replace(config, **overrides)
    goal = as_goal(target, 'target')
    start = chain.center.copy() if seed is None else chain.check_configuration(seed, field='seed')
    goal_error = GoalError(goal)
    deadline = time.perf_counter() + config.timeout
    rng = np.random.default_rng(config.random_seed)
    best_q, best_error, best_distance = start, (np.inf, np.inf), np.inf
    found = False
    iterations = attempts = 0
    q0 = start
    while True:
        attempts += 1
        q, converged, used, error = _attempt(chain, q0, goal_error, config, deadline)
        iterations += used
        if converged:
            distance = float(np.linalg.norm(q - start))
            if not found or distance < best_distance:
                best_q, best_error, best_distance, found = q, error, distance, True
            if config.mode == 'speed':
                break
        elif not found and error[0] + error[1] < best_error[0] + best_error[1]:
            best_q, best_error = q, error
        if time.perf_counter() >= deadline:
            break
        q0 = chain.random_configuration(rng)
    return _verified(chain, goal, best_q, found, iterations, attempts, config)


class GoalError:
    """The tip step to a fixed goal, ``tip_twist(a, gamma_step(p, a, goal))``, precomputed.

    Since ``J1(a) a = 0``, ``2 J1(a) (a_goal - a) = 2 vec(a_goal a*)``, which is linear in a:
    a 3x4 matrix fixed by the goal. The goal quaternion is flipped into a's hemisphere.
    """

    def __init__(self, goal: DualQuaternion) -> None:
        self.position = goal.position()
        w, x, y, z = goal.real
        # rows: vector part of goal.real * conjugate(a), as a matrix acting on a
        self._rotation = 2.0 * np.array([[x, -w, z, -y], [y, -z, -w, x], [z, y, -x, -w]])
        self._real = goal.real

    def twist(self, p: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Return ``[dp; 2 J1(a) da]`` (6,) from the tip pose (p, a) to the goal."""
        rotation = self._rotation @ a
        if self._real @ a < 0.0:
            rotation = -rotation
        return np.concatenate((self.position - p, rotation))


def _attempt(chain: RobotChain, q: np.ndarray, goal: GoalError, config: IkConfig,
             deadline: float) -> tuple[np.ndarray, bool, int, tuple[float, float]]:
    """Run one attempt; return (q, converged, iterations, (position, orientation) error)."""
    history = []
    position_error = orientation_error = np.inf
    lower, upper = chain.lower, chain.upper
    for iteration in range(config.max_iterations):
        p, a, jacobian = chain.pose_and_jacobian(q)
        twist = goal.twist(p, a)
        position_error = math.sqrt(twist[:3] @ twist[:3])
        orientation_error = 2.0 * math.asin(min(1.0, 0.5 * math.sqrt(twist[3:] @ twist[3:])))
        if (position_error <= config.position_tolerance
                and orientation_error <= config.orientation_tolerance):
            return q, True, iteration, (position_error, orientation_error)
        error = position_error + orientation_error
        history.append(error)
        stalled = (len(history) > PROGRESS_WINDOW and error > CLOSE_ENOUGH_TO_CONTINUE
                   and error > 0.5 * history[-PROGRESS_WINDOW - 1])
        if stalled or time.perf_counter() >= deadline:
            break
        damping = config.damping + config.error_damping * error * error
        q = chain.clip(q + bounded_step(jacobian, twist, lower - q, upper - q, damping))
    return q, False, len(history), (position_error, orientation_error)


def _verified(chain: RobotChain, goal: DualQuaternion, q: np.ndarray, found: bool,
              iterations: int, attempts: int, config: IkConfig) -> IkResult:
    """Check the answer by forward kinematics and the limits before it is returned."""
    position_error, orientation_error = pose_error(chain.tip_pose(q), goal)
    within = bool(np.all((q >= chain.lower) & (q <= chain.upper)))
    success = (found and within and position_error <= config.position_tolerance
               and orientation_error <= config.orientation_tolerance)
    summary = (f'position error {position_error:.3g} m, orientation error '
               f'{orientation_error:.3g} rad, {attempts} attempts, {iterations} iterations')
    if success:
        message = f'solved: {summary}'
    else:
        message = (f'no solution within {config.timeout:.3g} s (target out of reach or the '
                   f'budget too small); best found: {summary}')
    return IkResult(success, q, position_error, orientation_error, iterations, attempts, message)
