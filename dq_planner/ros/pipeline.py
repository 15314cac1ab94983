# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The one request pipeline that every service and the goal topic go through.

Budget and caps, start state, goal frame, queue turn, plan (in a core process), timing,
the trajectory contract's check. Each step refuses with a :class:`RequestError` carrying
the PlannerErrorCode and a reason that names the field; :func:`failure_of` turns any other
failure into a code and a message for the client.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
import functools
import math
import traceback

from builtin_interfaces.msg import Time
from dq_planner.cartesian import CartesianResult
from dq_planner.config import TimingConfig
from dq_planner.core_child import InternalError, Obstacles
from dq_planner.errors import (ConfigError, DqPlannerError, InvalidInputError, JointLimitError,
                               StartStateInCollisionError)
from dq_planner.ik import IkResult
from dq_planner.motion import Motion
from dq_planner.planner import PlanResult, PlanStatus
from dq_planner.robot import RobotChain
from dq_planner.ros import conversions as conv
from dq_planner.ros.input_limits import check_count, check_name, MAX_ALLOWED_CONTACTS, quote
from dq_planner.ros.joint_states import JointStateCache
from dq_planner.ros.parameters import Settings
from dq_planner.ros.request_queue import QueueFullError, RequestQueue
from dq_planner.ros.robot_runtime import CORE_OF_ROLE, RobotRuntime
from dq_planner.scene import PlanningScene
from dq_planner.timing import TimedTrajectory, TimingError
from dq_planner.trajectory_contract import check_trajectory, Limits, UnsafeTrajectoryError
from dq_planner_interfaces.msg import AllowedContact, PlannerErrorCode
from dq_planner_interfaces.srv import ComputeIK, PlanCartesianPath
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory


# Requests a core process may have waiting or in progress (compute_ik; plan_to_pose and
# plan_cartesian_path together); more are answered BUSY at once, and logged.
REQUEST_QUEUE = 8


class RequestError(Exception):
    """A request cannot be served; carries the error code and the reason."""

    def __init__(self, code: int, message: str) -> None:
        self.code, self.message = code, message
        super().__init__(message)


@dataclass
class CheckedPlan:
    """A planned and timed trajectory whose message passed the contract check."""

    result: PlanResult
    trajectory: JointTrajectory
    # What it was checked against.
    limits: Limits
    scene: PlanningScene
    clearance: float  # [m], every pair of the scene along the controller's replay
    frame_id: str  # the planned path's: the chain's base link
    stamp: Time  # the planned path's header stamp
    motion: Motion = Motion.SCREW

    @functools.cached_property
    def path(self) -> PathMsg:
        """The tip poses as a nav_msgs/Path, made on first use.

        A message per pose: a goal_pose plan whose path nobody subscribes to needs none.
        """
        return conv.path_message(self.result.poses, self.frame_id, self.stamp)


