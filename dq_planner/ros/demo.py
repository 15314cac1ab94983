# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A client that shows a running dq_planner node at work (``make demo`` runs it).

It reads the node's params file to know the robot, publishes the robot's state on
joint_states (at rest at a home pose), sends one goal on goal_pose and checks the
trajectory that comes back, then calls compute_ik and plan_to_pose (once at higher speed,
as a user raises the default 10 % scaling, once around a box added to the planning scene),
and prints a summary of each answer. It exits 1 if any answer is missing or wrong.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from dq_planner import quaternion as quat
from dq_planner.differential import pose_error
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.params_file import chain_from_params_file, geometry_from_params_file
from dq_planner.robot import RobotChain
from dq_planner.ros import conversions as conv
from dq_planner.ros import scene_messages
from dq_planner.scene import PlanningScene, Primitive, SceneObject
from dq_planner.scene import Pose as ScenePose
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import ApplyPlanningScene, ComputeIK, PlanToPose
from geometry_msgs.msg import PoseStamped
import numpy as np
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory


WAIT = 30.0  # [s] for the node's services and each answer
BOX = (0.04, 0.04, 0.04)  # [m] the box of step 5
DEMO_IK_TIMEOUT = 0.05  # [s] the budget of step 2


def _home(chain: RobotChain) -> np.ndarray:
    """A home pose away from singularities: the middle of the limits, elbows bent."""
    q = chain.center.copy()
    if np.allclose(q, 0.0):  # symmetric +-2 pi limits (UR): the middle is the stretched arm
        q[1:4] = [-1.2, 1.6, -1.9][:min(3, chain.dof - 1)]
    return q


class DemoClient(Node):
    """Publishes the robot's state and talks to the planner."""

    def __init__(self, chain: RobotChain, q_home: np.ndarray) -> None:
        """Open the topics and clients; start publishing the joint state at 50 Hz."""
        super().__init__('dq_planner_demo')
        self.chain, self.q = chain, q_home
        self.trajectories: list[JointTrajectory] = []
        self._state_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._goal_pub = self.create_publisher(PoseStamped, 'goal_pose', 10)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self.trajectories.append, 10)
        self.ik = self.create_client(ComputeIK, 'compute_ik')
        self.plan = self.create_client(PlanToPose, 'plan_to_pose')
        self.scene = self.create_client(ApplyPlanningScene, 'apply_planning_scene')
        self.create_timer(0.02, self._publish_state)

    def _publish_state(self) -> None:
        msg = conv.joint_state(self.chain.joint_names, self.q)
        msg.header.stamp = self.get_clock().now().to_msg()
        self._state_pub.publish(msg)

    def spin_until(self, done, timeout: float = WAIT) -> bool:
        """Spin until ``done()`` or the timeout; return done()."""
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)
        return bool(done())

    def call(self, client, request):
        """Call a service and return its response (None after the timeout)."""
        future = client.call_async(request)
        self.spin_until(future.done)
        return future.result()

    def stamped(self, pose: np.ndarray) -> PoseStamped:
        """Return a base-frame PoseStamped of a 4x4 pose."""
        msg = PoseStamped()
        msg.header.frame_id = self.chain.base_link
        msg.pose = conv.matrix_to_pose(pose)
        return msg


def _goal_near(chain: RobotChain, q: np.ndarray) -> np.ndarray:
    """The tip pose 10 cm forward, 10 cm down and turned 30 deg about the base z axis."""
    pose = chain.forward_kinematics(q)
    turn = DualQuaternion.from_pose(np.zeros(3), quat.from_rotation_vector(np.array([0, 0, 0.52])))
    goal = turn.to_matrix() @ pose
    goal[:3, 3] = pose[:3, 3] + np.array([0.1, 0.0, -0.1])
    return goal


def _summarise_trajectory(chain: RobotChain, msg: JointTrajectory, goal: np.ndarray) -> bool:
    times, positions, velocities, _ = conv.trajectory_arrays(msg)
    end = DualQuaternion.from_matrix(chain.forward_kinematics(positions[-1]))
    position_error, orientation_error = pose_error(end, DualQuaternion.from_matrix(goal))
    within = bool(np.all((positions >= chain.lower) & (positions <= chain.upper)))
    speed = float(np.max(np.abs(velocities) / chain.velocity_limits))
    ok = (within and position_error < 1e-3 and orientation_error < 1e-2
          and np.all(np.diff(times) > 0) and not np.any(velocities[-1]))
    print(f'  {len(times)} points over {times[-1]:.2f} s, joints {", ".join(msg.joint_names)}\n'
          f'  final tip error (forward kinematics) {position_error * 1e3:.3f} mm, '
          f'{orientation_error * 1e3:.3f} mrad; peak speed {speed * 100:.0f} % of the limits; '
          f'within joint limits: {within}; ends at rest: {not np.any(velocities[-1])}')
    return bool(ok)


