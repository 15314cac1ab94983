# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Pick and place as one task: six stages planned in a row, each from the last one's end.

pre_grasp (a free motion to the tool pose ``approach_distance`` back from the grasp),
approach (a straight line to the grasp, the gripper's links allowed to touch the object),
lift (straight up, the object held: attached to the tip link, touching the gripper's links,
allowed to touch its supports), carry (a free motion above the place, the object held),
place (straight down to the place, allowed to touch the supports), retreat (a straight line
back along the tool axis, the object released at the place, the gripper allowed to touch
it). Every stage goes through the request pipeline (the contract checks each trajectory in
its own stage's scene); the node's scene is never changed. Poses are 4x4 in the base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

from dq_planner.errors import DqPlannerError
from dq_planner.ros import conversions as conv
from dq_planner.ros.input_limits import check_name, quote
from dq_planner.ros.parameters import Settings
from dq_planner.ros.pipeline import CheckedPlan, failure_of, RequestError, RequestPipeline
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.scene import PlanningScene, Pose, SceneObject
from dq_planner_interfaces.msg import AllowedContact, PlannerErrorCode
from dq_planner_interfaces.srv import PlanCartesianPath, PlanPickAndPlace
from geometry_msgs.msg import PoseStamped
import numpy as np
from sensor_msgs.msg import JointState


STAGES = ('pre_grasp', 'approach', 'lift', 'carry', 'place', 'retreat')


class StageError(RequestError):
    """A stage that cannot be planned: the stage's name and the reason."""

    def __init__(self, stage: str, error: RequestError) -> None:
        super().__init__(error.code, f'stage {stage!r}: {error.message}')
        self.stage = stage


@dataclass
class _Task:
    """What the stages share: the robot, the settings and the request's fields."""

    pipeline: RequestPipeline
    runtime: RobotRuntime
    settings: Settings
    request: PlanPickAndPlace.Request

    @cached_property
    def first_state(self) -> dict[str, float]:
        """The task's start, read once: the request's start state, else the latest joint state."""
        start = self.request.start_state
        return (conv.joint_positions(start, 'start_state') if start.name
                else self.pipeline.latest_joint_positions())

    def joint_state(self, plan: CheckedPlan | None, gripper: dict[str, float]) -> JointState:
        """Return the start of the next stage: the chain where ``plan`` ends, and the gripper.

        The task's first state before the first stage; a gripper joint ``gripper`` does not
        name stays as that first state has it.
        """
        named = dict(self.first_state)
        if plan is not None:
            named.update(zip(self.runtime.chain.joint_names, plan.trajectory.points[-1].positions))
        named.update(gripper)
        return JointState(name=list(named), position=[float(v) for v in named.values()])

    def free(self, scene: PlanningScene, goal: np.ndarray, start: JointState) -> CheckedPlan:
        """Plan a free motion to the tool pose ``goal``."""
        request = self.request
        plan, _ = self.pipeline.plan_to_pose(
            self.runtime, self.settings, scene, 'plan', _stamped(goal), start,
            request.timeout, request.velocity_scaling, request.acceleration_scaling,
            lambda: False)
        return plan

    def line(self, scene: PlanningScene, goal: np.ndarray, start: JointState,
             allowed: list[AllowedContact]) -> CheckedPlan:
        """Plan a straight line of the tool to ``goal``, followed whole or refused."""
        request = self.request
        result, plan, _ = self.pipeline.plan_cartesian_path(
            self.runtime, self.settings, scene, PlanCartesianPath.Request(
                waypoints=[_stamped(goal)], start_state=start, timeout=request.timeout,
                velocity_scaling=request.velocity_scaling,
                acceleration_scaling=request.acceleration_scaling,
                allowed_contacts=allowed))
        if result.fraction < 1.0 or plan is None:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED,
                               f'the line was followed to {100 * result.fraction:.0f} % only: '
                               f'{result.message}')
        return plan


def plan_pick_and_place(pipeline: RequestPipeline, runtime: RobotRuntime, settings: Settings,
                        scene: PlanningScene, request: PlanPickAndPlace.Request
                        ) -> list[tuple[str, CheckedPlan]]:
    """Return the six stages' checked plans in order; raise StageError for the first that fails.

    Bad fields raise RequestError (INVALID_REQUEST) naming the field.
    """
    chain = runtime.chain
    check_name(request.object_id, 'object_id')
    held = scene.get(request.object_id)
    if held is None or held.attach_link:
        raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                           f'object_id: {quote(request.object_id)} is not a world object of '
                           f'the scene')
    for field in ('approach_distance', 'lift_distance'):
        value = getattr(request, field)
        if not 0.0 < value <= settings.node.max_path_length:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'{field}: {value:.4g} m is not in (0, '
                               f'node.max_path_length = {settings.node.max_path_length} m]')
    grasp = conv.pose_to_matrix(request.grasp, 'grasp')
    place = pipeline.pose_in_base(chain, request.place, 'place', request.start_state,
                                  'start_state')
    gripper = list(request.gripper_links) or [j.child for j in chain.outside_joints]
    for i, link in enumerate(gripper):
        if not chain.has_link(check_name(link, f'gripper_links[{i}]')):
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'gripper_links[{i}]: {quote(link)} is not a link')
    for i, support in enumerate(request.supports):
        if scene.get(check_name(support, f'supports[{i}]')) is None:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'supports[{i}]: {quote(support)} is not an object of the scene')
    name = held.name
    touching = [AllowedContact(first=name, second=link) for link in gripper]
    resting = [AllowedContact(first=name, second=support) for support in request.supports]
    up = np.eye(4)
    up[2, 3] = request.lift_distance
    back = np.eye(4)
    back[2, 3] = -request.approach_distance
    at_grasp = held.pose.matrix() @ grasp
    at_place = place @ grasp
    carried = _replace_object(scene, replace(
        held, pose=Pose.from_matrix(np.linalg.inv(grasp)), attach_link=chain.tip_link,
        touch_links=tuple(gripper)))
    released = _replace_object(scene, replace(held, pose=Pose.from_matrix(place)))
    task = _Task(pipeline, runtime, settings, request)
    opened = conv.joint_positions(request.open_gripper, 'open_gripper')
    closed = conv.joint_positions(request.closed_gripper, 'closed_gripper')
    steps = (('pre_grasp', lambda s: task.free(scene, at_grasp @ back, s), opened),
             ('approach', lambda s: task.line(scene, at_grasp, s, touching), opened),
             ('lift', lambda s: task.line(carried, up @ at_grasp, s, resting), closed),
             ('carry', lambda s: task.free(carried, up @ at_place, s), closed),
             ('place', lambda s: task.line(carried, at_place, s, resting), closed),
             ('retreat', lambda s: task.line(released, at_place @ back, s, touching), opened))
    stages, last = [], None
    for stage, plan_stage, hand in steps:
        try:
            last = plan_stage(task.joint_state(last, hand))
        except (RequestError, DqPlannerError) as error:
            code, message, _ = failure_of(error)
            raise StageError(stage, RequestError(code, message)) from None
        stages.append((stage, last))
    return stages


def _replace_object(scene: PlanningScene, item: SceneObject) -> PlanningScene:
    """Return the scene with the object of ``item``'s id replaced by ``item``."""
    return replace(scene, objects=tuple(item if o.name == item.name else o
                                        for o in scene.objects))


def _stamped(pose: np.ndarray) -> PoseStamped:
    """Return a base-frame PoseStamped (empty frame: the base link) of a 4x4 pose."""
    msg = PoseStamped()
    msg.pose = conv.matrix_to_pose(pose)
    return msg
