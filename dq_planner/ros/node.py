# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The dq_planner ROS 2 node: goal poses and service requests in, joint trajectories out.

Topics (relative names, so namespaces and remaps move them):
    joint_states (sensor_msgs/JointState, in): the current state, merged by joint name and
        read when a request needs it (:mod:`dq_planner.ros.joint_states`).
    goal_pose (geometry_msgs/PoseStamped, in): plan from the latest state and publish.
    robot_description (std_msgs/String, in, transient local): read only when neither the
        robot_description nor the urdf_path parameter is set.
    joint_trajectory (trajectory_msgs/JointTrajectory, out): for joint_trajectory_controller.
    planned_path (nav_msgs/Path, out): the planned tip poses, for RViz.
    collision_object (dq_planner_interfaces/CollisionObject, in): a scene change, as
        apply_planning_scene takes it, for fire-and-forget clients (refusals are logged).
    scene_markers (visualization_msgs/MarkerArray, out, transient local): the scene, for RViz.
Services: compute_ik, plan_to_pose, plan_cartesian_path, apply_planning_scene,
get_planning_scene; action: move_to_pose (dq_planner_interfaces).

This module is the wiring: parameters, publishers, subscriptions, services, and handlers
that turn messages into calls of the request pipeline (:mod:`dq_planner.ros.pipeline`) and
its answers into responses. The robot and its core processes are
:mod:`dq_planner.ros.robot_runtime`. Every trajectory handed out, published or in a
response, passes :func:`dq_planner.trajectory_contract.check_trajectory`.
"""

from __future__ import annotations

from collections.abc import Callable
import faulthandler
import functools
from pathlib import Path
import signal
import sys
import threading

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from dq_planner.collision import RobotGeometry
from dq_planner.config import TimingConfig
from dq_planner.core_process import CoreProcessError
from dq_planner.errors import ConfigError, DqPlannerError, InvalidInputError
from dq_planner.robot import RobotChain
from dq_planner.ros import conversions as conv
from dq_planner.ros import scene_messages
from dq_planner.ros.joint_states import JointStateCache
from dq_planner.ros.parameters import (declare_groups, declare_robot_parameters,
                                       describe_parameters, GROUPED_TYPES,
                                       read_groups, Settings, unknown_parameters)
from dq_planner.ros.pipeline import (CheckedPlan, failure_of, REQUEST_QUEUE, RequestError,
                                     RequestPipeline)
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.scene import PlanningScene, SceneLimits
from dq_planner.timing import acceleration_limits
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import CollisionObject, PlannerErrorCode
from dq_planner_interfaces.srv import (ApplyPlanningScene, ComputeIK, GetPlanningScene,
                                       PlanCartesianPath, PlanToPose)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray


NODE_NAME = 'dq_planner'
PACKAGE = 'dq_planner'
# Depth of the goal and publisher queues: a flood drops the oldest, never grows memory.
QUEUE_DEPTH = 10
# The middleware's request queue is deeper than the node's (REQUEST_QUEUE), so that the
# node, not DDS, does the dropping (answered BUSY, and logged).
MIDDLEWARE_REQUEST_DEPTH = 100
# Executor threads: one per queued request, and some free to refuse requests and to serve
# parameter changes while both queues are full.
EXECUTOR_THREADS = 2 * REQUEST_QUEUE + 4
# Longest wait of the executor before it looks whether the node is shutting down [s].
SPIN_PERIOD = 0.25


class StartupError(Exception):
    """The node cannot start; the message is the one line logged before exiting 1."""


def _served(name: str) -> Callable:
    """Wrap a service handler: any failure becomes a failed response with a reason."""

    def wrap(handler: Callable) -> Callable:
        @functools.wraps(handler)
        def serve(self: 'PlannerNode', request, response):
            try:
                return handler(self, request, response)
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
        self._runtime: RobotRuntime | None = None
        self._scene = PlanningScene()
        self._pending_goal: PoseStamped | None = None
        self._goal_serial = 0
        self._goal_event = threading.Event()
        self._stopping = threading.Event()
        self._declare_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._joint_states = JointStateCache(self)
        self._pipeline = RequestPipeline(self._joint_states, self.get_logger(),
                                         lambda: self.get_clock().now().to_msg())
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, QUEUE_DEPTH,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self._trajectory_pub = self.create_publisher(JointTrajectory, 'joint_trajectory',
                                                     QUEUE_DEPTH)
        self._path_pub = self.create_publisher(PathMsg, 'planned_path', QUEUE_DEPTH)
        self._markers_pub = self.create_publisher(MarkerArray, 'scene_markers', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(CollisionObject, 'collision_object', self._on_collision_object,
                                 QUEUE_DEPTH, callback_group=MutuallyExclusiveCallbackGroup())
        # A robot named by parameters is loaded (core processes ready) before the services
        # appear, so that a client seeing them is served at once; a robot awaited on the
        # topic is not, and the services answer ROBOT_NOT_READY until it comes.
        self._load_robot()
        services = ((ComputeIK, 'compute_ik', self._on_compute_ik),
                    (PlanToPose, 'plan_to_pose', self._on_plan_to_pose),
                    (PlanCartesianPath, 'plan_cartesian_path', self._on_plan_cartesian_path),
                    (ApplyPlanningScene, 'apply_planning_scene', self._on_apply_planning_scene),
                    (GetPlanningScene, 'get_planning_scene', self._on_get_planning_scene))
        services_group = ReentrantCallbackGroup()  # requests wait in the pipeline's queues
        for kind, name, handler in services:
            self.create_service(kind, name, handler, qos_profile=_request_qos(),
                                callback_group=services_group)
        self._move_server = ActionServer(
            self, MoveToPose, 'move_to_pose', self._on_move_to_pose,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=services_group)
        self._worker = threading.Thread(target=self._goal_worker, name='goal_worker', daemon=True)
        self._worker.start()

    # -- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        try:
            declare_robot_parameters(self)
            declare_groups(self)
        except InvalidParameterTypeException as error:  # a robot parameter (typed by rclpy)
            raise StartupError(f'bad parameter: {error}') from None
        except ConfigError as error:
            raise StartupError(f'bad parameter: {error}') from None
        try:
            self._settings: Settings = read_groups(self)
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
                if parameter.name in GROUPED_TYPES:
                    self.describe_parameter(parameter.name).type = GROUPED_TYPES[parameter.name]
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
            file = _resolve_path('urdf_path', path)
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
        if self._runtime is not None:
            return  # the robot is fixed once loaded
        self._set_robot(msg.data, 'the robot_description topic',
                        self.get_parameter('base_link').value,
                        self.get_parameter('tip_link').value, fatal=False)

    def _set_robot(self, urdf: str, source: str, base: str, tip: str, fatal: bool) -> None:
        try:
            if not urdf.strip():
                raise DqPlannerError('the robot description is empty')
            chain = RobotChain(urdf, base, tip)
            accelerations = self._read_acceleration_limits(chain.dof, self._settings.timing)
            geometry = RobotGeometry(chain, self._settings.collision, self._srdf())
            runtime = RobotRuntime(chain, accelerations, geometry)
        except StartupError as error:
            if fatal:
                raise
            self.get_logger().error(f'{error}; still waiting for a valid description')
            return
        except CoreProcessError as error:
            if fatal:
                raise StartupError(str(error)) from None
            self.get_logger().error(f'{error}; still waiting for a valid description')
            return
        except DqPlannerError as error:
            if fatal:
                raise StartupError(f'cannot load the robot from {source}: {error}') from None
            self.get_logger().error(f'cannot load the robot from {source}: {error}; still '
                                    f'waiting for a valid description')
            return
        with self._lock:
            self._runtime = runtime
        self.get_logger().info(f'robot loaded from {source}: {chain.dof} joints '
                               f'({", ".join(chain.joint_names)}), {base} -> {tip}; '
                               f'{len(geometry.names)} collision bodies, '
                               f'{len(geometry.self_pairs)} self-collision pairs checked')

    def _srdf(self) -> str:
        """Return the SRDF of robot_description_semantic or srdf_path ('' for none)."""
        semantic = self.get_parameter('robot_description_semantic').value
        if semantic.strip():
            return semantic
        path = self.get_parameter('srdf_path').value
        return _resolve_path('srdf_path', path).read_text(encoding='utf-8') if path else ''

    def _robot(self) -> tuple[RobotRuntime, Settings, PlanningScene]:
        """Return the robot runtime, the settings and the planning scene of the moment."""
        with self._lock:
            if self._runtime is None:
                raise RequestError(PlannerErrorCode.ROBOT_NOT_READY,
                                   'no robot model yet: waiting for robot_description')
            return self._runtime, self._settings, self._scene

    # -- goal_pose --------------------------------------------------------------------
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
                runtime, settings, scene = self._robot()
                plan, _ = self._pipeline.plan_to_pose(
                    runtime, settings, scene, 'goal', goal, None, 0.0, 0.0, 0.0,
                    lambda: self._goal_serial != serial or self._stopping.is_set())
                if self._publish(plan):
                    duration = conv.duration_to_seconds(plan.trajectory.points[-1].time_from_start)
                    self.get_logger().info(f'goal_pose: published {len(plan.trajectory.points)}'
                                           f' points over {duration:.2f} s, motion '
                                           f'{plan.motion.name}; {plan.result.message}')
            except RequestError as error:
                log = self.get_logger().info if error.code == PlannerErrorCode.PREEMPTED else \
                    self.get_logger().error
                log(f'goal_pose not executed: {error.message}')
            except Exception as error:  # never let the worker die
                _, message = self._failure('goal_pose', error)
                self.get_logger().error(f'goal_pose not executed: {message}')

    def _publish(self, plan: CheckedPlan) -> bool:
        """Publish a plan for execution (its message passed the contract check when made)."""
        if len(plan.trajectory.points) < 2:
            self.get_logger().info('already at the goal: nothing to execute')
            return False
        self._trajectory_pub.publish(plan.trajectory)
        self._path_pub.publish(plan.path)
        return True

    # -- services ---------------------------------------------------------------------
    @_served('compute_ik')
    def _on_compute_ik(self, request: ComputeIK.Request,
                       response: ComputeIK.Response) -> ComputeIK.Response:
        runtime, settings, scene = self._robot()
        result, note = self._pipeline.solve_ik(runtime, settings, scene, request)
        response.solution = conv.joint_state(runtime.chain.joint_names, result.q)
        response.solution.header.stamp = self.get_clock().now().to_msg()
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

    @_served('plan_to_pose')
    def _on_plan_to_pose(self, request: PlanToPose.Request,
                         response: PlanToPose.Response) -> PlanToPose.Response:
        runtime, settings, scene = self._robot()
        plan, note = self._pipeline.plan_to_pose(
            runtime, settings, scene, 'plan', request.goal, request.start_state, request.timeout,
            request.velocity_scaling, request.acceleration_scaling, lambda: False)
        if request.execute:
            self._publish(plan)
        response.trajectory, response.planned_path = plan.trajectory, plan.path
        response.screw_deviation = plan.result.screw_deviation
        response.motion.val = plan.motion.value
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
        runtime, settings, scene = self._robot()
        result, plan, note = self._pipeline.plan_cartesian_path(runtime, settings, scene,
                                                                request)
        response.fraction = result.fraction
        response.max_position_deviation = result.max_position_deviation
        response.max_orientation_deviation = result.max_orientation_deviation
        response.stop_reason = result.stop_reason.value
        if plan is not None:
            response.trajectory, response.planned_path = plan.trajectory, plan.path
            if request.execute and result.fraction > 0.0:
                self._publish(plan)
        response.success = result.fraction >= 1.0
        response.error_code.val = (PlannerErrorCode.SUCCESS if response.success
                                   else PlannerErrorCode.PARTIAL_PATH)
        response.message = result.message + note
        return response

    # -- move_to_pose ---------------------------------------------------------------------
    def _on_move_to_pose(self, handle) -> MoveToPose.Result:
        """Plan (feedback: PLANNING and the screw's progress), publish, answer the result.

        A cancel while planning stops the plan; the goal then ends cancelled.
        """
        goal, result = handle.request, MoveToPose.Result()
        feedback = MoveToPose.Feedback(phase=MoveToPose.Feedback.PLANNING, progress=0.0)
        handle.publish_feedback(feedback)

        def report(tau: float) -> None:
            handle.publish_feedback(MoveToPose.Feedback(phase=MoveToPose.Feedback.PLANNING,
                                                        progress=tau))

        def cancelled() -> bool:
            return handle.is_cancel_requested or self._stopping.is_set()

        try:
            runtime, settings, scene = self._robot()
            plan, note = self._pipeline.plan_to_pose(
                runtime, settings, scene, 'plan', goal.goal, goal.start_state, goal.timeout,
                goal.velocity_scaling, goal.acceleration_scaling, cancelled, report)
            if handle.is_cancel_requested:
                raise RequestError(PlannerErrorCode.PREEMPTED, 'cancelled')
            self._publish(plan)
        except Exception as error:
            code, message = self._failure('move_to_pose', error)
            result.success, result.error_code.val, result.message = False, code, message
            if handle.is_cancel_requested:
                handle.canceled()
            else:
                self.get_logger().warning(f'move_to_pose failed: {message}')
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
        self.get_logger().info(f'move_to_pose: published {len(plan.trajectory.points)} points, '
                               f'motion {plan.motion.name}')
        return result

    # -- planning scene -----------------------------------------------------------------
    @_served('apply_planning_scene')
    def _on_apply_planning_scene(
            self, request: ApplyPlanningScene.Request,
            response: ApplyPlanningScene.Response) -> ApplyPlanningScene.Response:
        try:
            self._apply_scene(request.collision_objects, request.replace, 'collision_objects')
        finally:
            response.object_ids = list(self._scene.ids)
        response.success = True
        response.error_code.val = PlannerErrorCode.SUCCESS
        response.message = f'the scene holds {len(response.object_ids)} objects'
        return response

    def _on_get_planning_scene(
            self, request: GetPlanningScene.Request,
            response: GetPlanningScene.Response) -> GetPlanningScene.Response:
        with self._lock:
            scene, runtime = self._scene, self._runtime
        if runtime is not None:
            response.collision_objects = scene_messages.messages_of_scene(
                scene, runtime.chain.base_link)
        return response

    def _on_collision_object(self, msg: CollisionObject) -> None:
        try:
            self._apply_scene([msg], False, 'collision_object')
        except Exception as error:
            _, message = self._failure('collision_object', error)
            self.get_logger().warning(f'collision_object refused: {message}')

    def _apply_scene(self, messages: list[CollisionObject], replace: bool, field: str) -> None:
        """Apply scene changes all or nothing, then publish the markers; raises when refused."""
        runtime, settings, _ = self._robot()
        chain = runtime.chain
        changes = scene_messages.changes_of_messages(
            chain, messages, field,
            lambda c, stamped, where: self._pipeline.pose_in_base(c, stamped, f'{where}.header',
                                                                  None, 'joint_states'),
            lambda link, where: self._pipeline.link_pose_now(chain, link, where))
        node = settings.node
        limits = SceneLimits(node.max_collision_objects, node.max_primitives)
        stamp = self.get_clock().now().to_msg()
        with self._lock:
            scene = self._scene.apply(changes, replace, limits, field)
            markers = scene_messages.scene_markers(scene, chain.base_link, stamp)
            self._scene = scene
        self._markers_pub.publish(markers)
        self.get_logger().info(f'planning scene: {len(scene.objects)} objects '
                               f'({", ".join(scene.ids) or "none"})')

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
            runtime, self._runtime = self._runtime, None
        if runtime is not None:
            runtime.close()
        dropped = self._pipeline.dropped
        if dropped:
            self.get_logger().warning(f'requests dropped because a queue was full, by core '
                                      f'process: {dropped}')

    def destroy_node(self) -> None:
        """Destroy the action server and the joint-state helper node too."""
        self._move_server.destroy()
        self._joint_states.destroy()
        super().destroy_node()


def _request_qos() -> QoSProfile:
    return QoSProfile(depth=MIDDLEWARE_REQUEST_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


def _resolve_path(parameter: str, path: str) -> Path:
    candidates = [Path(path)]
    if not Path(path).is_absolute():
        try:
            candidates.append(Path(get_package_share_directory(PACKAGE)) / path)
        except PackageNotFoundError:
            pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise StartupError(f'{parameter}: file not found: {path} (tried '
                       f'{", ".join(str(c) for c in candidates)})')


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
    # SIGINT likewise: a KeyboardInterrupt could fire anywhere, also in the clean-up after a
    # Ctrl-C that came while the node was still starting (the process then died by SIGINT).
    signal.signal(signal.SIGINT, lambda signum, frame: None)
    # SIGUSR1 prints every thread's stack to stderr (for a node that seems stuck).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = PlannerNode()
        executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
        executor.add_node(node)
        # Not executor.spin(): under load a SIGTERM was seen to leave it waiting for ever
        # (the wake-up lost before the context was shut down), so the loop looks at the
        # context again every SPIN_PERIOD.
        while rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    except StartupError as error:
        rclpy.logging.get_logger(NODE_NAME).fatal(str(error))
        code = 1
    except ExternalShutdownException:
        pass
    except (RCLError, ValueError):
        # A signal shut the context down between the executor's own checks (it then fails
        # to build its next wait set), or under the constructor while the node was starting
        # (rclpy's ActionServer reports that as a ValueError, its services as RCLError).
        if rclpy.ok():
            raise
    finally:
        # Stopping takes a moment (the core processes end), and a second signal is usual
        # then: Ctrl-C under ros2 launch reaches the node from the terminal and from launch.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
