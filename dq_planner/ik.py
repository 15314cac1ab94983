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
# Random starts drawn per restart; the one whose tip is nearest the goal is used ...
RESTART_CANDIDATES = 5
# ... by tip distance [m] plus this weight [m/rad] times the rotation error.
RESTART_ROTATION_WEIGHT = 0.3
_DEFAULTS = IkConfig()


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
    started = time.perf_counter()
    config = config or _DEFAULTS
    if timeout is not None and timeout != config.timeout:
        overrides['timeout'] = timeout
    if overrides:
        config = dataclasses.replace(config, **overrides)
    goal = as_goal(target, 'target')
    start = chain.center.copy() if seed is None else chain.check_configuration(seed, field='seed')
    goal_error = GoalError(goal)
    deadline = started + config.timeout
    rng = None
    best_q, best_error, best_distance = start, (np.inf, np.inf), np.inf
    found = False
    iterations = attempts = 0
    q0 = start
    while True:
        attempts += 1
        q, converged, used, error = _attempt(chain, q0, goal_error, config, deadline)
        iterations += used
        if converged:
            q = chain.turned_towards(q, start)
            distance = float(np.linalg.norm(q - start))
            if not found or distance < best_distance:
                best_q, best_error, best_distance, found = q, error, distance, True
            if config.mode == 'speed':
                break
        elif not found and error[0] + error[1] < best_error[0] + best_error[1]:
            best_q, best_error = q, error
        if time.perf_counter() >= deadline:
            break
        rng = rng or np.random.default_rng(config.random_seed)
        q0 = _restart(chain, goal_error, rng)
    return _verified(chain, goal, best_q, found, iterations, attempts, config)


class GoalError:
    """The tip step to a fixed goal, ``tip_twist(a, gamma_step(p, a, goal))``, precomputed.

    Since ``J1(a) a = 0``, ``2 J1(a) (a_goal - a) = 2 vec(a_goal a*)``, which is linear in a:
    a 3x4 matrix fixed by the goal. So the step is affine in ``gamma = [p; a]``:
    ``offset + M gamma``, with the goal quaternion flipped into a's hemisphere.
    """

    def __init__(self, goal: DualQuaternion) -> None:
        w, x, y, z = goal.real.tolist()
        matrix = np.zeros((6, 7))
        matrix[:3, :3] = -np.eye(3)
        # rows: vector part of goal.real * conjugate(a), as a matrix acting on a
        matrix[3:, 3:] = 2.0 * np.array([[x, -w, z, -y], [y, -z, -w, x], [z, y, -x, -w]])
        flipped = matrix.copy()
        flipped[3:] *= -1.0
        self._matrices = (matrix, flipped)
        self._offset = np.concatenate((goal.position(), np.zeros(3)))
        self._real = goal.real

    def twist(self, gamma: np.ndarray) -> np.ndarray:
        """Return ``[dp; 2 J1(a) da]`` (6,) from the tip's ``gamma = [p; a]`` to the goal."""
        flip = int(self._real.dot(gamma[3:]) < 0.0)
        return self._offset + self._matrices[flip].dot(gamma)

    def twists(self, gammas: np.ndarray) -> np.ndarray:
        """Return :meth:`twist` of each row of ``gammas`` (n, 7), as rows (n, 6)."""
        twists = self._offset + gammas.dot(self._matrices[0].T)
        twists[gammas[:, 3:].dot(self._real) < 0.0, 3:] *= -1.0
        return twists


def _restart(chain: RobotChain, goal: GoalError, rng: np.random.Generator) -> np.ndarray:
    """Return the start, of RESTART_CANDIDATES random ones, whose tip is nearest the goal.

    A joint that can turn a whole turn starts in the turn with most room to move.
    """
    starts = chain.turned_towards(chain.random_configuration(rng, RESTART_CANDIDATES),
                                  chain.center)
    twists = goal.twists(np.array([chain.gamma_and_jacobian(q)[0] for q in starts]))
    errors = (np.linalg.norm(twists[:, :3], axis=1)
              + RESTART_ROTATION_WEIGHT * np.linalg.norm(twists[:, 3:], axis=1))
    return starts[int(np.argmin(errors))]


def _attempt(chain: RobotChain, q: np.ndarray, goal: GoalError, config: IkConfig,
             deadline: float) -> tuple[np.ndarray, bool, int, tuple[float, float]]:
    """Run one attempt; return (q, converged, iterations, (position, orientation) error).

    The hot loop of :func:`solve_ik`, written for speed: scalars as Python floats.
    """
    history = []
    position_error = orientation_error = math.inf
    lower, upper = chain.lower, chain.upper
    position_tolerance = config.position_tolerance
    orientation_tolerance = config.orientation_tolerance
    damping, error_damping = config.damping, config.error_damping
    clock = time.perf_counter
    for iteration in range(config.max_iterations):
        gamma, jacobian = chain.gamma_and_jacobian(q)
        twist = goal.twist(gamma)
        dx, dy, dz, rx, ry, rz = twist.tolist()
        position_error = math.sqrt(dx * dx + dy * dy + dz * dz)
        orientation_error = 2.0 * math.asin(min(1.0, 0.5 * math.sqrt(rx * rx + ry * ry + rz * rz)))
        if position_error <= position_tolerance and orientation_error <= orientation_tolerance:
            return q, True, iteration, (position_error, orientation_error)
        error = position_error + orientation_error
        history.append(error)
        stalled = (len(history) > PROGRESS_WINDOW and error > CLOSE_ENOUGH_TO_CONTINUE
                   and error > 0.5 * history[-PROGRESS_WINDOW - 1])
        if stalled or clock() >= deadline:
            break
        step = bounded_step(jacobian, twist, lower - q, upper - q,
                            damping + error_damping * error * error)
        q = chain.clip(q + step)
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
