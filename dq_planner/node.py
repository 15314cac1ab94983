# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The dq_planner ROS 2 node: goal poses and service requests in, joint trajectories out.

Topics (relative names, so namespaces and remaps move them):
    joint_states (sensor_msgs/JointState, in): the current state; merged by joint name.
        Read when a request needs it (the newest JOINT_STATE_HISTORY messages), not per
        message: robots publish at 100-1000 Hz, and a Python callback per message costs
        the executor about 1 ms each. The reader belongs to a helper node,
        ``<name>_joint_states``, which no executor spins.
    goal_pose (geometry_msgs/PoseStamped, in): plan from the latest state and publish.
    robot_description (std_msgs/String, in, transient local): read only when neither the
        robot_description nor the urdf_path parameter is set.
    joint_trajectory (trajectory_msgs/JointTrajectory, out): for joint_trajectory_controller.
    planned_path (nav_msgs/Path, out): the planned tip poses, for RViz.
Services: compute_ik, plan_to_pose, plan_cartesian_path (dq_planner_interfaces).

The node converts messages and parameters and delegates to the core, which runs in child
processes (:mod:`dq_planner.core_process`): one for goal_pose, one for compute_ik, one for
plan_to_pose and plan_cartesian_path, so that planning neither competes with the
executor for the interpreter nor delays the other services. Every trajectory the node
hands out, published or in a response, passes
:func:`dq_planner.trajectory_contract.check_trajectory`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
import dataclasses
from dataclasses import dataclass, replace
import faulthandler
import functools
import math
from pathlib import Path
import signal
import sys
import threading
import time
import traceback

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from dq_planner import ros_conversions as conv
from dq_planner.config import describe, IkConfig, TimingConfig
from dq_planner.core_process import CoreProcess, CoreProcessError, InternalError
from dq_planner.errors import ConfigError, DqPlannerError, InvalidInputError, JointLimitError
from dq_planner.node_parameters import (declare_groups, descriptor, expected_type, GROUPS,
                                        read_groups, unknown_parameters)
from dq_planner.planner import PlanResult, PlanStatus
from dq_planner.request_queue import QueueFullError, RequestQueue
from dq_planner.robot import RobotChain
from dq_planner.timing import acceleration_limits, TimedTrajectory, TimingError
from dq_planner.trajectory_contract import check_trajectory, Limits, UnsafeTrajectoryError
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import ComputeIK, PlanCartesianPath, PlanToPose
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory


NODE_NAME = 'dq_planner'
PACKAGE = 'dq_planner'
ROBOT_PARAMETERS = ('robot_description', 'urdf_path', 'base_link', 'tip_link')
# Which core process serves each kind of work.
CORE_OF_ROLE = {'goal': 'goal', 'ik': 'ik', 'plan': 'plan', 'cartesian': 'plan'}
# Depth of the goal and publisher queues: a flood drops the oldest, never grows memory.
QUEUE_DEPTH = 10
# Requests a core process may have waiting or in progress (compute_ik; plan_to_pose and
# plan_cartesian_path together); more are answered BUSY at once, and logged.
REQUEST_QUEUE = 8
# The middleware's request queue is deeper, so that the node, not DDS, does the dropping.
MIDDLEWARE_REQUEST_DEPTH = 100
# Executor threads: one per queued request, and some free to refuse requests and to serve
# parameter changes while both queues are full.
EXECUTOR_THREADS = 2 * REQUEST_QUEUE + 4
# joint_states messages kept by the middleware between two reads (newest first to go).
JOINT_STATE_HISTORY = 50
# Seconds between repeats of the same warning about the joint_states stream.
WARN_EVERY = 5.0
# Longest wait of the executor before it looks whether the node is shutting down [s].
SPIN_PERIOD = 0.25


class StartupError(Exception):
    """The node cannot start; the message is the one line logged before exiting 1."""


class RequestError(Exception):
    """A request cannot be served; carries the error code and the reason."""

    def __init__(self, code: int, message: str) -> None:
        self.code, self.message = code, message
        super().__init__(message)


