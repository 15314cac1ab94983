# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One-shot inverse kinematics on the planning loop's machinery (seed notes, note 2).

Each attempt runs the loop with the whole remaining screw per step (tau = 1): the step
``J dq = X^-1 J2 (gamma_goal - gamma)`` is a Gauss-Newton step on the pose, damped
Levenberg-Marquardt style and bounded by the joint limits (compiled, in
:class:`~dq_planner.step_kernel.GoalStep`; Pinocchio gives the kinematics). The first
attempt starts from the seed; later ones from random configurations, until the time budget
is spent.
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
from dataclasses import dataclass
import math
import time

from dq_planner.collision import Contact
from dq_planner.config import IkConfig
from dq_planner.differential import pose_error
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.planner import as_goal, Avoidance
from dq_planner.robot import RobotChain
from dq_planner.step_kernel import GoalStep
import numpy as np


# An attempt restarts when its error has not halved within this many iterations...
PROGRESS_WINDOW = 5
# ... unless it is this close [m + rad]: near a singular solution convergence is only linear.
CLOSE_ENOUGH_TO_CONTINUE = 1e-3
# Random starts drawn per restart; the one whose tip is nearest the goal is used ...
RESTART_CANDIDATES = 5
# ... by tip distance [m] plus this weight [m/rad] times the rotation error.
RESTART_ROTATION_WEIGHT = 0.3
# Solutions closer than this in every joint [rad or m] are one solution (IkResult.solutions).
DISTINCT = 1e-3
# With max_solutions, the search also ends once this many attempts in a row found no new
# distinct solution: an arm with fewer branches than asked for (a 6-joint arm has at most
# 8, fewer within its limits and clear of the scene) would otherwise run to the timeout.
SATURATION_ATTEMPTS = 40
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
        contact: with collision avoidance, when every solution found collided: the
            closest pair of the first one, found from the seed (else None).
        solutions: (k, dof) the distinct solutions found, nearest the seed first (distance
            mode finds several: other branches of the arm; speed mode at most one).
    """

    success: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    attempts: int
    message: str
    contact: Contact | None = None
    solutions: np.ndarray | None = None


def solve_ik(chain: RobotChain, target: np.ndarray | DualQuaternion,
             seed: np.ndarray | None = None, timeout: float | None = None,
             config: IkConfig | None = None, avoidance: Avoidance | None = None,
             max_solutions: int | None = None,
             should_stop: Callable[[], bool] | None = None, **overrides: object) -> IkResult:
    """Return joint coordinates that put the tip at ``target`` (base frame).

    Args:
        chain: the robot.
        target: tip pose, a 4x4 matrix or a unit dual quaternion.
        seed: first start (dof,); None means the middle of the limits.
        timeout: time budget [s]; None means ``config.timeout``.
        config: solver settings; ``overrides`` replace single fields (e.g. ``mode``).
        avoidance: when given, a solution with a pair closer than its planning distance
            (``Avoidance.keep``: the safety distance and 0.5 mm) is rejected and the search
            goes on.
        max_solutions: in 'distance' mode, the search ends once it has found this many
            distinct solutions, or SATURATION_ATTEMPTS attempts in a row after the first
            found no new one (None: at the timeout).
        should_stop: polled between attempts; True ends the search as the timeout does.
    """
    started = time.perf_counter()
    config = config or _DEFAULTS
    if timeout is not None and timeout != config.timeout:
        overrides['timeout'] = timeout
    if overrides:
        config = dataclasses.replace(config, **overrides)
    goal = as_goal(target, 'target')
    start = chain.center.copy() if seed is None else chain.check_configuration(seed, field='seed')
    goal_step = _goal_step(chain, goal, config)
    deadline = started + config.timeout
    rng = None
    best_q, best_error, best_distance = start, (np.inf, np.inf), np.inf
    found = False
    contact = None
    iterations = attempts = 0
    solutions = []
    refused = []  # solutions found in collision (turned towards the start)
    q0 = start
    since_new = 0  # attempts since the last new distinct solution
    while True:
        attempts += 1
        q, converged, used, error = _attempt(chain, q0, goal_step, config, deadline)
        iterations += used
        since_new += 1
        if converged:
            turned = chain.turned_towards(q, start)
            # A solution met before was checked then, and its first copy stands: a 6-joint
            # arm meets its few branches again and again until the search saturates.
            new = not (_met(turned, [known for _, known in solutions]) or _met(turned, refused))
            if new and avoidance is not None and not avoidance.scene.is_clear(q, avoidance.keep):
                refused.append(turned)  # the first one (the seed's branch) names the pair
                contact = contact or avoidance.scene.contact_at(q, avoidance.keep)
                converged = False
            elif new:
                q = turned
                distance = float(np.linalg.norm(q - start))
                solutions.append((distance, q))
                since_new = 0
                if not found or distance < best_distance:
                    best_q, best_error, best_distance, found = q, error, distance, True
                if config.mode == 'speed' or (max_solutions is not None
                                              and len(solutions) >= max_solutions):
                    break
        if not converged and not found and error[0] + error[1] < best_error[0] + best_error[1]:
            best_q, best_error = q, error
        if found and max_solutions is not None and since_new >= SATURATION_ATTEMPTS:
            break
        if time.perf_counter() >= deadline or (should_stop is not None and should_stop()):
            break
        rng = rng or np.random.default_rng(config.random_seed)
        q0 = _restart(chain, goal_step, rng)
    result = _verified(chain, goal, best_q, found, iterations, attempts, config)
    if result.success:
        result.solutions = np.array([q for _, q in sorted(solutions, key=lambda s: s[0])])
    if not found and contact is not None:
        result.contact = contact
        result.message = (f'every solution found within {config.timeout:.3g} s is in collision; '
                          f'the closest pair of the first one: {contact.describe()}')
    return result


def _met(q: np.ndarray, known: list[np.ndarray]) -> bool:
    """Return whether q is one of the known solutions (within DISTINCT in every joint).

    One array operation: a redundant arm's search for its whole budget keeps thousands.
    """
    return bool(known) and bool((np.abs(np.asarray(known) - q).max(axis=1) <= DISTINCT).any())


def _goal_step(chain: RobotChain, goal: DualQuaternion, config: IkConfig) -> GoalStep:
    """Return the compiled iteration of :func:`_attempt` for this goal and chain."""
    return GoalStep(goal.position(), goal.real, chain.base_from_world, chain.lower, chain.upper,
                    config.damping, config.error_damping, config.position_tolerance,
                    config.orientation_tolerance)


def _restart(chain: RobotChain, goal: GoalStep, rng: np.random.Generator) -> np.ndarray:
    """Return the start, of RESTART_CANDIDATES random ones, whose tip is nearest the goal.

    A joint that can turn a whole turn starts in the turn with most room to move.
    """
    starts = chain.turned_towards(chain.random_configuration(rng, RESTART_CANDIDATES),
                                  chain.center)
    distances = [goal.distance(chain.world_tip(q), RESTART_ROTATION_WEIGHT) for q in starts]
    return starts[distances.index(min(distances))]


def _attempt(chain: RobotChain, q: np.ndarray, goal: GoalStep, config: IkConfig,
             deadline: float) -> tuple[np.ndarray, bool, int, tuple[float, float]]:
    """Run one attempt; return (q, converged, iterations, (position, orientation) error).

    The hot loop of :func:`solve_ik`: Pinocchio's kinematics, then the compiled step.
    """
    history = []
    position_error = orientation_error = math.inf
    kinematics, update, clock = chain.world_jacobian_and_tip, goal.update, time.perf_counter
    for iteration in range(config.max_iterations):
        jacobian, tip = kinematics(q)
        converged, position_error, orientation_error, q_next = update(jacobian, tip, q)
        if converged:
            return q, True, iteration, (position_error, orientation_error)
        error = position_error + orientation_error
        history.append(error)
        stalled = (len(history) > PROGRESS_WINDOW and error > CLOSE_ENOUGH_TO_CONTINUE
                   and error > 0.5 * history[-PROGRESS_WINDOW - 1])
        if stalled or clock() >= deadline:
            break
        q = q_next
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
