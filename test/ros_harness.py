# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Real node processes and a real rclpy client for the integration tests (no mocks)."""

from __future__ import annotations

from collections.abc import Callable
import itertools
import os
from pathlib import Path
import signal
import subprocess
import threading
import time
import uuid

from dq_planner.ros import conversions as conv
from dq_planner_interfaces.msg import CollisionObject
from dq_planner_interfaces.srv import (ApplyPlanningScene, ComputeIK, GetPlanningScene,
                                       PlanCartesianPath, PlanPickAndPlace, PlanToPose)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray
import yaml


ROOT = Path(__file__).resolve().parents[1]
NODE_EXE = ROOT / 'install/dq_planner/lib/dq_planner/dq_planner_node'
WAIT = 30.0  # [s] for an answer to arrive
# [s] for a node to come up: 3.5 s on a quiet machine, but a busy CI machine running two
# nodes at once was seen to need more than 30 s; only a node that never comes costs it.
STARTUP_WAIT = 120.0
PROBE_WAIT = 2.0  # [s] before a probe of wait_ready is taken as dropped and sent again
PROBE_FRAME = 'dq_planner_test_probe'  # no robot has this link: requests naming it fail
_count = itertools.count()


def probe_pose() -> PoseStamped:
    """Return a pose in a frame no robot has: every request or goal naming it fails at once."""
    nowhere = PoseStamped()
    nowhere.header.frame_id = PROBE_FRAME
    return nowhere


def _probes() -> dict:
    """Return a request per service that the node refuses at once, changing nothing."""
    nowhere = probe_pose()
    return {'compute_ik': ComputeIK.Request(target=nowhere),
            'plan_to_pose': PlanToPose.Request(goal=nowhere),
            'plan_cartesian_path': PlanCartesianPath.Request(),  # no waypoints
            'plan_pick_and_place': PlanPickAndPlace.Request(),  # no object
            'get_planning_scene': GetPlanningScene.Request(),
            'get_parameters': GetParameters.Request(),
            'describe_parameters': DescribeParameters.Request(),
            'set_parameters': SetParameters.Request()}


def action_client(node, kind, name: str, probe) -> ActionClient:
    """Return an action client of ``name`` whose three services have answered it once.

    As :meth:`Client.wait_ready` does for services: ``probe`` is a goal the server aborts at
    once (sent again until the goal service answers); its result, then a cancel of it, are
    asked again until they are answered.
    """
    action = ActionClient(node, kind, name)
    end = time.monotonic() + STARTUP_WAIT
    assert action.wait_for_server(timeout_sec=STARTUP_WAIT), f'no {name} action server'
    handle = _answered(lambda: action.send_goal_async(probe), end, f'{name} goal')
    _answered(handle.get_result_async, end, f'{name} result')
    _answered(handle.cancel_goal_async, end, f'{name} cancel')
    return action


def _answered(ask: Callable, end: float, what: str):
    """Return the answer to ``ask()``'s future, asking again every PROBE_WAIT until ``end``."""
    while True:
        future = ask()
        if wait_done(future, min(PROBE_WAIT, max(0.0, end - time.monotonic()))):
            return future.result()
        assert time.monotonic() < end, f'{what}: no answer'


def wait_done(future, timeout: float) -> bool:
    """Return whether ``future`` is done within ``timeout`` [s]."""
    end = time.monotonic() + timeout
    while not future.done():
        if time.monotonic() >= end:
            return False
        time.sleep(0.005)
    return True


