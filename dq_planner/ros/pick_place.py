# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Pick and place as one task: six stages planned in a row, each from the last one's end.

The grasps are tried in order; the first with which every stage plans is the task's.

pre_grasp (a free motion to the tool pose ``approach_distance`` back from the grasp
along the approach direction), approach (a straight line to the grasp, the gripper's links
allowed to touch the object), lift (a straight line along the lift direction, up unless
asked otherwise, the object held: attached to the tip link, touching the gripper's links,
allowed to touch its supports), carry (a free motion to the place, lifted), place (a straight
line back down the lift direction, allowed to touch the supports), retreat (a straight line
back along the approach, the object released at the place, the gripper allowed to touch
it). Every stage goes through the request pipeline (the contract checks each trajectory in
its own stage's scene); the node's scene is never changed. Poses are 4x4 in the base frame.
"""

from __future__ import annotations

from collections.abc import Callable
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
from nav_msgs.msg import Path as PathMsg
import numpy as np
from sensor_msgs.msg import JointState


STAGES = ('pre_grasp', 'approach', 'lift', 'carry', 'place', 'retreat')


# Called as each stage begins to be planned: (grasp index, stage index, stage name).
OnStage = Callable[[int, int, str], None]


class StageError(RequestError):
    """A stage that cannot be planned: the stage's name, the grasp's index and the reason."""

    def __init__(self, stage: str, error: RequestError, grasp: int = 0, note: str = '') -> None:
        super().__init__(error.code, f'stage {stage!r}{note}: {error.message}')
        self.stage, self.grasp, self.reason = stage, grasp, error


@dataclass
class PickAndPlacePlan:
    """A planned task: the grasp used (its index in the request) and the stages in order."""

    grasp: int
    stages: list[tuple[str, CheckedPlan]]


@dataclass
class _Task:
    """What the stages share: the robot, the settings and the request's fields."""

    pipeline: RequestPipeline
    runtime: RobotRuntime
    settings: Settings
    request: PlanPickAndPlace.Request
    cancelled: Callable[[], bool]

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
            self.cancelled)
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
                        scene: PlanningScene, request: PlanPickAndPlace.Request,
                        on_stage: OnStage | None = None,
                        cancelled: Callable[[], bool] = lambda: False) -> PickAndPlacePlan:
    """Return the task planned with the first grasp that plans; raise StageError if none does.

    The error names the stage that failed with the grasp that got furthest (the first
    of those on a tie). Bad fields raise RequestError (INVALID_REQUEST) naming the field;
    ``cancelled()`` is polled while planning (PREEMPTED).
    """
    chain = runtime.chain
    check_name(request.object_id, 'object_id')
    held = scene.get(request.object_id)
    if held is None or held.attach_link:
        raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                           f'object_id: {quote(request.object_id)} is not a world object of '
                           f'the scene')
    if not request.grasps:
        raise RequestError(PlannerErrorCode.INVALID_REQUEST, 'grasps: the list is empty')
    grasps = [conv.pose_to_matrix(g, f'grasps[{i}]') for i, g in enumerate(request.grasps)]
    for field in ('approach_distance', 'lift_distance'):
        value = getattr(request, field)
        if not 0.0 < value <= settings.node.max_path_length:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'{field}: {value:.4g} m is not in (0, '
                               f'node.max_path_length = {settings.node.max_path_length} m]')
    directions = (_direction(request.approach_direction, 'approach_direction'),
                  _direction(request.lift_direction, 'lift_direction'))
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
    task = _Task(pipeline, runtime, settings, request, cancelled)
    hands = (conv.joint_positions(request.open_gripper, 'open_gripper'),
             conv.joint_positions(request.closed_gripper, 'closed_gripper'))
    failures: list[tuple[int, StageError]] = []
    for index, grasp in enumerate(grasps):
        try:
            return PickAndPlacePlan(index, _stages(task, scene, held, grasp, place, gripper,
                                                   hands, directions, index, on_stage))
        except StageError as error:
            if error.code == PlannerErrorCode.PREEMPTED:
                raise
            failures.append((STAGES.index(error.stage), error))
    furthest = max(failures, key=lambda failure: failure[0])[1]  # max keeps the first
    if len(grasps) == 1:
        raise furthest
    raise StageError(furthest.stage, furthest.reason, furthest.grasp,
                     f' (no grasp of {len(grasps)} plans; grasps[{furthest.grasp}] got '
                     f'furthest)')