@dataclass
class _JointSample:
    position: float
    received: float  # time.time() of arrival [s], from the middleware's reception stamp


@dataclass
class _Plan:
    """A planned and timed trajectory, already through the contract check."""

    result: PlanResult
    trajectory: JointTrajectory
    path: PathMsg
    limits: Limits  # what it was checked against, and is checked against again to publish


def _descriptor(description: str, kind: int, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, type=kind, read_only=read_only)


def _served(name: str) -> Callable:
    """Wrap a service handler: any failure becomes a failed response with a reason."""

    def wrap(handler: Callable) -> Callable:
        @functools.wraps(handler)
        def serve(self: 'PlannerNode', request, response):
            try:
                return handler(self, request, response)
            except RequestError as error:
                code, message = error.code, error.message
            except Exception as error:  # a bug must not take the node down
                code, message = self._failure(name, error)
            self.get_logger().warning(f'{name} failed: {message}')
            response.success = False
            response.error_code.val = code
            response.message = message
            return response

        return serve

    return wrap


class PlannerNode(Node):
    """Dual-quaternion planning and IK for one kinematic chain."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters, load the robot (or wait for it) and open topics and services."""
        super().__init__(NODE_NAME, **kwargs)
        self._lock = threading.Lock()
        self._joints: dict[str, _JointSample] = {}
        self._chain: RobotChain | None = None
        self._accelerations = np.zeros(0)  # per-joint limits [rad/s^2 or m/s^2], once loaded
        self._local = threading.local()  # each thread's own clone of the chain
        self._cores: dict[str, CoreProcess] = {}
        self._pending_goal: PoseStamped | None = None
        self._goal_serial = 0
        self._goal_event = threading.Event()
        self._stopping = threading.Event()
        self._declare_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._state_node = Node(f'{self.get_name()}_joint_states', namespace=self.get_namespace(),
                                context=self.context, use_global_arguments=False,
                                start_parameter_services=False, enable_rosout=False)
        self._state_reader = self._state_node.create_subscription(
            JointState, self.resolve_topic_name('joint_states'), lambda msg: None,
            QoSProfile(depth=JOINT_STATE_HISTORY, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, QUEUE_DEPTH,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self._trajectory_pub = self.create_publisher(JointTrajectory, 'joint_trajectory',
                                                     QUEUE_DEPTH)
        self._path_pub = self.create_publisher(PathMsg, 'planned_path', QUEUE_DEPTH)
        self._queues = {'ik': RequestQueue(REQUEST_QUEUE), 'plan': RequestQueue(REQUEST_QUEUE)}
        # A robot named by parameters is loaded (core processes ready) before the services
        # appear, so that a client seeing them is served at once; a robot awaited on the
        # topic is not, and the services answer ROBOT_NOT_READY until it comes.
        self._load_robot()
        services = ((ComputeIK, 'compute_ik', self._on_compute_ik),
                    (PlanToPose, 'plan_to_pose', self._on_plan_to_pose),
                    (PlanCartesianPath, 'plan_cartesian_path', self._on_plan_cartesian_path))
        services_group = ReentrantCallbackGroup()  # requests wait in self._queues instead
        for kind, name, handler in services:
            self.create_service(kind, name, handler, qos_profile=_request_qos(),
                                callback_group=services_group)
        self._worker = threading.Thread(target=self._goal_worker, name='goal_worker', daemon=True)
        self._worker.start()

    # -- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        text, double_array = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE_ARRAY
        robot = (('robot_description', 'the URDF XML (as robot_state_publisher takes it)'),
                 ('urdf_path', 'a URDF file; a relative path is tried against the working '
                  'directory, then the dq_planner share directory'),
                 ('base_link', 'the chain base; poses and the trajectory are in its frame'),
                 ('tip_link', 'the chain tip (the end effector or TCP)'))
        try:
            for name, description in robot:
                self.declare_parameter(name, '', _descriptor(description + ' (read-only)', text,
                                                             read_only=True))
            self.declare_parameter('acceleration_limits', Parameter.Type.DOUBLE_ARRAY,
                                   _descriptor('per-joint acceleration limits, base to tip '
                                               '[rad/s^2 or m/s^2]; unset: '
                                               'timing.default_acceleration_limit for every '
                                               'joint (read-only)', double_array, read_only=True))
            declare_groups(self)
            self._grouped = {f'{prefix}.{item.name}': descriptor(item).type
                             for prefix, cls in GROUPS.items()
                             for item in dataclasses.fields(cls)}
        except InvalidParameterTypeException as error:
            name = str(error).split("'")[1]  # "Trying to set parameter 'NAME' to ..."
            hint = expected_type(name)
            raise StartupError(f'{error}' + (f' (expected {hint})' if hint else '')) from None
        except ConfigError as error:
            raise StartupError(f'bad parameter: {error}') from None
        try:
            self._settings = read_groups(self)
        except (ConfigError, TypeError) as error:
            raise StartupError(f'bad parameter: {error}') from None
        # rclpy ignores a params file's entries that name no declared parameter: say so.
        given = list(self._parameter_overrides)  # every override that matched this node
        for line in unknown_parameters(given, list(self._parameters)):
            self.get_logger().warning(f'unknown parameter ignored: {line}')

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            settings = read_groups(self, parameters)
        except (ConfigError, TypeError) as error:
            # rclpy has already taken the refused value's type into the descriptor (dynamic
            # typing, so that this reason and not rclpy's reaches the client): put it back.
            for parameter in parameters:
                if parameter.name in self._grouped:
                    self.describe_parameter(parameter.name).type = self._grouped[parameter.name]
            self.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        with self._lock:
            self._settings = settings
        return SetParametersResult(successful=True)

    def _read_acceleration_limits(self, dof: int, timing: TimingConfig) -> np.ndarray:
        """Return the per-joint acceleration limits, or the documented default (logged)."""
        try:
            given = self.get_parameter('acceleration_limits').value
        except ParameterUninitializedException:
            given = None
        if not given:
            self.get_logger().info(
                f'acceleration_limits not set (URDFs carry none): every joint is timed with '
                f'timing.default_acceleration_limit = {timing.default_acceleration_limit} '
                f'rad/s^2 (or m/s^2)')
            return np.full(dof, timing.default_acceleration_limit)
        try:
            return acceleration_limits(dof, given, timing.default_acceleration_limit)
        except InvalidInputError as error:
            raise StartupError(f'bad parameter: {error}') from None

    # -- robot ------------------------------------------------------------------------
    def _load_robot(self) -> None:
        base = self.get_parameter('base_link').value
        tip = self.get_parameter('tip_link').value
        if not base or not tip:
            raise StartupError(f'parameters base_link and tip_link must both be set for node '
                               f'{self.get_fully_qualified_name()} (no params file entry for it '
                               f'set them: use "/**:" or "/**/{self.get_name()}:" to match it in '
                               f'any namespace)')
        description = self.get_parameter('robot_description').value
        path = self.get_parameter('urdf_path').value
        if description.strip():
            self._set_robot(description, 'the robot_description parameter', base, tip, fatal=True)
        elif path:
            file = _resolve_urdf_path(path)
            self._set_robot(file.read_text(encoding='utf-8'), str(file), base, tip, fatal=True)
        else:
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
            self._description_sub = self.create_subscription(
                String, 'robot_description', self._on_robot_description, qos)
            topic = self.resolve_topic_name('robot_description')
            self.get_logger().info(f'no robot_description or urdf_path parameter: waiting for '
                                   f'the robot description on {topic}')

    def _on_robot_description(self, msg: String) -> None:
        if self._chain is not None:
            return  # the robot is fixed once loaded
        self._set_robot(msg.data, 'the robot_description topic',
                        self.get_parameter('base_link').value,
                        self.get_parameter('tip_link').value, fatal=False)

    def _set_robot(self, urdf: str, source: str, base: str, tip: str, fatal: bool) -> None:
        try:
            if not urdf.strip():
                raise DqPlannerError('the robot description is empty')
            chain = RobotChain(urdf, base, tip)
            accelerations = self._read_acceleration_limits(chain.dof, self._settings['timing'])
        except StartupError as error:
            if fatal:
                raise
            self.get_logger().error(f'{error}; still waiting for a valid description')
            return
        except DqPlannerError as error:
            if fatal:
                raise StartupError(f'cannot load the robot from {source}: {error}') from None
            self.get_logger().error(f'cannot load the robot from {source}: {error}; still '
                                    f'waiting for a valid description')
            return
        cores = {name: CoreProcess(chain, name, plans=name != 'ik')
                 for name in set(CORE_OF_ROLE.values())}
        try:
            for core in cores.values():
                core.wait_ready()
        except CoreProcessError as error:
            for core in cores.values():
                core.close()
            if fatal:
                raise StartupError(str(error)) from None
            self.get_logger().error(f'{error}; still waiting for a valid description')
            return
        with self._lock:
            self._accelerations = accelerations
            self._cores = cores
            self._chain = chain
        self.get_logger().info(f'robot loaded from {source}: {chain.dof} joints '
                               f'({", ".join(chain.joint_names)}), {base} -> {tip}')

    def _robot(self, role: str) -> tuple[RobotChain, CoreProcess, dict]:
        """Return this thread's chain, ``role``'s core process and the current settings."""
        with self._lock:
            if self._chain is None:
                raise RequestError(PlannerErrorCode.ROBOT_NOT_READY,
                                   'no robot model yet: waiting for robot_description')
            chain, core, settings = self._chain, self._cores[CORE_OF_ROLE[role]], self._settings
        # Pinocchio's Data is scratch written by every kinematics call: one per thread.
        local = getattr(self._local, 'chain', None)
        if local is None:
            local = self._local.chain = chain.clone()
        return local, core, settings

    # -- inputs -----------------------------------------------------------------------
    def _read_joint_states(self) -> None:
        """Merge the joint_states messages that arrived since the last read, oldest first."""
        with self._lock:
            while True:
                with self._state_reader.handle:
                    taken = self._state_reader.handle.take_message(JointState, False)
                if taken is None:
                    return
                msg, info = taken
                try:
                    positions = conv.joint_positions(msg)
                except InvalidInputError as error:
                    self.get_logger().warning(f'joint_states message ignored: {error}',
                                              throttle_duration_sec=WARN_EVERY)
                    continue
                received = info['received_timestamp'] * 1e-9
                for name, value in positions.items():
                    self._joints[name] = _JointSample(value, received)

    def _latest_positions(self) -> tuple[dict[str, float], float]:
        """Return (name -> position, age [s] of the oldest sample) of the merged state."""
        self._read_joint_states()
        with self._lock:
            samples = dict(self._joints)
        if not samples:
            return {}, float('inf')
        return ({n: s.position for n, s in samples.items()},
                time.time() - min(s.received for s in samples.values()))

    def _start_state(self, chain: RobotChain, settings: dict, given: JointState | None,
                     field: str) -> np.ndarray:
        """Return the start configuration: from the request, else the latest joint state."""
        node = settings['node']
        try:
            if given is not None and given.name:
                q = conv.chain_positions(conv.joint_positions(given, field), chain.joint_names,
                                         field)
            else:
                positions, _ = self._latest_positions()
                if not positions:
                    raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                                       'no joint state received on joint_states yet')
                q = conv.chain_positions(positions, chain.joint_names, 'joint_states')
                age = self._chain_state_age(chain)
                if node.max_joint_state_age > 0.0 and age > node.max_joint_state_age:
                    raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                                       f'the latest joint state is {age:.2f} s old (more than '
                                       f'node.max_joint_state_age = {node.max_joint_state_age} s)')
            return chain.check_configuration(q, node.start_state_tolerance, field)
        except (InvalidInputError, JointLimitError) as error:
            raise RequestError(PlannerErrorCode.INVALID_START_STATE, str(error)) from None

    def _chain_state_age(self, chain: RobotChain) -> float:
        with self._lock:
            return time.time() - min(self._joints[n].received for n in chain.joint_names)

    def _pose_in_base(self, chain: RobotChain, stamped: PoseStamped, field: str,
                      state: JointState | None = None) -> np.ndarray:
        """Return a PoseStamped as a 4x4 pose in the base frame.

        A link frame other than the base is converted with ``state`` (the request's own
        start state) when it names joints, else with the latest joint state; without
        either the request is refused rather than converted at an assumed configuration.
        """
        try:
            pose = conv.pose_to_matrix(stamped.pose, f'{field}.pose')
        except InvalidInputError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, str(error)) from None
        frame = stamped.header.frame_id.lstrip('/')
        if frame in ('', chain.base_link):
            return pose
        if not chain.has_link(frame):
            raise RequestError(PlannerErrorCode.FRAME_TRANSFORM_FAILURE,
                               f'{field}.header.frame_id: {frame!r} is not a link of the robot '
                               f'(use {chain.base_link!r}, empty, or a URDF link)')
        if state is not None and state.name:
            try:
                positions = conv.joint_positions(state, 'start_state')
            except InvalidInputError as error:
                raise RequestError(PlannerErrorCode.INVALID_START_STATE, str(error)) from None
        else:
            positions, _ = self._latest_positions()
        missing = [name for name in chain.joints_to_link(frame) if name not in positions]
        if missing:
            raise RequestError(PlannerErrorCode.INVALID_START_STATE,
                               f'{field}.header.frame_id: {frame!r} moves with joints of which '
                               f'no state is known ({", ".join(missing)}): send joint_states '
                               f'or a start state, or give the pose in {chain.base_link!r}')
        return chain.link_pose(frame, positions) @ pose

    # -- planning ---------------------------------------------------------------------
    @contextmanager
    def _turn(self, role: str) -> Iterator[None]:
        """Hold the turn of ``role``'s core process; a full queue drops the request (logged).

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

    def _budget(self, settings: dict, requested: float, default: float) -> tuple[float, str]:
        """Return (timeout [s], note for the response) after the default and the cap."""
        cap = settings['node'].max_request_timeout
        if not requested > 0.0 or not np.isfinite(requested):
            return min(default, cap), ''
        if requested > cap:
            return cap, f' (requested timeout {requested:.3g} s capped to {cap:.3g} s)'
        return requested, ''

    def _timing(self, settings: dict, velocity: float, acceleration: float) -> TimingConfig:
        timing = settings['timing']
        try:
            return replace(timing, velocity_scaling=velocity or timing.velocity_scaling,
                           acceleration_scaling=acceleration or timing.acceleration_scaling)
        except ConfigError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'{error.field} = {error.value}: {error.reason}') from None

    def _limits(self, chain: RobotChain, settings: dict, timing: TimingConfig) -> Limits:
        """Return what a trajectory timed with ``timing`` must stay within."""
        return Limits(chain.lower, chain.upper, chain.velocity_limits * timing.velocity_scaling,
                      self._accelerations * timing.acceleration_scaling,
                      settings['node'].max_joint_jump)

    def _checked_plan(self, chain: RobotChain, settings: dict, timing: TimingConfig,
                      result: PlanResult, trajectory: TimedTrajectory) -> _Plan:
        """Return the plan's messages once its size and its message pass the contract check."""
        cap = settings['node'].max_trajectory_points
        if len(trajectory.times) > cap:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED,
                               f'the plan has {len(trajectory.times)} points, more than '
                               f'node.max_trajectory_points = {cap}')
        plan = _Plan(result, conv.trajectory_message(chain.joint_names, trajectory),
                     conv.path_message(result.poses, chain.base_link,
                                       self.get_clock().now().to_msg()),
                     self._limits(chain, settings, timing))
        self._check(chain, plan)
        return plan

    def _check(self, chain: RobotChain, plan: _Plan) -> None:
        """Raise UNSAFE_TRAJECTORY unless the message itself meets the trajectory contract."""
        msg = plan.trajectory
        try:
            if tuple(msg.joint_names) != chain.joint_names:
                raise UnsafeTrajectoryError(f'joint_names {list(msg.joint_names)} are not the '
                                            f'chain joints {list(chain.joint_names)}')
            check_trajectory(chain.joint_names, *conv.trajectory_arrays(msg), plan.limits)
        except UnsafeTrajectoryError as error:
            self.get_logger().error(str(error))
            raise RequestError(PlannerErrorCode.UNSAFE_TRAJECTORY, str(error)) from None

    def _publish(self, chain: RobotChain, plan: _Plan) -> bool:
        """Publish a plan for execution; the contract check runs again right before."""
        if len(plan.trajectory.points) < 2:
            self.get_logger().info('already at the goal: nothing to execute')
            return False
        self._check(chain, plan)
        self._trajectory_pub.publish(plan.trajectory)
        self._path_pub.publish(plan.path)
        return True

    def _plan_to(self, role: str, goal: PoseStamped, start: JointState | None,
                 timeout: float, velocity: float, acceleration: float,
                 superseded: Callable[[], bool]) -> tuple[_Plan, RobotChain, dict, str]:
        chain, core, settings = self._robot(role)
        timing = self._timing(settings, velocity, acceleration)
        q0 = self._start_state(chain, settings, start, 'start_state')
        target = self._pose_in_base(chain, goal, 'goal', start)
        budget, note = self._budget(settings, timeout, settings['node'].planning_timeout)
        with self._turn(role):
            planned = core.plan_to_pose(q0, target, settings['planner'], budget, timing,
                                        self._accelerations, superseded)
        result = planned.result
        if result.status is PlanStatus.CANCELLED:
            if superseded():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'superseded by a newer goal')
            raise RequestError(PlannerErrorCode.PLANNING_FAILED,
                               f'planning timed out after {budget:.3g} s{note}; '
                               f'{result.message}')
        if not result.success:
            raise RequestError(PlannerErrorCode.PLANNING_FAILED, result.message)
        return (self._checked_plan(chain, settings, timing, result, planned.trajectory), chain,
                settings, note)

    def _on_goal(self, msg: PoseStamped) -> None:
        with self._lock:
            self._pending_goal = msg
            self._goal_serial += 1
        self._goal_event.set()

    def _goal_worker(self) -> None:
        """Plan goals one at a time; a newer goal pre-empts the one being planned."""
        while not self._stopping.is_set():
            if not self._goal_event.wait(timeout=0.1):
                continue
            self._goal_event.clear()
            with self._lock:
                goal, serial, self._pending_goal = self._pending_goal, self._goal_serial, None
            if goal is None:
                continue
            try:
                plan, chain, settings, _ = self._plan_to(
                    'goal', goal, None, 0.0, 0.0, 0.0,
                    lambda: self._goal_serial != serial or self._stopping.is_set())
                if self._publish(chain, plan):
                    duration = conv.duration_to_seconds(plan.trajectory.points[-1].time_from_start)
                    self.get_logger().info(f'goal_pose: published {len(plan.trajectory.points)}'
                                           f' points over {duration:.2f} s; '
                                           f'{plan.result.message}')
            except RequestError as error:
                log = self.get_logger().info if error.code == PlannerErrorCode.PREEMPTED else \
                    self.get_logger().error
                log(f'goal_pose not executed: {error.message}')
            except Exception as error:  # never let the worker die
                _, message = self._failure('goal_pose', error)
                self.get_logger().error(f'goal_pose not executed: {message}')

    # -- services ---------------------------------------------------------------------
    @_served('compute_ik')
    def _on_compute_ik(self, request: ComputeIK.Request,
                       response: ComputeIK.Response) -> ComputeIK.Response:
        chain, core, settings = self._robot('ik')
        target = self._pose_in_base(chain, request.target, 'target', request.seed)
        if request.seed.name:
            seed = self._start_state(chain, settings, request.seed, 'seed')
        else:
            try:
                seed = self._start_state(chain, settings, None, 'seed')
            except RequestError:
                seed = chain.center
        ik: IkConfig = settings['ik']
        timeout, note = self._budget(settings, request.timeout, ik.timeout)
        mode = 'distance' if request.closest_to_seed else 'speed'
        overrides = {'timeout': timeout, 'mode': mode}
        for name in ('position_tolerance', 'orientation_tolerance'):
            value, cap = getattr(request, name), getattr(settings['node'], f'max_{name}')
            if math.isfinite(value) and value > 0.0:
                overrides[name] = min(value, cap)
                if value > cap:
                    note += f' (requested {name} {value:.3g} capped to node.max_{name} {cap:.3g})'
        with self._turn('ik'):
            result = core.solve_ik(target, seed, replace(ik, **overrides))
        response.solution = conv.joint_state(chain.joint_names, result.q)
        response.solution.header.stamp = self.get_clock().now().to_msg()
        response.position_error = result.position_error
        response.orientation_error = result.orientation_error
        response.iterations = int(result.iterations)
        response.success = result.success
        response.error_code.val = (PlannerErrorCode.SUCCESS if result.success
                                   else PlannerErrorCode.NO_IK_SOLUTION)
        response.message = result.message + note
        return response

    @_served('plan_to_pose')
    def _on_plan_to_pose(self, request: PlanToPose.Request,
                         response: PlanToPose.Response) -> PlanToPose.Response:
        plan, chain, settings, note = self._plan_to(
            'plan', request.goal, request.start_state, request.timeout,
            request.velocity_scaling, request.acceleration_scaling, lambda: False)
        if request.execute:
            self._publish(chain, plan)
        response.trajectory, response.planned_path = plan.trajectory, plan.path
        response.position_error = plan.result.position_error
        response.orientation_error = plan.result.orientation_error
        response.success = True
        response.error_code.val = PlannerErrorCode.SUCCESS
        response.message = plan.result.message + note
        return response

    @_served('plan_cartesian_path')
    def _on_plan_cartesian_path(
            self, request: PlanCartesianPath.Request,
            response: PlanCartesianPath.Response) -> PlanCartesianPath.Response:
        chain, core, settings = self._robot('cartesian')
        node = settings['node']
        if not request.waypoints:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, 'waypoints: the list is empty')
        if len(request.waypoints) > node.max_waypoints:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'waypoints: {len(request.waypoints)} waypoints, more than '
                               f'node.max_waypoints = {node.max_waypoints}')
        timing = self._timing(settings, request.velocity_scaling, request.acceleration_scaling)
        q0 = self._start_state(chain, settings, request.start_state, 'start_state')
        poses = [self._pose_in_base(chain, w, f'waypoints[{i}]', request.start_state)
                 for i, w in enumerate(request.waypoints)]
        length = _path_length(chain.forward_kinematics(q0), poses)
        if length > node.max_path_length:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST,
                               f'waypoints: the path is {length:.3g} m long, more than '
                               f'node.max_path_length = {node.max_path_length} m')
        planner = settings['planner']
        try:
            planner = replace(planner, **{name: getattr(request, name) for name in
                                          ('max_linear_step', 'max_angular_step')
                                          if getattr(request, name) > 0.0})
        except ConfigError as error:
            raise RequestError(PlannerErrorCode.INVALID_REQUEST, str(error)) from None
        budget, note = self._budget(settings, request.timeout, node.planning_timeout)
        with self._turn('cartesian'):
            planned = core.plan_cartesian_path(q0, poses, planner, budget, timing,
                                               self._accelerations)
        result = planned.result
        response.fraction = result.fraction
        response.max_position_deviation = result.max_position_deviation
        response.max_orientation_deviation = result.max_orientation_deviation
        if planned.trajectory is not None:
            plan = self._checked_plan(chain, settings, timing, result.plan, planned.trajectory)
            response.trajectory, response.planned_path = plan.trajectory, plan.path
            if request.execute and result.fraction > 0.0:
                self._publish(chain, plan)
        response.success = result.fraction >= 1.0
        response.error_code.val = (PlannerErrorCode.SUCCESS if response.success
                                   else PlannerErrorCode.PARTIAL_PATH)
        response.message = result.message + note
        return response

    def _failure(self, name: str, error: Exception) -> tuple[int, str]:
        """Return (error code, message) of a failure; log it when it is not the client's."""
        code, message, details = failure_of(error)
        if details is not None:
            self.get_logger().error(f'{name}: {message}' + (f'\n{details}' if details else ''))
        return code, message

    # -- shutdown ---------------------------------------------------------------------
    def stop(self) -> None:
        """Stop the goal worker (any plan in progress is cancelled) and the core processes."""
        self._stopping.set()
        self._goal_event.set()
        self._worker.join(timeout=5.0)
        with self._lock:
            cores, self._cores = self._cores, {}
        for core in cores.values():
            core.close()
        dropped = {name: queue.dropped for name, queue in self._queues.items() if queue.dropped}
        if dropped:
            self.get_logger().warning(f'requests dropped because a queue was full, by core '
                                      f'process: {dropped}')

    def destroy_node(self) -> None:
        """Destroy the joint-state helper node too."""
        self._state_node.destroy_node()
        super().destroy_node()


