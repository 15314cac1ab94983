# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cartesian path following (seed notes, note 1): screw segments through waypoints.

Between consecutive waypoints the tip follows the ScLERP screw, tracked by the planning
loop without re-anchoring: a tip that cannot follow, a deviation beyond the path
tolerances, a joint-space jump, or (with a collision scene) a point closer to a collision
than the safety distance ends the path there. As in MoveIt's compute_cartesian_path, the
part that can be followed is returned with the fraction of the path it covers; the path
does not bend around obstacles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dq_planner.collision import Contact
from dq_planner.config import PlannerConfig
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.planner import as_goal, Avoidance, PlanResult, PlanStatus, track_screw
from dq_planner.robot import RobotChain
from dq_planner.sclerp import screw_deviation
import numpy as np


# Steps before the jump test starts: the mean of fewer steps says little.
JUMP_MIN_STEPS = 3


@dataclass
class CartesianResult:
    """Outcome of :func:`plan_cartesian_path`.

    Attributes:
        plan: the followed part: joint path, tip poses, status and message of the last
            segment run; ``plan.success`` is True only if the whole path was followed.
        fraction: [0, 1], waypoint segments covered (a partial one counts by its tau).
        max_position_deviation: largest tip distance [m] from the ideal screw path.
        max_orientation_deviation: largest tip rotation [rad] from the ideal screw path.
        message: what happened, in words.
    """

    plan: PlanResult
    fraction: float
    max_position_deviation: float
    max_orientation_deviation: float
    message: str


def plan_cartesian_path(chain: RobotChain, q_start: np.ndarray,
                        waypoints: list[np.ndarray | DualQuaternion],
                        config: PlannerConfig | None = None,
                        should_stop: Callable[[], bool] | None = None,
                        avoidance: Avoidance | None = None) -> CartesianResult:
    """Follow the screw path from the tip pose at ``q_start`` through ``waypoints``.

    Args:
        chain: the robot.
        q_start: start joint coordinates (dof,) within the limits.
        waypoints: tip poses in the base frame (4x4 or unit dual quaternions), in order.
        config: loop settings, including the path tolerances and the jump threshold.
        should_stop: polled every iteration; True ends the path where it is.
        avoidance: the scene whose collisions end the path (a start in collision raises
            StartStateInCollisionError).
    """
    config = config or PlannerConfig()
    goals = [as_goal(w, f'waypoints[{i}]') for i, w in enumerate(waypoints)]
    q = chain.check_configuration(q_start, field='q_start')
    if avoidance is not None:
        avoidance.check_start(q)
    start = chain.tip_pose(q)
    path, poses = [q], [start]
    worst = np.zeros(2)
    steps: list[float] = []
    fraction = 0.0
    result = None
    message = f'followed all {len(goals)} segments'
    for index, goal in enumerate(goals):
        result = track_screw(chain, q, start, goal, config, should_stop, reanchor=False)
        distances, angles = screw_deviation(result.poses, start, goal)
        good = _followed_points(result, distances, angles, steps, config)
        collision = None
        if avoidance is not None:
            collision = _first_collision(result.path[:good], avoidance)
            if collision is not None:
                good = collision[0]
        worst = np.maximum(worst, [distances[:good].max(), angles[:good].max()])
        path.extend(result.path[1:good])
        poses.extend(result.poses[1:good])
        q = path[-1]
        if good < len(result.path) or not result.success:
            fraction = (index + float(result.progress[good - 1])) / len(goals)
            reason = (f'a collision ahead: {collision[1].describe()}' if collision is not None
                      else _reason(result, good, distances, angles, config))
            message = (f'stopped in segment {index} of {len(goals)} at fraction {fraction:.3f}: '
                       f'{reason}')
            break
        fraction = (index + 1) / len(goals)
        start = goal
    plan = PlanResult(fraction >= 1.0, result.status, message, np.array(path), poses,
                      result.position_error, result.orientation_error, result.iterations,
                      0, result.progress)
    return CartesianResult(plan, fraction, float(worst[0]), float(worst[1]), message)


def _followed_points(result: PlanResult, distances: np.ndarray, angles: np.ndarray,
                     steps: list[float], config: PlannerConfig) -> int:
    """Return how many leading points of a segment stay on the path without a jump."""
    for i in range(len(result.path)):
        if (distances[i] > config.path_position_tolerance
                or angles[i] > config.path_orientation_tolerance):
            return max(i, 1)
        if i > 0:
            step = float(np.abs(result.path[i] - result.path[i - 1]).max())
            if len(steps) >= JUMP_MIN_STEPS and step > config.jump_threshold * np.mean(steps):
                return i
            steps.append(step)
    return len(result.path)


def _first_collision(path: np.ndarray, avoidance: Avoidance) -> tuple[int, Contact] | None:
    """Return (index, pair) of the first point of ``path`` within the safety distance."""
    for i, q in enumerate(path):
        contact = avoidance.scene.closest(q, within=avoidance.config.safety_distance)
        if contact is not None:
            return max(i, 1), contact
    return None


def _reason(result: PlanResult, good: int, distances: np.ndarray, angles: np.ndarray,
            config: PlannerConfig) -> str:
    if good < len(result.path):
        if (distances[good] > config.path_position_tolerance
                or angles[good] > config.path_orientation_tolerance):
            return (f'the tip would leave the path by {distances[good] * 1e3:.3g} mm / '
                    f'{angles[good] * 1e3:.3g} mrad (tolerances '
                    f'{config.path_position_tolerance * 1e3:.3g} mm / '
                    f'{config.path_orientation_tolerance * 1e3:.3g} mrad)')
        return (f'a joint-space jump (more than {config.jump_threshold:g} times the mean step: a '
                f'configuration flip)')
    if result.status is PlanStatus.OFF_PATH:
        return 'the tip could not follow the screw (joint limits or a singularity ahead)'
    return result.message