class NodeProcess:
    """``dq_planner_node --ros-args --params-file FILE [-r __ns:=NS]`` as its own process.

    The params file is passed as it is, exactly as a user passes it; ``overrides`` go into
    a second params file after it (ROS applies files in order, the later one winning).
    Every process started is kept in ``started``: a failed test shows their logs.
    """

    started: list[NodeProcess] = []

    def __init__(self, workdir: Path, params_file: Path | None = None,
                 overrides: dict | None = None, namespace: str = '',
                 arguments: tuple[str, ...] = ()) -> None:
        """Start the node; ``arguments`` are more ROS arguments (e.g. ``-r __node:=x``)."""
        assert NODE_EXE.exists(), f'{NODE_EXE} is missing: run make setup first'
        number = next(_count)
        self.started_at = time.monotonic()
        command = [str(NODE_EXE), '--ros-args']
        if params_file is not None:
            command += ['--params-file', str(params_file)]
        if overrides:
            extra = workdir / f'overrides-{number}.yaml'
            extra.write_text(yaml.safe_dump({'/**': {'ros__parameters': overrides}}))
            command += ['--params-file', str(extra)]
        if namespace:
            command += ['-r', f'__ns:={namespace}']
        command += list(arguments)
        self.log_path = workdir / f'node-{number}.log'
        self._log = self.log_path.open('w')
        # Run from the work directory: a relative urdf_path must resolve through the share dir.
        self.process = subprocess.Popen(command, cwd=workdir, stdout=self._log,
                                        stderr=subprocess.STDOUT, env=os.environ.copy())
        NodeProcess.started.append(self)

    def output(self) -> str:
        """Return everything the node printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def alive(self) -> bool:
        """Return whether the process is still running."""
        return self.process.poll() is None

    def wait_exit(self, timeout: float = WAIT) -> int:
        """Return the exit code once the process ends by itself."""
        return self.process.wait(timeout=timeout)

    def wait_for_log(self, text: str, timeout: float = WAIT) -> bool:
        """Return whether ``text`` appears in the node's output within the timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.output():
                return True
            time.sleep(0.05)
        return False

    def stop(self, sig: int = signal.SIGINT, timeout: float = WAIT) -> int:
        """Send ``sig`` and return the exit code (SIGKILL and fail after the timeout)."""
        if self.alive():
            self.process.send_signal(sig)
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.send_signal(signal.SIGUSR1)  # the node prints its threads' stacks
            time.sleep(1.0)
            self.process.kill()
            self.process.wait()
            raise AssertionError(f'node did not stop on signal {sig}:\n{self.output()}')
        finally:
            self._log.close()