def run(params_file: Path) -> bool:
    """Run the demonstration against a node already started with ``params_file``."""
    chain, _ = chain_from_params_file(params_file)
    client = DemoClient(chain, _home(chain))
    ok = True
    print(f'robot: {chain.dof} joints, {chain.base_link} -> {chain.tip_link}')
    if not (client.ik.wait_for_service(timeout_sec=WAIT)
            and client.plan.wait_for_service(timeout_sec=WAIT)):
        print('the node did not offer compute_ik and plan_to_pose')
        return False
    client.spin_until(lambda: False, timeout=0.5)  # let the node see a few joint states

    goal = _goal_near(chain, client.q)
    print('1. goal_pose: 10 cm forward, 10 cm down, turned 30 deg -> joint_trajectory')
    client._goal_pub.publish(client.stamped(goal))
    if client.spin_until(lambda: bool(client.trajectories)):
        ok &= _summarise_trajectory(chain, client.trajectories[0], goal)
    else:
        print('  no trajectory arrived')
        ok = False

    rng = np.random.default_rng(7)
    clear = geometry_from_params_file(params_file, chain).scene(PlanningScene())
    q_target = chain.random_configuration(rng)
    while clear.clearance(q_target) < 0.01:  # the node rejects solutions in self-collision
        q_target = chain.random_configuration(rng)
    target = chain.forward_kinematics(q_target)
    print('2. compute_ik: a random reachable target (of a configuration clear of itself), seeded '
          f'at the current state, within {DEMO_IK_TIMEOUT * 1e3:g} ms')
    # The node's default budget (ik.timeout, 5 ms, as MoveIt's) fits a quiet machine; one
    # stall of the process on a busy one would fail this one-shot call.
    request = ComputeIK.Request(target=client.stamped(target), timeout=DEMO_IK_TIMEOUT)
    started = time.perf_counter()
    response = client.call(client.ik, request)
    elapsed = time.perf_counter() - started
    if response is None:
        print('  no answer')
        return False
    reached = DualQuaternion.from_matrix(chain.forward_kinematics(np.array(
        response.solution.position)))
    error = pose_error(reached, DualQuaternion.from_matrix(target))
    print(f'  success {response.success} (code {response.error_code.val}) in '
          f'{elapsed * 1e3:.1f} ms round trip: {response.message}\n'
          f'  solution {np.round(response.solution.position, 3).tolist()}; checked by forward '
          f'kinematics: {error[0] * 1e3:.2e} mm, {error[1] * 1e3:.2e} mrad')
    ok &= response.success and error[0] < 1e-4

    print('3. plan_to_pose (not executed) to the same goal as in 1, at 50 % of the velocity and '
          'acceleration limits\n   (the default is 10 %: timing.velocity_scaling and '
          'timing.acceleration_scaling, or these request fields)')
    fast = PlanToPose.Request(goal=client.stamped(goal), velocity_scaling=0.5,
                              acceleration_scaling=0.5)
    response = client.call(client.plan, fast)
    if response is None or not response.success:
        print(f'  no plan: {None if response is None else response.message}')
        ok = False
    else:
        ok &= _summarise_trajectory(chain, response.trajectory, goal)

    print('4. plan_to_pose (not executed) to an unreachable pose 2 m away: a failed response')
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    response = client.call(client.plan, PlanToPose.Request(goal=client.stamped(far)))
    print(f'  success {response.success}, code {response.error_code.val}: {response.message}')
    ok &= (not response.success) and response.error_code.val == PlannerErrorCode.PLANNING_FAILED

    ok &= _around_a_box(client, params_file)
    client.destroy_node()
    return bool(ok)


def _around_a_box(client: DemoClient, params_file: Path) -> bool:
    """Add a box halfway on a straight 30 cm move of the tip, plan around it, remove it.

    The move is the first of a few directions in which the box leaves the robot at home
    clear (by the robot's own collision geometry, read from the params file).
    """
    chain = client.chain
    start = chain.forward_kinematics(client.q)
    free = geometry_from_params_file(params_file, chain)
    for direction in ((0.0, 0.3, 0.0), (0.0, 0.0, 0.3), (0.0, -0.3, 0.0), (0.3, 0.0, 0.0)):
        centre = start[:3, 3] + 0.5 * np.array(direction)
        scene = PlanningScene((SceneObject('demo_box', ScenePose(tuple(centre)),
                                           (Primitive('box', BOX),)),))
        if free.scene(scene).clearance(client.q) > 0.02:
            break
    goal = start.copy()
    goal[:3, 3] += direction
    print(f'5. apply_planning_scene: a 4 cm box at {np.round(centre, 3).tolist()}, halfway on '
          f'the straight way\n   to the tip moved by {list(direction)} m; plan_to_pose (not '
          f'executed) goes around it')
    added = client.call(client.scene, ApplyPlanningScene.Request(
        collision_objects=scene_messages.messages_of_scene(scene, chain.base_link)))
    if added is None or not added.success:
        print(f'  the box was not added: {None if added is None else added.message}')
        return False
    response = client.call(client.plan, PlanToPose.Request(goal=client.stamped(goal)))
    ok = response is not None and response.success
    if ok:
        ok = _summarise_trajectory(chain, response.trajectory, goal)
        print(f'  the tip left the straight screw by up to {response.screw_deviation * 1e3:.0f} mm'
              f' to go around the box')
    else:
        print(f'  no plan: {None if response is None else response.message}')
    removed = client.call(client.scene, ApplyPlanningScene.Request(replace=True))
    return bool(ok and removed is not None and removed.success)


def main(args: list[str] | None = None) -> int:
    """Parse ``--params-file``, run the demonstration and return 0 when all answers were right."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, required=True,
                        help='the params file the node was started with')
    options, ros_args = parser.parse_known_args(args)
    rclpy.init(args=ros_args)
    try:
        ok = run(options.params_file)
    finally:
        rclpy.try_shutdown()
    print('demo: all answers as expected' if ok else 'demo: SOME ANSWERS WERE WRONG')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