def _stages(task: _Task, scene: PlanningScene, held: SceneObject, grasp: np.ndarray,
            place: np.ndarray, gripper: list[str], hands: tuple[dict, dict],
            directions: tuple[np.ndarray, np.ndarray], index: int,
            on_stage: OnStage | None) -> list[tuple[str, CheckedPlan]]:
    """Plan the six stages with one grasp; raise StageError for the first that fails.

    ``directions``: the unit approach direction (tool frame) and lift direction (base).
    """
    name, tip = held.name, task.runtime.chain.tip_link
    touching = [AllowedContact(first=name, second=link) for link in gripper]
    resting = [AllowedContact(first=name, second=s) for s in task.request.supports]
    up = np.eye(4)
    up[:3, 3] = task.request.lift_distance * directions[1]
    back = np.eye(4)
    back[:3, 3] = -task.request.approach_distance * directions[0]
    at_grasp = held.pose.matrix() @ grasp
    at_place = place @ grasp
    carried = _replace_object(scene, replace(
        held, pose=Pose.from_matrix(np.linalg.inv(grasp)), attach_link=tip,
        touch_links=tuple(gripper)))
    released = _replace_object(scene, replace(held, pose=Pose.from_matrix(place)))
    opened, closed = hands
    steps = (('pre_grasp', lambda s: task.free(scene, at_grasp @ back, s), opened),
             ('approach', lambda s: task.line(scene, at_grasp, s, touching), opened),
             ('lift', lambda s: task.line(carried, up @ at_grasp, s, resting), closed),
             ('carry', lambda s: task.free(carried, up @ at_place, s), closed),
             ('place', lambda s: task.line(carried, at_place, s, resting), closed),
             ('retreat', lambda s: task.line(released, at_place @ back, s, touching), opened))
    stages, last = [], None
    for k, (stage, plan_stage, hand) in enumerate(steps):
        try:
            if task.cancelled():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'cancelled')
            if on_stage is not None:
                on_stage(index, k, stage)
            last = plan_stage(task.joint_state(last, hand))
        except (RequestError, DqPlannerError) as error:
            code, message, _ = failure_of(error)
            raise StageError(stage, RequestError(code, message), index) from None
        stages.append((stage, last))
    return stages


def _direction(vector, field: str) -> np.ndarray:
    """Return the unit direction of a Vector3 (zero: +z); refuse one that is not finite."""
    v = np.array([vector.x, vector.y, vector.z])
    if not np.all(np.isfinite(v)):
        raise RequestError(PlannerErrorCode.INVALID_REQUEST, f'{field}: not finite')
    norm = float(np.linalg.norm(v))
    return np.array([0.0, 0.0, 1.0]) if norm == 0.0 else v / norm


def fill_answer(answer, task: PickAndPlacePlan) -> None:
    """Fill a PlanPickAndPlace response or a PickAndPlace result with a planned task."""
    answer.grasp_index = task.grasp
    answer.stage_names = [name for name, _ in task.stages]
    answer.stage_trajectories = [plan.trajectory for _, plan in task.stages]
    answer.success = True
    answer.error_code.val = PlannerErrorCode.SUCCESS
    answer.message = f'planned {len(task.stages)} stages with grasps[{task.grasp}]'


def task_path(task: PickAndPlacePlan) -> PathMsg:
    """The task's tip path: its stages' paths joined (for RViz)."""
    path = PathMsg(header=task.stages[0][1].path.header)
    path.poses = [pose for _, plan in task.stages for pose in plan.path.poses]
    return path


def _replace_object(scene: PlanningScene, item: SceneObject) -> PlanningScene:
    """Return the scene with the object of ``item``'s id replaced by ``item``."""
    return replace(scene, objects=tuple(item if o.name == item.name else o
                                        for o in scene.objects))


def _stamped(pose: np.ndarray) -> PoseStamped:
    """Return a base-frame PoseStamped (empty frame: the base link) of a 4x4 pose."""
    msg = PoseStamped()
    msg.pose = conv.matrix_to_pose(pose)
    return msg