class RequestPipeline:
    """Serves requests against a robot runtime with the settings of the moment."""

    def __init__(self, joint_states: JointStateCache, logger, stamp: Callable) -> None:
        """Use ``joint_states`` for start states and frames; ``stamp()`` gives header stamps."""
        self._joint_states, self._log, self._stamp = joint_states, logger, stamp
        self._queues = {'ik': RequestQueue(REQUEST_QUEUE), 'plan': RequestQueue(REQUEST_QUEUE)}

    def latest_joint_positions(self) -> dict[str, float]:
        """Return the latest joint state, name -> position (empty before any)."""
        return self._joint_states.positions()[0]

    @property
    def dropped(self) -> dict[str, int]:
        """Requests answered BUSY so far, by core process (only those that dropped any)."""
        return {name: queue.dropped for name, queue in self._queues.items() if queue.dropped}

    # -- the services -----------------------------------------------------------------
    def plan_to_pose(self, runtime: RobotRuntime, settings: Settings, scene: PlanningScene,
                     role: str, goal: PoseStamped, start: JointState | None, timeout: float,
                     velocity: float, acceleration: float, superseded: Callable[[], bool],
                     on_progress: Callable[[float], None] | None = None,
                     allowed: Sequence[AllowedContact] = ()) -> tuple[CheckedPlan, str]:
        """Return a checked plan to ``goal`` clear of ``scene``, and a note for the response.

        ``on_progress`` gets the screw loop's progress while planning (move_to_pose);
        ``allowed``: the request's allowed contacts.
        """
        chain, core = runtime.chain, runtime.core(role)
        timing = self._timing(settings, velocity, acceleration)
        q0 = self._start_state(chain, settings, start, 'start_state')
        scene = self._allowing(chain, self._posed(chain, scene, start, 'start_state'), allowed)
        target = self.pose_in_base(chain, goal, 'goal', start, 'start_state')
        budget, note = self._budget(settings, timeout, settings.node.planning_timeout)
        with self._turn(role), _start_named('start_state'):
            planned = core.plan_to_pose(q0, target, settings.planner, budget, timing,
                                        runtime.accelerations, superseded,
                                        Obstacles(scene, settings.collision), settings.ik,
                                        on_progress, _limits(chain, runtime, settings, timing),
                                        settings.node.max_trajectory_points)
        result = planned.result
        if superseded():  # at every stage: the core stops before timing, here before the check
            raise RequestError(PlannerErrorCode.PREEMPTED,
                               'superseded by a newer goal' if role == 'goal' else 'cancelled')
        if result.status is PlanStatus.CANCELLED:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED,
                               f'planning timed out after {budget:.3g} s{note}; '
                               f'{result.message}')
        if not result.success:
            code = (PlannerErrorCode.GOAL_IN_COLLISION if planned.goal_contact is not None
                    else PlannerErrorCode.PLANNING_FAILED)
            raise RequestError(code, result.message)
        plan = self._checked_plan(runtime, settings, scene, timing, result, planned.trajectory)
        plan.motion = planned.motion
        return plan, note

    def plan_cartesian_path(self, runtime: RobotRuntime, settings: Settings,
                            scene: PlanningScene, request: PlanCartesianPath.Request
                            ) -> tuple[CartesianResult, CheckedPlan | None, str]:
        """Return the followed part of the path, its checked plan (if any) and a note.

        The path stops before its first collision with ``scene``.
        """
        chain, node = runtime.chain, settings.node
        if not request.waypoints:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, 'waypoints: the list is empty')
        if len(request.waypoints) > node.max_waypoints:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'waypoints: {len(request.waypoints)} waypoints, more than '
                               f'node.max_waypoints = {node.max_waypoints}')
        timing = self._timing(settings, request.velocity_scaling, request.acceleration_scaling)
        q0 = self._start_state(chain, settings, request.start_state, 'start_state')
        scene = self._allowing(chain, self._posed(chain, scene, request.start_state,
                                                  'start_state'), request.allowed_contacts)
        poses = [self.pose_in_base(chain, w, f'waypoints[{i}]', request.start_state,
                                   'start_state') for i, w in enumerate(request.waypoints)]
        length = _path_length(chain.forward_kinematics(q0), poses)
        if length > node.max_path_length:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'waypoints: the path is {length:.3g} m long, more than '
                               f'node.max_path_length = {node.max_path_length} m')
        try:
            planner = replace(settings.planner, **{name: getattr(request, name) for name in
                                                   ('max_linear_step', 'max_angular_step')
                                                   if getattr(request, name) > 0.0})
        except ConfigError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, str(error)) from None
        budget, note = self._budget(settings, request.timeout, node.planning_timeout)
        with self._turn('cartesian'), _start_named('start_state'):
            planned = runtime.core('cartesian').plan_cartesian_path(
                q0, poses, planner, budget, timing, runtime.accelerations,
                Obstacles(scene, settings.collision), node.max_trajectory_points)
        if planned.refused:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED, planned.refused)
        plan = None
        if planned.trajectory is not None:
            plan = self._checked_plan(runtime, settings, scene, timing, planned.result.plan,
                                      planned.trajectory)
        return planned.result, plan, note

    def solve_ik(self, runtime: RobotRuntime, settings: Settings, scene: PlanningScene,
                 request: ComputeIK.Request) -> tuple[IkResult, str]:
        """Return the IK answer and a note for the response (caps applied).

        With ``request.avoid_collisions``, solutions in collision with ``scene`` or the
        robot itself are rejected (``result.contact`` names the pair when all were).
        """
        chain = runtime.chain
        target = self.pose_in_base(chain, request.target, 'target', request.seed, 'seed')
        if request.seed.name:
            seed = self._start_state(chain, settings, request.seed, 'seed')
        else:
            try:
                seed = self._start_state(chain, settings, None, 'seed')
            except RequestError:
                seed = chain.center
        scene = self._posed(chain, scene, request.seed, 'seed')
        timeout, note = self._budget(settings, request.timeout, settings.ik.timeout)
        overrides = {'timeout': timeout,
                     'mode': 'distance' if request.closest_to_seed else 'speed'}
        for name in ('position_tolerance', 'orientation_tolerance'):
            value, cap = getattr(request, name), getattr(settings.node, f'max_{name}')
            if math.isfinite(value) and value > 0.0:
                overrides[name] = min(value, cap)
                if value > cap:
                    note += f' (requested {name} {value:.3g} capped to node.max_{name} {cap:.3g})'
        with self._turn('ik'):
            avoid = Obstacles(scene, settings.collision) if request.avoid_collisions else None
            result = runtime.core('ik').solve_ik(target, seed, replace(settings.ik, **overrides),
                                                 avoid)
        return result, note

    def check(self, runtime: RobotRuntime, plan: CheckedPlan) -> None:
        """Raise UNSAFE_TRAJECTORY unless the message itself meets the trajectory contract.

        Collisions included: every pair keeps the plan's clearance in the scene it was made in.
        """
        msg = plan.trajectory
        chain = runtime.chain
        try:
            if tuple(msg.joint_names) != chain.joint_names:
                raise UnsafeTrajectoryError(f'joint_names {list(msg.joint_names)} are not the '
                                            f'chain joints {list(chain.joint_names)}')
            with runtime.collision_scene(plan.scene) as queries:
                check_trajectory(chain.joint_names, *conv.trajectory_arrays(msg), plan.limits,
                                 queries, plan.clearance)
        except UnsafeTrajectoryError as error:
            self._log.error(str(error))
            raise RequestError(PlannerErrorCode.UNSAFE_TRAJECTORY, str(error)) from None

    # -- the steps --------------------------------------------------------------------
    def _budget(self, settings: Settings, requested: float,
                default: float) -> tuple[float, str]:
        """Return (timeout [s], note for the response) after the default and the cap."""
        cap = settings.node.max_request_timeout
        if not requested > 0.0 or not math.isfinite(requested):
            return min(default, cap), ''
        if requested > cap:
            return cap, f' (requested timeout {requested:.3g} s capped to {cap:.3g} s)'
        return requested, ''

    def _timing(self, settings: Settings, velocity: float, acceleration: float) -> TimingConfig:
        timing = settings.timing
        try:
            return replace(timing, velocity_scaling=velocity or timing.velocity_scaling,
                           acceleration_scaling=acceleration or timing.acceleration_scaling)
        except ConfigError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'{error.field} = {error.value}: {error.reason}') from None

    def _start_state(self, chain: RobotChain, settings: Settings, given: JointState | None,
                     field: str) -> np.ndarray:
        """Return the start configuration: from the request, else the latest joint state."""
        node = settings.node
        try:
            if given is not None and given.name:
                q = conv.chain_positions(conv.joint_positions(given, field), chain.joint_names,
                                         field)
            else:
                positions, _ = self._joint_states.positions()
                if not positions:
                    raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                                       'no joint state received on joint_states yet')
                q = conv.chain_positions(positions, chain.joint_names, 'joint_states')
                age = self._joint_states.age(chain.joint_names)
                if node.max_joint_state_age > 0.0 and age > node.max_joint_state_age:
                    raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                                       f'the latest joint state is {age:.2f} s old (more than '
                                       f'node.max_joint_state_age = {node.max_joint_state_age} s)')
            return chain.check_configuration(q, node.start_state_tolerance, field)
        except (InvalidInputError, JointLimitError) as error:
            raise RequestError(PlannerErrorCode.INVALID_START_STATE, str(error)) from None

    def _posed(self, chain: RobotChain, scene: PlanningScene, given: JointState | None,
               field: str) -> PlanningScene:
        """Return the scene with the joints outside the chain (fingers) where they are.

        From the request's own state when it names any of them, else from the latest joint
        state; a joint named nowhere is at zero (RobotChain.outside_positions). A value
        that is not finite is refused, the field named.
        """
        names = {j.name for j in chain.outside_joints}
        if not names:
            return scene
        try:
            positions = conv.joint_positions(given, field) if given is not None else {}
        except InvalidInputError as error:
            raise RequestError(PlannerErrorCode.INVALID_START_STATE, str(error)) from None
        if not names & positions.keys():
            positions, field = self._joint_states.positions()[0], 'joint_states'
        outside = tuple(sorted((n, v) for n, v in positions.items() if n in names))
        bad = [n for n, v in outside if not math.isfinite(v)]
        if bad:
            raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                               f'{field}: position of {", ".join(bad)} is not finite')
        return replace(scene, joint_positions=outside)

    @staticmethod
    def _allowing(chain: RobotChain, scene: PlanningScene,
                  contacts: Sequence[AllowedContact]) -> PlanningScene:
        """Return the scene with the request's allowed contacts, each name checked.

        A name is a scene object's id or a URDF link; each pair names at least one object.
        """
        pairs = []
        try:
            check_count(contacts, MAX_ALLOWED_CONTACTS, 'allowed_contacts', 'pairs')
            for i, contact in enumerate(contacts):
                where = f'allowed_contacts[{i}]'
                names = (check_name(contact.first, f'{where}.first'),
                         check_name(contact.second, f'{where}.second'))
                for end, name in zip(('first', 'second'), names):
                    if scene.get(name) is None and not chain.has_link(name):
                        raise InvalidInputError(f'{where}.{end}', f'{quote(name)} is neither '
                                                f'an object of the scene nor a link')
                if all(scene.get(name) is None for name in names):
                    raise InvalidInputError(where, 'two links: a pair names at least one '
                                            'object (self-collision pairs belong in the SRDF)')
                pairs.append(tuple(sorted(names)))
        except InvalidInputError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, str(error)) from None
        return replace(scene, allowed_contacts=tuple(sorted(set(pairs))))

    def pose_in_base(self, chain: RobotChain, stamped: PoseStamped, field: str,
                     state: JointState | None, state_field: str) -> np.ndarray:
        """Return a PoseStamped as a 4x4 pose in the base frame.

        A link frame other than the base is converted with ``state`` (the request's own
        start state or seed, named ``state_field``) when it names joints, else with the
        latest joint state; without either the request is refused rather than converted
        at an assumed configuration.
        """
        try:
            frame = check_name(stamped.header.frame_id, f'{field}.header.frame_id').lstrip('/')
            pose = conv.pose_to_matrix(stamped.pose, f'{field}.pose')
        except InvalidInputError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, str(error)) from None
        if frame in ('', chain.base_link):
            return pose
        if not chain.has_link(frame):
            raise RequestError(PlannerErrorCode.FRAME_TRANSFORM_FAILURE,
                               f'{field}.header.frame_id: {quote(frame)} is not a link of the '
                               f'robot (use {chain.base_link!r}, empty, or a URDF link)')
        if state is not None and state.name:
            try:
                positions = conv.joint_positions(state, state_field)
            except InvalidInputError as error:
                raise RequestError(PlannerErrorCode.INVALID_START_STATE, str(error)) from None
        else:
            positions, _ = self._joint_states.positions()
        return _link_pose(chain, frame, positions, f'{field}.header.frame_id',
                          f'send joint_states or a start state, or give the pose in '
                          f'{chain.base_link!r}') @ pose

    def link_pose_now(self, chain: RobotChain, link: str, field: str) -> np.ndarray:
        """Return a link's 4x4 pose in the base frame at the latest joint state.

        Refused with INVALID_START_STATE when a joint it moves with has no state.
        """
        positions, _ = self._joint_states.positions()
        return _link_pose(chain, link, positions, field, 'send joint_states first')

    @contextmanager
    def _turn(self, role: str) -> Iterator[None]:
        """Hold the turn of ``role``'s core process; a full queue drops the request.

        The goal worker is the only caller for goals (a newer goal pre-empts instead).
        """
        queue = self._queues.get(CORE_OF_ROLE[role])
        if queue is None:
            yield
            return
        try:
            with queue.turn():
                yield
        except QueueFullError as error:  # logged with the failed response, as any failure
            raise RequestError(PlannerErrorCode.BUSY,
                               f'busy: {error} (the most is {queue.capacity}); request dropped '
                               f'({queue.dropped} since start), try again later') from None

    def _checked_plan(self, runtime: RobotRuntime, settings: Settings, scene: PlanningScene,
                      timing: TimingConfig, result: PlanResult,
                      trajectory: TimedTrajectory) -> CheckedPlan:
        """Return the plan's messages once its size and its message pass the contract check."""
        chain = runtime.chain
        cap = settings.node.max_trajectory_points
        if len(trajectory.times) > cap:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED,
                               f'the plan has {len(trajectory.times)} points, more than '
                               f'node.max_trajectory_points = {cap}')
        plan = CheckedPlan(result, conv.trajectory_message(chain.joint_names, trajectory),
                           _limits(chain, runtime, settings, timing), scene,
                           settings.collision.trajectory_clearance, chain.base_link,
                           self._stamp())
        self.check(runtime, plan)
        return plan


