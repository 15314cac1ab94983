# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cartesian path following (seed notes, note 1): screw segments through waypoints, tracked.

Between consecutive waypoints the tip follows the ScLERP screw. Each path point is the
configuration that puts the tip on the screw at its tau, converged there by the compiled
step (:class:`~dq_planner.step_kernel.ScrewStep`) from the previous point, to a tenth of
the path tolerances. Between two points the tip is checked at the joint-space midpoint:
where it would leave the path tolerance, the step along the screw is halved, down to
MIN_STEP_FRACTION of ``max_linear_step`` / ``max_angular_step``. So the path keeps to its
tolerances by tracking; it stops (as MoveIt's compute_cartesian_path does, returning the
part that can be followed and its fraction) only where the tip cannot be kept on the path
(joint limits, a singularity, out of reach), before a collision, or at a joint-space jump.

The jump tests are MoveIt's (``CartesianInterpolator::checkJointSpaceJump``), run on the
whole path once it is tracked: the relative test cuts the path before the first step whose
joint-space distance (the sum of the joints' absolute changes) exceeds ``jump_threshold``
times the mean step (MoveIt warns that fewer than JUMP_MIN_POINTS points say little, and
runs the test anyway, as here); the absolute test (MoveIt 2) cuts it before the first step
in which a revolute joint changes more than ``revolute_jump_threshold`` or a prismatic one
more than ``prismatic_jump_threshold``. A threshold of 0 turns its test off. Unlike
MoveIt 2, both tests run when both are set (MoveIt runs only the relative one), and a
continuous joint's change is not wrapped: the controller moves it the whole way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import enum

from dq_planner import quaternion as quat
from dq_planner.config import PlannerConfig
from dq_planner.dual_quaternion import DualQuaternion, poses_from_gammas
from dq_planner.planner import (as_goal, Avoidance, MAX_JOINT_STEP, PlanResult, PlanStatus,
                                screw_fraction, stall_reason)
from dq_planner.robot import RobotChain
from dq_planner.sclerp import relative_screw
from dq_planner.step_kernel import ScrewStep
import numpy as np


# Path points converge on their screw targets to this fraction of the path tolerances [-].
POINT_FRACTION = 0.1
# Steps of the compiled loop a path point may take to converge [-].
POINT_ITERATIONS = 30
# The step along the screw is halved down to this fraction of the configured one [-].
MIN_STEP_FRACTION = 1.0 / 64.0
# A tau this close to 1 is the segment's end (sums of steps miss 1 by rounding) [-].
TAU_ROUNDING = 1e-9
# MoveIt's MIN_STEPS_FOR_JUMP_THRESH: fewer points make the relative jump test unreliable.
JUMP_MIN_POINTS = 10


class StopReason(enum.Enum):
    """Why a Cartesian path ended; the values are PlanCartesianPath's constants."""

    COMPLETED = 0
    UNREACHABLE = 1
    PATH_DEVIATION = 2
    JOINT_JUMP = 3
    COLLISION = 4
    CANCELLED = 5


@dataclass
class CartesianResult:
    """Outcome of :func:`plan_cartesian_path`.

    Attributes:
        plan: the followed part: joint path, tip poses, status and message; ``plan.success``
            is True only if the whole path was followed.
        fraction: [0, 1], waypoint segments covered (a partial one counts by its tau).
        max_position_deviation: largest tip distance [m] from the ideal screw path, at the
            path points and the midpoints between them.
        max_orientation_deviation: largest tip rotation [rad] from it, likewise.
        message: what happened, in words.
        stop_reason: why the path ended (COMPLETED when it did not stop).
    """

    plan: PlanResult
    fraction: float
    max_position_deviation: float
    max_orientation_deviation: float
    message: str
    stop_reason: StopReason = StopReason.COMPLETED


@dataclass
class _Tracked:
    """The points of the path tracked so far, with where each lies along it."""

    path: list[np.ndarray]
    gammas: list[np.ndarray]
    fractions: list[float]
    deviations: list[np.ndarray]  # (position [m], rotation [rad]), at and before each point

    def keep(self, count: int) -> None:
        """Drop every point after the first ``count``."""
        for points in (self.path, self.gammas, self.fractions, self.deviations):
            del points[count:]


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
        config: loop settings: step sizes, the path tolerances and the jump thresholds.
        should_stop: polled at every path point; True ends the path where it is.
        avoidance: the scene whose collisions end the path (a start in collision raises
            StartStateInCollisionError); every point keeps the planning distance.
    """
    config = config or PlannerConfig()
    goals = [as_goal(w, f'waypoints[{i}]') for i, w in enumerate(waypoints)]
    q = chain.check_configuration(q_start, field='q_start')
    if avoidance is not None:
        avoidance = avoidance.at_start(q)
    start = chain.tip_pose(q)
    tracked = _Tracked([q], [np.concatenate((start.position(), start.real))], [0.0],
                       [np.zeros(2)])
    reason, detail = StopReason.COMPLETED, ''
    for index, goal in enumerate(goals):
        reason, detail = _track_segment(chain, start, goal, config, should_stop, avoidance,
                                        tracked, index / len(goals), 1.0 / len(goals))
        if reason is not StopReason.COMPLETED:
            detail = f'segment {index} of {len(goals)}: {detail}'
            break
        start = goal
    cut = _jump(chain, np.array(tracked.path), config)
    if cut is not None:
        reason, detail = StopReason.JOINT_JUMP, cut[1]
        tracked.keep(cut[0] + 1)
    fraction = 1.0 if reason is StopReason.COMPLETED else tracked.fractions[-1]
    worst = np.max(tracked.deviations, axis=0)
    if reason is StopReason.COMPLETED:
        message = f'followed all {len(goals)} segments'
    else:
        message = f'stopped at fraction {fraction:.3f}, in {detail}'
    message += (f'; largest deviation from the path {worst[0] * 1e3:.3g} mm / '
                f'{worst[1] * 1e3:.3g} mrad over {len(tracked.path)} points')
    last, goal = tracked.gammas[-1], goals[-1]
    status = {StopReason.COMPLETED: PlanStatus.CONVERGED,
              StopReason.CANCELLED: PlanStatus.CANCELLED}.get(reason, PlanStatus.OFF_PATH)
    plan = PlanResult(reason is StopReason.COMPLETED, status, message, np.array(tracked.path),
                      poses_from_gammas(np.array(tracked.gammas)),
                      float(np.linalg.norm(goal.position() - last[:3])),
                      quat.angle_between(last[3:], goal.real), len(tracked.path), 0,
                      np.array(tracked.fractions), float(worst[0]))
    return CartesianResult(plan, fraction, float(worst[0]), float(worst[1]), message, reason)


def _track_segment(chain: RobotChain, start: DualQuaternion, goal: DualQuaternion,
                   config: PlannerConfig, should_stop: Callable[[], bool] | None,
                   avoidance: Avoidance | None, tracked: _Tracked, offset: float,
                   share: float) -> tuple[StopReason, str]:
    """Add the points of one screw segment to ``tracked``; return why it ended.

    ``offset`` and ``share``: where the segment starts in the path's fraction, and its part.
    """
    kernel = ScrewStep(goal.position(), goal.real, chain.base_from_world, chain.lower,
                       chain.upper, 1.0, config.damping, config.posture_gain, MAX_JOINT_STEP,
                       config.max_linear_step, config.max_angular_step)
    screw = relative_screw(start, goal).log()
    kernel.anchor(start.real, start.dual, screw)
    nominal = screw_fraction(float(np.linalg.norm(screw[3:])), float(np.linalg.norm(screw[:3])),
                             config)
    point = (POINT_FRACTION * config.path_position_tolerance,
             POINT_FRACTION * config.path_orientation_tolerance)
    tolerance = (config.path_position_tolerance, config.path_orientation_tolerance)
    q, tau, dtau = tracked.path[-1], 0.0, nominal
    while tau < 1.0:
        if should_stop is not None and should_stop():
            return StopReason.CANCELLED, 'cancelled'
        target = tau + dtau if tau + dtau < 1.0 - TAU_ROUNDING else 1.0
        q_next, errors = _converge(chain, kernel, q, target, point, dtau / nominal)
        if q_next is None:
            if dtau > nominal * MIN_STEP_FRACTION:
                dtau *= 0.5
                continue
            return StopReason.UNREACHABLE, _unreachable(chain, kernel, q, errors, point)
        gamma = kernel.gamma()
        kernel.measure(*chain.world_jacobian_and_tip(0.5 * (q + q_next)))
        between = kernel.lag(0.5 * (tau + target))
        if between[0] > tolerance[0] or between[1] > tolerance[1]:
            if dtau > nominal * MIN_STEP_FRACTION:
                dtau *= 0.5
                continue
            return StopReason.PATH_DEVIATION, (
                f'between two path points the tip would leave the path by '
                f'{between[0] * 1e3:.3g} mm / {between[1] * 1e3:.3g} mrad (tolerances '
                f'{tolerance[0] * 1e3:.3g} mm / {tolerance[1] * 1e3:.3g} mrad) even at '
                f'{MIN_STEP_FRACTION:g} of the step')
        if avoidance is not None and not avoidance.scene.is_clear(q_next, avoidance.keep):
            contact = avoidance.scene.contact_at(q_next, avoidance.keep)
            return StopReason.COLLISION, f'a collision ahead: {contact.describe()}'
        tracked.deviations.append(np.maximum(errors, between))
        tracked.path.append(q_next)
        tracked.gammas.append(gamma)
        tracked.fractions.append(offset + share * target)
        q, tau, dtau = q_next, target, min(nominal, 2.0 * dtau)
    return StopReason.COMPLETED, ''


def _converge(chain: RobotChain, kernel: ScrewStep, q: np.ndarray, tau: float,
              tolerances: tuple[float, float], share: float
              ) -> tuple[np.ndarray | None, tuple[float, float]]:
    """Return (q with the tip at the screw's tau within tolerances, or None; the errors).

    The posture pull acts on the first step only, scaled by ``share``, the step's part of
    the nominal one: its null-space motion is exact only to first order, so it would keep
    the later steps from converging, and a pull that did not shrink with the step would
    move the tip off the path between two points however close they are.
    """
    for iteration in range(POINT_ITERATIONS):
        kernel.measure(*chain.world_jacobian_and_tip(q))
        errors = kernel.lag(tau)
        if errors[0] <= tolerances[0] and errors[1] <= tolerances[1]:
            return q, errors
        q = kernel.step(q, tau, share if iteration == 0 else 0.0)
    return None, errors


def _unreachable(chain: RobotChain, kernel: ScrewStep, q: np.ndarray,
                 errors: tuple[float, float], tolerances: tuple[float, float]) -> str:
    kernel.measure(*chain.world_jacobian_and_tip(q))
    why = {PlanStatus.JOINT_LIMIT_STALL: 'joints at their limits',
           PlanStatus.SINGULAR: 'a singular configuration'}.get(
        stall_reason(chain, q, kernel.jacobian()), 'the next point out of reach')
    return (f'the tip cannot be kept on the path ({why}): {errors[0] * 1e3:.3g} mm / '
            f'{errors[1] * 1e3:.3g} mrad from the next point on it, tolerances '
            f'{tolerances[0] * 1e3:.3g} mm / {tolerances[1] * 1e3:.3g} mrad')


def _jump(chain: RobotChain, path: np.ndarray, config: PlannerConfig) -> tuple[int, str] | None:
    """Return (last point kept, why) where MoveIt's jump tests cut ``path``, or None."""
    if len(path) < 2:
        return None
    steps = np.abs(np.diff(path, axis=0))
    cuts = []
    if config.jump_threshold > 0.0:
        distances = steps.sum(axis=1)
        limit = config.jump_threshold * distances.mean()
        over = np.flatnonzero(distances > limit)
        if len(over):
            cuts.append((int(over[0]), (
                f'a joint-space jump: step {int(over[0])} moves the joints by '
                f'{distances[over[0]]:.3g} in all, more than {config.jump_threshold:g} times '
                f'the mean step {distances.mean():.3g}')))
    prismatic = np.array([joint.kind == 'prismatic' for joint in chain.joints])
    for threshold, kind in ((config.revolute_jump_threshold, ~prismatic),
                            (config.prismatic_jump_threshold, prismatic)):
        if threshold > 0.0 and kind.any():
            over = np.argwhere(steps[:, kind] > threshold)
            if len(over):
                step, joint = int(over[0][0]), np.flatnonzero(kind)[over[0][1]]
                cuts.append((step, (f'a joint-space jump: {chain.joint_names[joint]} changes '
                                    f'by {steps[step, joint]:.3g} in step {step}, more than '
                                    f'{threshold:g}')))
    return min(cuts) if cuts else None
