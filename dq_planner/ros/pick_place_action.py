# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The pick_and_place action: plan_pick_and_place with feedback per stage, and cancel.

The goal is the service's request and the result its response; feedback names the grasp
and the stage as each stage begins to be planned. A cancel stops the task between (and
within the free motions of) its stages. Like the service it plans only: the task's tip
path goes out for RViz, nothing is executed.
"""

from __future__ import annotations

from collections.abc import Callable
import threading

from dq_planner.ros.draining_action import DrainingAction
from dq_planner.ros.pick_place import (fill_answer, OnStage, PickAndPlacePlan, StageError,
                                       task_path)
from dq_planner.ros.pipeline import RequestError
from dq_planner_interfaces.action import PickAndPlace
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import PlanPickAndPlace
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node

# Plans a task: (request, cancelled(), on_stage) -> the task.
PlanTask = Callable[[PlanPickAndPlace.Request, Callable[[], bool], OnStage], PickAndPlacePlan]


class PickPlaceAction(DrainingAction):
    """The pick_and_place action server of a node."""

    def __init__(self, node: Node, plan: PlanTask, show: Callable[[PathMsg], None],
                 stopping: threading.Event, callback_group) -> None:
        """Serve pick_and_place on ``node``; ``show`` publishes a planned task's path."""
        self._plan, self._show = plan, show
        super().__init__(node, PickAndPlace, 'pick_and_place', self._goal, stopping,
                         callback_group)

    def _goal(self, handle) -> PickAndPlace.Result:
        result = PickAndPlace.Result()

        def on_stage(grasp: int, index: int, stage: str) -> None:
            if not self._stopping.is_set():
                handle.publish_feedback(PickAndPlace.Feedback(
                    grasp_index=grasp, stage_index=index, stage=stage))

        def cancelled() -> bool:
            return handle.is_cancel_requested or self._stopping.is_set()

        goal = handle.request
        request = PlanPickAndPlace.Request(**{
            field: getattr(goal, field)
            for field in PlanPickAndPlace.Request.get_fields_and_field_types()})
        try:
            if self._stopping.is_set():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'the node is shutting down')
            task = self._plan(request, cancelled, on_stage)
            if handle.is_cancel_requested:
                raise RequestError(PlannerErrorCode.PREEMPTED, 'cancelled')
        except StageError as error:
            result.failed_stage = error.stage
            return self.failed(handle, result, error)
        except Exception as error:
            return self.failed(handle, result, error)
        fill_answer(result, task)
        self._show(task_path(task))
        handle.succeed()
        return result
