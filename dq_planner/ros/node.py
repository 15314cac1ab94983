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
    planned_path (nav_msgs/Path, out): the planned tip poses of an executed plan, for RViz,
        while anyone subscribes (a pick and place task's whole path when it is planned).
    collision_object (dq_planner_interfaces/CollisionObject, in): a scene change, as
        apply_planning_scene takes it, for fire-and-forget clients (refusals are logged).
    scene_markers (visualization_msgs/MarkerArray, out, transient local): the scene, for RViz.
Services: compute_ik, plan_to_pose, plan_cartesian_path, plan_pick_and_place
(:mod:`dq_planner.ros.planning_services`), apply_planning_scene, get_planning_scene
(:mod:`dq_planner.ros.scene_service`); actions: move_to_pose
(:mod:`dq_planner.ros.move_action`) and pick_and_place
(:mod:`dq_planner.ros.pick_place_action`), all of dq_planner_interfaces.

This module is the wiring: parameters, the robot, publishers, the goal worker
(:mod:`dq_planner.ros.goal_worker`), the parts above, and shutdown. Requests become calls of
the request pipeline (:mod:`dq_planner.ros.pipeline`). The robot and its core processes are
:mod:`dq_planner.ros.robot_runtime`. Every trajectory handed out, published or in a
response, passes :func:`dq_planner.trajectory_contract.check_trajectory`.
"""

from __future__ import annotations

from collections.abc import Callable
import ctypes
import faulthandler
import gc
import os
from pathlib import Path
import signal
import sys
import threading
import time

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from dq_planner.core_server import CoreServer
from dq_planner.errors import ConfigError
from dq_planner.ros import conversions as conv
from dq_planner.ros.goal_worker import GoalWorker
from dq_planner.ros.input_limits import bounded_message
from dq_planner.ros.joint_states import JointStateCache
from dq_planner.ros.move_action import MoveAction
from dq_planner.ros.parameters import (changed_settings, declare_parameters,
                                       describe_parameters, Settings)
from dq_planner.ros.pick_place import OnStage, PickAndPlacePlan, plan_pick_and_place
from dq_planner.ros.pick_place_action import PickPlaceAction
from dq_planner.ros.pipeline import CheckedPlan, REQUEST_QUEUE, RequestError, RequestPipeline
from dq_planner.ros.planning_services import PlanningServices
from dq_planner.ros.prompt_executor import PromptExecutor
from dq_planner.ros.robot_loading import description_of, load_runtime, StartupError
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.ros.scene_service import SceneService
from dq_planner.scene import PlanningScene
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import PlanPickAndPlace
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory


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
# Longest wait, once a signal came, for goals in progress to answer [s]; and the time
# the executor then spins on so that the answers go out [s].
DRAIN_TIMEOUT = 5.0
FLUSH_TIME = 0.2
# Largest serialized goal_pose message taken [bytes]: a PoseStamped with a 256-character
# frame_id is about 350 bytes. Larger ones are dropped before they are converted (logged).
MAX_GOAL_BYTES = 4096
# glibc's mallopt parameters (malloc.h).
M_MMAP_THRESHOLD = -3
M_ARENA_MAX = -8


class PlannerNode(Node):
    """Dual-quaternion planning and IK for one kinematic chain."""

    def __init__(self, core_server: CoreServer | None = None, **kwargs) -> None:
        """Declare parameters, load the robot (or wait for it) and open topics and services.

        ``core_server`` forks the core processes (one is started when none is given).
        """
        super().__init__(NODE_NAME, **kwargs)
        self._core_server = core_server or CoreServer()
        self._lock = threading.Lock()
        self._runtime: RobotRuntime | None = None
        self._stopping = threading.Event()
        self._declare_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._joint_states = JointStateCache(self)
        self._pipeline = RequestPipeline(self._joint_states, self.get_logger(),
                                         lambda: self.get_clock().now().to_msg())
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, QUEUE_DEPTH,
                                 callback_group=MutuallyExclusiveCallbackGroup(), raw=True)
        self._trajectory_pub = self.create_publisher(JointTrajectory, 'joint_trajectory',
                                                     QUEUE_DEPTH)
        self._path_pub = self.create_publisher(PathMsg, 'planned_path', QUEUE_DEPTH)
        self._scene = SceneService(self, self._pipeline, lambda: self._robot()[:2], QUEUE_DEPTH)
        # A robot named by parameters is loaded (core processes ready) before the services
        # appear, so that a client seeing them is served at once; a robot awaited on the
        # topic is not, and the services answer ROBOT_NOT_READY until it comes.
        self._load_robot()
        services_group = ReentrantCallbackGroup()  # requests wait in the pipeline's queues
        PlanningServices(self, self._pipeline, self._robot, self._publish, self._path_pub.publish,
                         _request_qos(), services_group)
        self._scene.open_services(_request_qos(), services_group)
        self._actions = (
            MoveAction(self, self._plan_move, self._publish, self._stopping, services_group),
            PickPlaceAction(self, self._plan_task, self._path_pub.publish, self._stopping,
                            services_group))
        self._goal_worker = GoalWorker(self._plan_goal, self._publish_goal, self.get_logger(),
                                       self._stopping)

    # -- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        try:
            self._settings: Settings = declare_parameters(self)
        except (InvalidParameterTypeException, ConfigError, TypeError) as error:
            raise StartupError(f'bad parameter: {error}') from None

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            settings = changed_settings(self, parameters)
        except (ConfigError, TypeError) as error:
            self.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        with self._lock:
            self._settings = settings
        return SetParametersResult(successful=True)

    # -- robot ------------------------------------------------------------------------
    def _load_robot(self) -> None:
        named = description_of(self)
        if named is not None:
            self._set_robot(*named, fatal=True)
            return
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        self._description_sub = self.create_subscription(
            String, 'robot_description', self._on_robot_description, qos)
        self.get_logger().info(f'no robot_description or urdf_path parameter: waiting for '
                               f'the robot description on '
                               f'{self.resolve_topic_name("robot_description")}')

    def _on_robot_description(self, msg: String) -> None:
        if self._runtime is None:  # the robot is fixed once loaded
            self._set_robot(msg.data, 'the robot_description topic', fatal=False)

    def _set_robot(self, urdf: str, source: str, fatal: bool) -> None:
        try:
            runtime = load_runtime(self, urdf, source, self._settings, self._core_server)
        except StartupError as error:
            if fatal:
                raise
            self.get_logger().error(f'{error}; still waiting for a valid description')
            return
        chain, geometry = runtime.chain, runtime.geometry
        self._joint_states.keep(chain.all_joint_names)
        with self._lock:
            self._runtime = runtime
        # The robot (its meshes, coal's and Pinocchio's models) is most of the heap: the
        # garbage collector traversed it in every full collection, 55 ms each (two in
        # goal_latency's 300 goals), and in 7-8 ms collections of the middle generation.
        # Frozen, collections look at what requests make only; a robot loaded before is
        # garbage now, so it is unfrozen and collected first.
        gc.unfreeze()
        gc.collect()
        gc.freeze()
        self.get_logger().info(f'robot loaded from {source}: {chain.dof} joints '
                               f'({", ".join(chain.joint_names)}), {chain.base_link} -> '
                               f'{chain.tip_link}; {len(geometry.names)} collision bodies, '
                               f'{len(geometry.self_pairs)} self-collision pairs checked; '
                               f'core processes (pid): {runtime.pids}')

    def _robot(self) -> tuple[RobotRuntime, Settings, PlanningScene]:
        """Return the robot runtime, the settings and the planning scene of the moment."""
        with self._lock:
            if self._runtime is None:
                raise RequestError(PlannerErrorCode.ROBOT_NOT_READY,
                                   'no robot model yet: waiting for robot_description')
            runtime, settings = self._runtime, self._settings
        return runtime, settings, self._scene.scene

    # -- goal_pose and move_to_pose ------------------------------------------------------
    def _on_goal(self, data: bytes) -> None:
        goal = bounded_message(data, PoseStamped, MAX_GOAL_BYTES, 'goal_pose', self.get_logger())
        if goal is not None:
            self._goal_worker.submit(goal)

    def _plan_goal(self, goal: PoseStamped, superseded: Callable[[], bool]) -> CheckedPlan:
        runtime, settings, scene = self._robot()
        plan, _ = self._pipeline.plan_to_pose(runtime, settings, scene, 'goal', goal, None,
                                              0.0, 0.0, 0.0, superseded)
        return plan

    def _publish_goal(self, plan: CheckedPlan) -> None:
        if self._publish(plan):
            duration = conv.duration_to_seconds(plan.trajectory.points[-1].time_from_start)
            self.get_logger().info(f'goal_pose: published {len(plan.trajectory.points)} points '
                                   f'over {duration:.2f} s, motion {plan.motion.name}; '
                                   f'{plan.result.message}')

    def _plan_move(self, goal: MoveToPose.Goal, cancelled: Callable[[], bool],
                   report: Callable[[float], None]) -> tuple[CheckedPlan, str]:
        runtime, settings, scene = self._robot()
        return self._pipeline.plan_to_pose(
            runtime, settings, scene, 'plan', goal.goal, goal.start_state, goal.timeout,
            goal.velocity_scaling, goal.acceleration_scaling, cancelled, report,
            goal.allowed_contacts)

    def _plan_task(self, request: PlanPickAndPlace.Request, cancelled: Callable[[], bool],
                   on_stage: OnStage) -> PickAndPlacePlan:
        runtime, settings, scene = self._robot()
        return plan_pick_and_place(self._pipeline, runtime, settings, scene, request,
                                   on_stage, cancelled)

    def _publish(self, plan: CheckedPlan) -> bool:
        """Publish a plan for execution (its message passed the contract check when made)."""
        if len(plan.trajectory.points) < 2:
            self.get_logger().info('already at the goal: nothing to execute')
            return False
        self._trajectory_pub.publish(plan.trajectory)
        if self._path_pub.get_subscription_count():  # a Path is a message per pose
            self._path_pub.publish(plan.path)
        return True

    # -- shutdown ---------------------------------------------------------------------
    def begin_stop(self) -> None:
        """Cancel what is in progress and refuse new work; the executor keeps spinning."""
        self._stopping.set()

    def drain(self, timeout: float) -> bool:
        """Wait until every action goal in progress has answered (see DrainingAction)."""
        end = time.monotonic() + timeout
        return all(action.drain(max(0.0, end - time.monotonic())) for action in self._actions)

    def stop(self) -> None:
        """Stop the goal worker (any plan in progress is cancelled) and the core processes."""
        self._stopping.set()
        self._goal_worker.join(timeout=5.0)
        with self._lock:
            runtime, self._runtime = self._runtime, None
        if runtime is not None:
            runtime.close()
        self._core_server.close()
        dropped = self._pipeline.dropped
        if dropped:
            self.get_logger().warning(f'requests dropped because a queue was full, by core '
                                      f'process: {dropped}')

    def destroy_node(self) -> None:
        """Destroy the action servers and the joint-state helper node too."""
        for action in self._actions:
            action.destroy()
        self._joint_states.destroy()
        super().destroy_node()


def _request_qos() -> QoSProfile:
    return QoSProfile(depth=MIDDLEWARE_REQUEST_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


USAGE = """usage: dq_planner_node [--help | --describe] --ros-args --params-file FILE [ROS args]

Plans joint trajectories for one kinematic chain of a URDF (dual-quaternion ScLERP).
  --help        this text
  --describe    every parameter: its default, unit, range and whether it is read-only
The params file names the robot (urdf_path or robot_description, base_link, tip_link);
config/panda.yaml and config/ur5e.yaml of the package are examples. Other ROS arguments
(-r __ns:=/arm, -p name:=value, --log-level debug) work as for any ROS 2 node.
"""


def main(args: list[str] | None = None, server: CoreServer | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return 0, or 1 when it cannot start.

    ``--describe`` prints the parameters instead (there is no ``ros2 param describe``
    without a running graph and the ros2 CLI). On a signal the node stops taking work,
    cancels what is in progress and answers it (move_to_pose goals get an aborted result),
    then ends with 0. ``server``: the core server, already started by the executable
    (:mod:`dq_planner.ros.start`), or None to start one here; closed at the end.
    """
    argv = sys.argv[1:] if args is None else args
    code = _answer_without_node(argv)
    if code is not None:
        if server is not None:
            server.close()
        return code
    stop = threading.Event()
    # Our own handlers (not rclpy's, which shut the context down under the running
    # callbacks): a signal asks the loop below to stop; a second one is ignored.
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    # SIGUSR1 prints every thread's stack to stderr (for a node that seems stuck).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    _use_bounded_middleware_memory()
    _return_large_buffers()
    server = server or CoreServer()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as error:
        server.close()
        rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {error}')
        return 1
    node = None
    code = 0
    try:
        node = PlannerNode(server)
        executor = PromptExecutor(num_threads=EXECUTOR_THREADS)
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
        node.begin_stop()
        end = time.monotonic() + DRAIN_TIMEOUT
        while not node.drain(0.0) and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + FLUSH_TIME  # the answers go out through the executor
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except StartupError as error:
        rclpy.logging.get_logger(NODE_NAME).fatal(str(error))
        code = 1
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        server.close()
        rclpy.try_shutdown()
    return code


def _answer_without_node(argv: list[str]) -> int | None:
    """Answer --help, --describe and a missing params file (the exit code); None: run."""
    if argv[:1] in (['--help'], ['-h']):
        print(USAGE, end='')
        return 0
    if argv[:1] == ['--describe']:
        print(describe_parameters())
        return 0
    missing = missing_params_files(argv)
    if missing:
        rclpy.logging.get_logger(NODE_NAME).fatal(f'--params-file {missing}: no such file')
        return 1
    return None


def _use_bounded_middleware_memory() -> None:
    """Use the package's Fast DDS profile (sample buffers freed once taken), unless one is set.

    See config/fastdds_node.xml: with rmw_fastrtps's default, floods of large messages
    on joint_states grew the node by about 55 MiB per 50 messages of 1.5 MB.
    """
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' in os.environ:
        return  # the user's own profile
    try:
        profile = Path(get_package_share_directory(PACKAGE)) / 'config' / 'fastdds_node.xml'
    except PackageNotFoundError:
        return
    if profile.is_file():
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
        os.environ.setdefault('RMW_FASTRTPS_USE_QOS_FROM_XML', '1')


def _return_large_buffers() -> None:
    """Have glibc give large freed buffers back and use few malloc arenas.

    A request carrying a 1 MB string or 100 000 joint names is freed once refused, but
    glibc's adaptive mmap threshold then serves the next large buffers from its heaps,
    one arena per executor thread, and keeps them: the node grew by 34 MiB over the fault
    benchmark, 20 MiB with a fixed threshold and two arenas.
    """
    try:
        libc = ctypes.CDLL('libc.so.6')
        libc.mallopt(M_MMAP_THRESHOLD, 128 * 1024)
        libc.mallopt(M_ARENA_MAX, 2)
    except (OSError, AttributeError):  # not glibc
        pass


def missing_params_files(argv: list[str]) -> str | None:
    """Return the first ``--params-file`` argument that names no file, else None."""
    for flag, value in zip(argv, argv[1:]):
        if flag == '--params-file' and not Path(value).is_file():
            return value
    return None


if __name__ == '__main__':
    sys.exit(main())
