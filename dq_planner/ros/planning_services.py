# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The node's planning services (IK, plans to poses, pick and place, Cartesian paths).

Each handler turns its request into a call of the request pipeline
(:mod:`dq_planner.ros.pipeline`) and the answer into a response; any failure, a bug
included, becomes a failed response with a reason (:func:`served`).
"""

from __future__ import annotations

from collections.abc import Callable
import functools

from dq_planner.ros import conversions as conv
from dq_planner.ros.parameters import Settings
from dq_planner.ros.pick_place import fill_answer, plan_pick_and_place, StageError, task_path
from dq_planner.ros.pipeline import CheckedPlan, report_failure, RequestPipeline
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.scene import PlanningScene
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import (ComputeIK, PlanCartesianPath, PlanPickAndPlace,
                                       PlanToPose)
from nav_msgs.msg import Path as PathMsg
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile


def served(name: str) -> Callable:
    """Wrap a service handler of an object with a ``_logger``: failures become responses."""

    def wrap(handler: Callable) -> Callable:
        @functools.wraps(handler)
        def serve(self, request, response):
            try:
                return handler(self, request, response)
            except Exception as error:  # a bug must not take the node down
                code, message = report_failure(self._logger, name, error)
            self._logger.warning(f'{name} failed: {message}')
            response.success = False
            response.error_code.val = code
            response.message = message
            return response

        return serve

    return wrap


class PlanningServices:
    """The planning services of a node, served through its request pipeline."""

    def __init__(self, node: Node, pipeline: RequestPipeline,
                 robot: Callable[[], tuple[RobotRuntime, Settings, PlanningScene]],
                 publish: Callable[[CheckedPlan], bool], show: Callable[[PathMsg], None],
                 qos: QoSProfile, group: CallbackGroup) -> None:
        """Create the services; ``robot()`` gives the runtime, settings and scene of the moment.

        ``publish`` sends a plan for execution (requests with ``execute`` set); ``show``
        publishes a pick and place task's tip path for RViz (nothing is executed).
        """
        self._node, self._pipeline, self._robot, self._publish = node, pipeline, robot, publish
        self._show = show
        self._logger = node.get_logger()
        for kind, name, handler in (
                (ComputeIK, 'compute_ik', self._on_compute_ik),
                (PlanToPose, 'plan_to_pose', self._on_plan_to_pose),
                (PlanCartesianPath, 'plan_cartesian_path', self._on_plan_cartesian_path),
                (PlanPickAndPlace, 'plan_pick_and_place', self._on_plan_pick_and_place)):
            node.create_service(kind, name, handler, qos_profile=qos, callback_group=group)

    @served('compute_ik')
    def _on_compute_ik(self, request: ComputeIK.Request,
                       response: ComputeIK.Response) -> ComputeIK.Response:
        runtime, settings, scene = self._robot()
        result, note = self._pipeline.solve_ik(runtime, settings, scene, request)
        response.solution = conv.joint_state(runtime.chain.joint_names, result.q)
        response.solution.header.stamp = self._node.get_clock().now().to_msg()
        response.position_error = result.position_error
        response.orientation_error = result.orientation_error
        response.iterations = int(result.iterations)
        response.success = result.success
        response.error_code.val = (
            PlannerErrorCode.SUCCESS if result.success
            else PlannerErrorCode.GOAL_IN_COLLISION if result.contact is not None
            else PlannerErrorCode.NO_IK_SOLUTION)
        response.message = result.message + note
        return response

    @served('plan_to_pose')
    def _on_plan_to_pose(self, request: PlanToPose.Request,
                         response: PlanToPose.Response) -> PlanToPose.Response:
        runtime, settings, scene = self._robot()
        plan, note = self._pipeline.plan_to_pose(
            runtime, settings, scene, 'plan', request.goal, request.start_state, request.timeout,
            request.velocity_scaling, request.acceleration_scaling, lambda: False,
            allowed=request.allowed_contacts)
        if request.execute:
            self._publish(plan)
        response.trajectory = plan.trajectory
        if request.return_planned_path:
            response.planned_path = plan.path
        response.screw_deviation = plan.result.screw_deviation
        response.motion.val = plan.motion.value
        response.position_error = plan.result.position_error
        response.orientation_error = plan.result.orientation_error
        response.success = True
        response.error_code.val = PlannerErrorCode.SUCCESS
        response.message = plan.result.message + note
        return response

    @served('plan_pick_and_place')
    def _on_plan_pick_and_place(
            self, request: PlanPickAndPlace.Request,
            response: PlanPickAndPlace.Response) -> PlanPickAndPlace.Response:
        runtime, settings, scene = self._robot()
        try:
            task = plan_pick_and_place(self._pipeline, runtime, settings, scene, request)
        except StageError as error:
            response.failed_stage = error.stage
            raise
        fill_answer(response, task)
        self._show(task_path(task))
        return response

    @served('plan_cartesian_path')
    def _on_plan_cartesian_path(
            self, request: PlanCartesianPath.Request,
            response: PlanCartesianPath.Response) -> PlanCartesianPath.Response:
        runtime, settings, scene = self._robot()
        result, plan, note = self._pipeline.plan_cartesian_path(runtime, settings, scene,
                                                                request)
        response.fraction = result.fraction
        response.max_position_deviation = result.max_position_deviation
        response.max_orientation_deviation = result.max_orientation_deviation
        response.stop_reason = result.stop_reason.value
        if plan is not None:
            response.trajectory = plan.trajectory
            if request.return_planned_path:
                response.planned_path = plan.path
            if request.execute and result.fraction > 0.0:
                self._publish(plan)
        response.success = result.fraction >= 1.0
        response.error_code.val = (PlannerErrorCode.SUCCESS if response.success
                                   else PlannerErrorCode.PARTIAL_PATH)
        response.message = result.message + note
        return response
