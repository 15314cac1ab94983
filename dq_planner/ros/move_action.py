# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The move_to_pose action: plan (feedback: the screw's progress), publish, answer.

A cancel while planning stops the plan and the goal ends cancelled. When the node stops,
a goal in progress is aborted with a result (:mod:`dq_planner.ros.draining_action`).
"""

from __future__ import annotations

from collections.abc import Callable
import threading

from dq_planner.ros.draining_action import DrainingAction
from dq_planner.ros.pipeline import CheckedPlan, RequestError
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import PlannerErrorCode
from rclpy.node import Node

# Plans a goal: (request, cancelled(), on_progress(tau)) -> (plan, note for the result).
PlanRequest = Callable[[MoveToPose.Goal, Callable[[], bool], Callable[[float], None]],
                       tuple[CheckedPlan, str]]


class MoveAction(DrainingAction):
    """The move_to_pose action server of a node."""

    def __init__(self, node: Node, plan: PlanRequest, publish: Callable[[CheckedPlan], None],
                 stopping: threading.Event, callback_group) -> None:
        """Serve move_to_pose on ``node``; ``stopping`` set means abort and reject."""
        self._node, self._plan, self._publish, self._stopping = node, plan, publish, stopping
        super().__init__(node, MoveToPose, 'move_to_pose', self._goal, stopping,
                         callback_group)

    def _goal(self, handle) -> MoveToPose.Result:
        result = MoveToPose.Result()
        handle.publish_feedback(MoveToPose.Feedback(phase=MoveToPose.Feedback.PLANNING,
                                                    progress=0.0))

        def report(tau: float) -> None:
            if not self._stopping.is_set():
                handle.publish_feedback(MoveToPose.Feedback(phase=MoveToPose.Feedback.PLANNING,
                                                            progress=tau))

        def cancelled() -> bool:
            return handle.is_cancel_requested or self._stopping.is_set()

        try:
            if self._stopping.is_set():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'the node is shutting down')
            plan, note = self._plan(handle.request, cancelled, report)
            if handle.is_cancel_requested:
                raise RequestError(PlannerErrorCode.PREEMPTED, 'cancelled')
            if self._stopping.is_set():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'the node is shutting down')
            self._publish(plan)
        except Exception as error:
            return self.failed(handle, result, error)
        handle.publish_feedback(MoveToPose.Feedback(phase=MoveToPose.Feedback.PUBLISHED,
                                                    progress=1.0))
        result.success, result.error_code.val = True, PlannerErrorCode.SUCCESS
        result.message = plan.result.message + note
        result.trajectory = plan.trajectory
        if handle.request.return_planned_path:
            result.planned_path = plan.path
        result.position_error = plan.result.position_error
        result.orientation_error = plan.result.orientation_error
        result.screw_deviation = plan.result.screw_deviation
        result.motion.val = plan.motion.value
        handle.succeed()
        self._node.get_logger().info(f'move_to_pose: published {len(plan.trajectory.points)} '
                                     f'points, motion {plan.motion.name}')
        return result