def _limits(chain: RobotChain, runtime: RobotRuntime, settings: Settings,
            timing: TimingConfig) -> Limits:
    """Return what a trajectory of this request must stay within (the contract's limits)."""
    return Limits(chain.lower, chain.upper, chain.velocity_limits * timing.velocity_scaling,
                  runtime.accelerations * timing.acceleration_scaling,
                  settings.node.max_joint_jump)


def _link_pose(chain: RobotChain, link: str, positions: dict[str, float], field: str,
               advice: str) -> np.ndarray:
    """Return a link's 4x4 pose in the base frame at ``positions``.

    Refused with INVALID_START_STATE, naming ``field`` and the joints, when a joint the link
    moves with has no position.
    """
    missing = [name for name in chain.joints_to_link(link) if name not in positions]
    if missing:
        raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                           f'{field}: {link!r} moves with joints of which no state is known '
                           f'({", ".join(missing)}): {advice}')
    return chain.link_pose(link, positions)


@contextmanager
def _start_named(field: str) -> Iterator[None]:
    """Turn the core's start-in-collision error into the request's, naming ``field``."""
    try:
        yield
    except StartStateInCollisionError as error:
        raise RequestError(PlannerErrorCode.START_STATE_IN_COLLISION,
                           str(StartStateInCollisionError(field, error.pair))) from None


