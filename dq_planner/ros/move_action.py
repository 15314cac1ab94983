# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The move_to_pose action: plan (feedback: the screw's progress), publish, answer.

A cancel while planning stops the plan and the goal ends cancelled. When the node stops,
new goals are rejected and a goal in progress is aborted with a result (the node keeps
spinning until every goal in progress has answered, :meth:`MoveAction.drain`), so that no
client waits for ever and nothing is published through a destroyed action server.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from dq_planner.ros.pipeline import CheckedPlan, report_failure, RequestError
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import PlannerErrorCode
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node

# Plans a goal: (request, cancelled(), on_progress(tau)) -> (plan, note for the result).
PlanRequest = Callable[[MoveToPose.Goal, Callable[[], bool], Callable[[float], None]],
                       tuple[CheckedPlan, str]]


class MoveAction:
    """The move_to_pose action server of a node."""

    def __init__(self, node: Node, plan: PlanRequest, publish: Callable[[CheckedPlan], None],
                 stopping: threading.Event, callback_group) -> None:
        """Serve move_to_pose on ``node``; ``stopping`` set means abort and reject."""
        self._node, self._plan, self._publish, self._stopping = node, plan, publish, stopping
        self._active = 0
        self._idle = threading.Condition()
        self._server = ActionServer(
            node, MoveToPose, 'move_to_pose', self._execute,
            goal_callback=self._on_goal_request,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=callback_group)

    def drain(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] until no goal is in progress; return whether none is.

        The executor must keep spinning meanwhile (results go out through it).
        """
        end = time.monotonic() + timeout
        with self._idle:
            while self._active:
                left = end - time.monotonic()
                if left <= 0.0:
                    return False
                self._idle.wait(left)
        return True

    def destroy(self) -> None:
        """Destroy the action server (after :meth:`drain`)."""
        self._server.destroy()

    def _on_goal_request(self, goal: MoveToPose.Goal) -> GoalResponse:
        if self._stopping.is_set():
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, handle) -> MoveToPose.Result:
        with self._idle:
            self._active += 1
        try:
            return self._serve(handle)
        finally:
            with self._idle:
                self._active -= 1
                self._idle.notify_all()

    def _serve(self, handle) -> MoveToPose.Result:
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
            code, message = report_failure(self._node.get_logger(), 'move_to_pose', error)
            if self._stopping.is_set() and code == PlannerErrorCode.PREEMPTED:
                message = 'the node is shutting down'
            result.success, result.error_code.val, result.message = False, code, message
            if handle.is_cancel_requested:
                handle.canceled()
                return result
            self._node.get_logger().warning(f'move_to_pose failed: {message}')
            handle.abort()
            return result
        handle.publish_feedback(MoveToPose.Feedback(phase=MoveToPose.Feedback.PUBLISHED,
                                                    progress=1.0))
        result.success, result.error_code.val = True, PlannerErrorCode.SUCCESS
        result.message = plan.result.message + note
        result.trajectory, result.planned_path = plan.trajectory, plan.path
        result.position_error = plan.result.position_error
        result.orientation_error = plan.result.orientation_error
        result.screw_deviation = plan.result.screw_deviation
        result.motion.val = plan.motion.value
        handle.succeed()
        self._node.get_logger().info(f'move_to_pose: published {len(plan.trajectory.points)} '
                                     f'points, motion {plan.motion.name}')
        return result