class Client:
    """An rclpy node in the test process, spun by its own thread."""

    def __init__(self, namespace: str = '', node_name: str = 'dq_planner') -> None:
        """Create publishers, subscriptions and service clients under ``namespace``."""
        self.node = rclpy.create_node(f'test_client_{uuid.uuid4().hex[:8]}', namespace=namespace)
        self.trajectories: list[JointTrajectory] = []
        self.paths: list[PathMsg] = []
        node = self.node
        node.create_subscription(JointTrajectory, 'joint_trajectory', self.trajectories.append, 10)
        node.create_subscription(PathMsg, 'planned_path', self.paths.append, 10)
        self.state_pub = node.create_publisher(JointState, 'joint_states', 10)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
        self.object_pub = node.create_publisher(CollisionObject, 'collision_object', 10)
        self.markers: list[MarkerArray] = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(MarkerArray, 'scene_markers', self.markers.append, latched)
        self.services = {
            'compute_ik': node.create_client(ComputeIK, 'compute_ik'),
            'plan_to_pose': node.create_client(PlanToPose, 'plan_to_pose'),
            'plan_cartesian_path': node.create_client(PlanCartesianPath, 'plan_cartesian_path'),
            'plan_pick_and_place': node.create_client(PlanPickAndPlace, 'plan_pick_and_place'),
            'apply_planning_scene': node.create_client(ApplyPlanningScene,
                                                       'apply_planning_scene'),
            'get_planning_scene': node.create_client(GetPlanningScene, 'get_planning_scene'),
            'set_parameters': node.create_client(SetParameters, f'{node_name}/set_parameters'),
            'get_parameters': node.create_client(GetParameters, f'{node_name}/get_parameters'),
            'describe_parameters': node.create_client(DescribeParameters,
                                                      f'{node_name}/describe_parameters'),
        }
        self.joint_names: tuple[str, ...] = ()
        self.q: np.ndarray | None = None
        node.create_timer(0.02, self._publish_state)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _publish_state(self) -> None:
        if self.q is not None:
            self.state_pub.publish(conv.joint_state(self.joint_names, self.q))

    def play_state(self, joint_names: tuple[str, ...], q: np.ndarray | None) -> None:
        """Publish q on joint_states at 50 Hz (None: stop publishing); wait for it to flow.

        Flowing: the node's joint_states reader has matched this publisher (a new client's
        publisher takes discovery's time, seconds on a busy machine, during which the node
        plans from the state it had), then 0.3 s of messages.
        """
        self.joint_names, self.q = tuple(joint_names), None if q is None else np.array(q)
        end = time.monotonic() + STARTUP_WAIT
        while q is not None and not self.state_pub.get_subscription_count():
            assert time.monotonic() < end, 'no node reads joint_states'
            time.sleep(0.01)
        time.sleep(0.3)

    def wait_ready(self, timeout: float = STARTUP_WAIT) -> None:
        """Wait until each service of the node has answered this client once.

        A service found is not yet a path back: a response sent before the node has
        matched this client's response reader is dropped ("failed to send response
        (timeout)" in the node's log, seen under load right after discovery). So each
        service is asked a request it refuses at once, again until an answer comes.
        """
        end = time.monotonic() + timeout
        for name, request in _probes().items():
            service = self.services[name]
            assert service.wait_for_service(timeout_sec=end - time.monotonic()), f'no {name}'
            _answered(lambda: service.call_async(request), end, name)

    def call(self, name: str, request, timeout: float = WAIT):
        """Call a service and return the response; fail on timeout."""
        future = self.services[name].call_async(request)
        assert wait_done(future, timeout), f'{name}: no answer within {timeout} s'
        return future.result()

    def call_async(self, name: str, request):
        """Start a service call and return its future."""
        return self.services[name].call_async(request)

    def set_parameters(self, **values) -> list:
        """Set node parameters (dots written as __) and return the SetParametersResults."""
        request = SetParameters.Request()
        request.parameters = [Parameter(name.replace('__', '.'), value=value).to_parameter_msg()
                              for name, value in values.items()]
        return self.call('set_parameters', request).results

    def set_raw_parameter(self, message: ParameterMsg) -> list:
        """Set one parameter given as a message (to send a wrong type on purpose)."""
        return self.call('set_parameters', SetParameters.Request(parameters=[message])).results

    def get_parameter(self, name: str):
        """Return a node parameter's value."""
        response = self.call('get_parameters', GetParameters.Request(names=[name]))
        message = ParameterMsg(name=name, value=response.values[0])
        return Parameter.from_parameter_msg(message).value

    def wait_trajectory(self, count: int = 1, timeout: float = WAIT) -> JointTrajectory:
        """Return the ``count``-th trajectory received on joint_trajectory."""
        end = time.monotonic() + timeout
        while len(self.trajectories) < count:
            assert time.monotonic() < end, 'no trajectory arrived on joint_trajectory'
            time.sleep(0.01)
        return self.trajectories[count - 1]

    def publish_description(self, urdf: str) -> None:
        """Publish a robot description on the latched robot_description topic."""
        from rclpy.qos import DurabilityPolicy, QoSProfile
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        if not hasattr(self, '_description_pub'):
            self._description_pub = self.node.create_publisher(String, 'robot_description', qos)
        self._description_pub.publish(String(data=urdf))

    def close(self) -> None:
        """Stop publishing and spinning, then destroy the node."""
        self.q = None
        self._executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()


def stamped(pose: np.ndarray, frame: str) -> PoseStamped:
    """Return a PoseStamped of a 4x4 pose in ``frame``."""
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose = conv.matrix_to_pose(pose)
    return msg