def report_failure(logger, name: str, error: Exception) -> tuple[int, str]:
    """Return (PlannerErrorCode, message) of a failure; log it when it is the node's own.

    The node's own failures are logged as errors, with their details, under ``name``; a
    bad request is left to the caller's own (warning) line.
    """
    code, message, details = failure_of(error)
    if details is not None:
        logger.error(f'{name}: {message}' + (f'\n{details}' if details else ''))
    return code, message


def failure_of(error: Exception) -> tuple[int, str, str | None]:
    """Return (PlannerErrorCode, message for the client, details for the log or None).

    A bad request is the client's to fix (nothing to log beyond the failed response); a
    failure of the node's own (a core process, timing, a bug) is logged as an error, a bug
    with its traceback (from the core process when it happened there).
    """
    if isinstance(error, RequestError):
        return error.code, error.message, None
    if isinstance(error, StartStateInCollisionError):
        return PlannerErrorCode.START_STATE_IN_COLLISION, str(error), None
    if isinstance(error, (InvalidInputError, ConfigError)):
        return PlannerErrorCode.INVALID_REQUEST, str(error), None
    if isinstance(error, UnsafeTrajectoryError):
        return PlannerErrorCode.UNSAFE_TRAJECTORY, str(error), ''
    if isinstance(error, TimingError):
        return PlannerErrorCode.PLANNING_FAILED, f'timing failed: {error}', ''
    if isinstance(error, InternalError):
        return PlannerErrorCode.PLANNING_FAILED, str(error), f'in a core process:\n{error.details}'
    if isinstance(error, DqPlannerError):  # a core process that died, a robot error, ...
        return PlannerErrorCode.PLANNING_FAILED, str(error), ''
    return (PlannerErrorCode.PLANNING_FAILED, f'internal error: {error!r}',
            ''.join(traceback.format_exception(error)))


def _path_length(start: np.ndarray, poses: list[np.ndarray]) -> float:
    points = np.array([start[:3, 3]] + [p[:3, 3] for p in poses])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