def failure_of(error: Exception) -> tuple[int, str, str | None]:
    """Return (PlannerErrorCode, message for the client, details for the log or None).

    A bad request is the client's to fix (nothing to log beyond the failed response); a
    failure of the node's own (a core process, timing, a bug) is logged as an error, a bug
    with its traceback (from the core process when it happened there).
    """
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


def _request_qos() -> QoSProfile:
    return QoSProfile(depth=MIDDLEWARE_REQUEST_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


def _path_length(start: np.ndarray, poses: list[np.ndarray]) -> float:
    points = np.array([start[:3, 3]] + [p[:3, 3] for p in poses])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _resolve_urdf_path(path: str) -> Path:
    candidates = [Path(path)]
    if not Path(path).is_absolute():
        try:
            candidates.append(Path(get_package_share_directory(PACKAGE)) / path)
        except PackageNotFoundError:
            pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise StartupError(f'urdf_path: file not found: {path} (tried '
                       f'{", ".join(str(c) for c in candidates)})')


def describe_parameters() -> str:
    """Return every tunable parameter with its default, unit and range, one per line."""
    lines = []
    for prefix, cls in GROUPS.items():
        for item in dataclasses.fields(cls):
            lines.append(f'{prefix}.{item.name} = {item.default!r}\n    {describe(item)}')
    return '\n'.join(lines)


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return 0, or 1 when it cannot start.

    ``--describe`` prints the tunable parameters instead (there is no ``ros2 param
    describe`` without a running graph and the ros2 CLI).
    """
    argv = sys.argv[1:] if args is None else args
    if argv[:1] == ['--describe']:
        print(describe_parameters())
        return 0
    # rclpy's SIGTERM handler shuts the context down, then calls the handler it replaced;
    # a no-op there (instead of the default, terminate) lets the node exit cleanly with 0.
    signal.signal(signal.SIGTERM, lambda signum, frame: None)
    # SIGUSR1 prints every thread's stack to stderr (for a node that seems stuck).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = PlannerNode()
        executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
        executor.add_node(node)
        try:
            # Not executor.spin(): under load a SIGTERM was seen to leave it waiting for
            # ever (the wake-up lost before the context was shut down), so the loop looks
            # at the context again every SPIN_PERIOD.
            while rclpy.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD)
        except RCLError:
            # A signal can shut the context down between the executor's own checks; it then
            # fails to build its next wait set instead of raising ExternalShutdownException.
            if rclpy.ok():
                raise
    except StartupError as error:
        rclpy.logging.get_logger(NODE_NAME).fatal(str(error))
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
