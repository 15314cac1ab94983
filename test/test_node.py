# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The node over real DDS: a real node process, a real rclpy client, answers checked by FK."""

import time

from conftest import URDF_DIR
from controller_replay import replay, violations
from dq_planner.ros import conversions as conv
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import ComputeIK, PlanCartesianPath, PlanToPose
import numpy as np
import pinocchio as pin
import pytest
from ros_harness import ROOT, stamped
from test_cartesian import moveit_relative_cut
from test_robot import yourdfpy_pose
import yaml
import yourdfpy


PANDA_PARAMS = ROOT / 'config/panda.yaml'
UR5E_PARAMS = ROOT / 'config/ur5e.yaml'
PANDA_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
PANDA_HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])


def urdf_limits(path, names):
    """(lower, upper, velocity) of the named joints of the URDF, read by yourdfpy."""
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    joints = [robot.joint_map[name] for name in names]
    return (np.array([j.limit.lower for j in joints]), np.array([j.limit.upper for j in joints]),
            np.array([j.limit.velocity for j in joints]))


def assert_controller_contract(msg, joint_names, urdf_path, accelerations=None,
                               velocity_scaling=0.1, acceleration_scaling=0.1):
    """What joint_trajectory_controller requires of a trajectory, and what it will execute.

    Checked from scratch: the fields, then the controller's interpolation between the
    points (controller_replay, selected by the fields as the controller selects it) against
    the URDF's limits read by yourdfpy and the params file's acceleration limits, each
    times the scaling the trajectory was asked for.
    """
    lower, upper, velocity = urdf_limits(urdf_path, joint_names)
    if accelerations is None:
        accelerations = yaml_parameters(urdf_path)['acceleration_limits']
    assert tuple(msg.joint_names) == joint_names
    assert msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0  # start now
    assert len(msg.points) >= 2
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    for point in msg.points:
        assert len(point.positions) == len(joint_names) == len(point.velocities)
        assert not point.accelerations  # so the controller runs the cubic, checked below
        q, v = np.array(point.positions), np.array(point.velocities)
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert not np.any(msg.points[-1].velocities)
    run = replay(msg)
    assert run.interpolant == 'cubic'
    assert violations(run, lower, upper, velocity * velocity_scaling,
                      np.array(accelerations) * acceleration_scaling) == {}


def yaml_parameters(urdf_path):
    """The ros__parameters of the shipped params file of a shipped URDF."""
    document = yaml.safe_load((ROOT / 'config' / f'{urdf_path.stem}.yaml').read_text())
    return next(iter(document.values()))['ros__parameters']


def panda_client(client_factory, namespace=''):
    """A client of a Panda node that is up, playing the robot at rest at PANDA_HOME."""
    client = client_factory(namespace)
    client.wait_ready()
    client.play_state(PANDA_JOINTS, PANDA_HOME)
    return client


@pytest.fixture
def panda(shipped_panda):
    """A client of the shipped Panda node (conftest), playing the robot at PANDA_HOME."""
    return shipped_panda


def ik_request(target, frame='', **fields):
    """A ComputeIK request with a budget of 0.5 s: these tests check answers, not speed."""
    return ComputeIK.Request(target=stamped(target, frame), timeout=0.5, **fields)


def duration(msg):
    """time_from_start [s] of a trajectory's last point."""
    return conv.duration_to_seconds(msg.points[-1].time_from_start)


def tcp_pose(q):
    return yourdfpy_pose(URDF_DIR / 'panda.urdf', PANDA_JOINTS, q, 'panda_link0', 'panda_hand_tcp')


def moved_goal(dx=0.1, dz=-0.1):
    goal = tcp_pose(PANDA_HOME)
    goal[:3, 3] += [dx, 0.0, dz]
    return goal


def test_goal_pose_is_answered_by_an_executable_trajectory(panda):
    goal = moved_goal()
    before = len(panda.trajectories)
    panda.goal_pub.publish(stamped(goal, 'panda_link0'))
    msg = panda.wait_trajectory(before + 1)
    assert_controller_contract(msg, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    assert np.allclose(msg.points[0].positions, PANDA_HOME, atol=1e-9)
    end = tcp_pose(np.array(msg.points[-1].positions))
    assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-4
    time.sleep(0.2)
    path = panda.paths[-1]
    assert path.header.frame_id == 'panda_link0' and len(path.poses) >= 2
    last = conv.pose_to_matrix(path.poses[-1].pose)
    assert np.linalg.norm(last[:3, 3] - goal[:3, 3]) < 1e-4


def test_goal_in_another_link_frame_is_converted_with_the_joint_state(panda):
    # 5 cm along the TCP's own z axis, given in the TCP frame itself.
    offset = np.eye(4)
    offset[2, 3] = 0.05
    before = len(panda.trajectories)
    panda.goal_pub.publish(stamped(offset, 'panda_hand_tcp'))
    msg = panda.wait_trajectory(before + 1)
    end = tcp_pose(np.array(msg.points[-1].positions))
    assert np.allclose(end, tcp_pose(PANDA_HOME) @ offset, atol=1e-4)


def test_compute_ik_solutions_are_checked_by_forward_kinematics(panda):
    rng = np.random.default_rng(51)
    lower, upper, _ = urdf_limits(URDF_DIR / 'panda.urdf', PANDA_JOINTS)
    for _ in range(5):
        target = tcp_pose(rng.uniform(lower, upper))
        # Random configurations self-collide at times: this test is about FK accuracy.
        response = panda.call('compute_ik', ik_request(target, avoid_collisions=False))
        assert response.success and response.error_code.val == PlannerErrorCode.SUCCESS
        assert tuple(response.solution.name) == PANDA_JOINTS
        q = np.array(response.solution.position)
        assert np.all(q >= lower) and np.all(q <= upper)
        reached = tcp_pose(q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-5
        assert response.position_error <= 1e-5 and response.iterations > 0


def test_plan_to_pose_service_returns_a_plan_and_publishes_only_when_asked(panda):
    goal = moved_goal(0.05, 0.05)
    before = len(panda.trajectories)
    response = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, 'panda_link0')))
    assert response.success, response.message
    assert_controller_contract(response.trajectory, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    assert response.position_error < 1e-4 and not response.planned_path.poses  # not asked
    with_path = panda.call('plan_to_pose', PlanToPose.Request(
        goal=stamped(goal, 'panda_link0'), return_planned_path=True))
    assert with_path.success, with_path.message
    poses = with_path.planned_path.poses
    assert len(poses) >= 2 and with_path.planned_path.header.frame_id == 'panda_link0'
    points = with_path.trajectory.points
    for pose, point in ((poses[0], points[0]), (poses[-1], points[-1])):  # the tip, by FK
        tip = tcp_pose(np.array(point.positions))
        assert np.linalg.norm(conv.pose_to_matrix(pose.pose)[:3, 3] - tip[:3, 3]) < 1e-6
    time.sleep(0.5)
    assert len(panda.trajectories) == before
    slow = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, 'panda_link0'),
                                                         velocity_scaling=0.2, execute=True))
    assert slow.success
    assert_controller_contract(slow.trajectory, PANDA_JOINTS, URDF_DIR / 'panda.urdf',
                               velocity_scaling=0.2)
    published = panda.wait_trajectory(before + 1)
    assert duration(published) == pytest.approx(duration(slow.trajectory))
    fast = panda.call('plan_to_pose', PlanToPose.Request(
        goal=stamped(goal, 'panda_link0'), velocity_scaling=1.0, acceleration_scaling=1.0))
    assert_controller_contract(fast.trajectory, PANDA_JOINTS, URDF_DIR / 'panda.urdf',
                               velocity_scaling=1.0, acceleration_scaling=1.0)
    assert duration(response.trajectory) > 2.0 * duration(fast.trajectory)


def test_cartesian_path_follows_the_waypoints(panda):
    start = tcp_pose(PANDA_HOME)
    waypoints = []
    for offset in ([0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, -0.1]):
        pose = start.copy()
        pose[:3, 3] += offset
        waypoints.append(stamped(pose, 'panda_link0'))
    response = panda.call('plan_cartesian_path', PlanCartesianPath.Request(waypoints=waypoints))
    assert response.success and response.fraction == 1.0, response.message
    assert response.stop_reason == PlanCartesianPath.Response.COMPLETED
    assert response.max_position_deviation <= 5e-4  # the shipped path tolerance
    assert_controller_contract(response.trajectory, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    # As the controller executes it (its cubic, 20 samples per segment), by yourdfpy's FK:
    # the tip stays within the path tolerance of the polyline through the waypoints.
    corners = [start[:3, 3]] + [conv.pose_to_matrix(w.pose)[:3, 3] for w in waypoints]
    executed = replay(response.trajectory, samples_per_segment=20).q
    worst = max(min(_distance_to_segment(tcp_pose(q)[:3, 3], a, b)
                    for a, b in zip(corners[:-1], corners[1:])) for q in executed)
    assert worst <= 5e-4
    end = tcp_pose(np.array(response.trajectory.points[-1].positions))
    assert np.linalg.norm(end[:3, 3] - conv.pose_to_matrix(waypoints[-1].pose)[:3, 3]) < 1e-4
    far = start.copy()
    far[:3, 3] += [0.9, 0, 0]
    assert not response.planned_path.poses  # not asked for
    partial = panda.call('plan_cartesian_path', PlanCartesianPath.Request(
        waypoints=waypoints[:1] + [stamped(far, 'panda_link0')], return_planned_path=True))
    assert not partial.success and partial.error_code.val == PlannerErrorCode.PARTIAL_PATH
    assert 0.5 <= partial.fraction < 1.0 and 'segment 1' in partial.message
    assert partial.stop_reason == PlanCartesianPath.Response.UNREACHABLE
    # Asked for: the achieved part's tip poses, ending where its trajectory ends.
    reached = tcp_pose(np.array(partial.trajectory.points[-1].positions))
    last = conv.pose_to_matrix(partial.planned_path.poses[-1].pose)
    assert np.linalg.norm(last[:3, 3] - reached[:3, 3]) < 1e-6


def _square_request(side=0.1, **fields):
    """A 10 cm square of the TCP from the middle of the Panda's limits, as the core tests."""
    lower, upper, _ = urdf_limits(URDF_DIR / 'panda.urdf', PANDA_JOINTS)
    middle = 0.5 * (lower + upper)
    start = tcp_pose(middle)
    waypoints = []
    for offset in ([side, 0, 0], [side, side, 0], [0, side, 0], [0, 0, 0]):
        pose = start.copy()
        pose[:3, 3] += offset
        waypoints.append(stamped(pose, 'panda_link0'))
    return PlanCartesianPath.Request(waypoints=waypoints, start_state=conv.joint_state(
        PANDA_JOINTS, middle), **fields)


def test_each_cartesian_stop_reason_through_the_node(panda):
    # Issue 21: JOINT_JUMP and CANCELLED were asserted only in-process.
    free = panda.call('plan_cartesian_path', _square_request())
    assert free.stop_reason == PlanCartesianPath.Response.COMPLETED, free.message
    path = np.array([p.positions for p in free.trajectory.points])
    expected = moveit_relative_cut(path, 1.5)  # MoveIt's relative test, written in a test
    assert 1 < expected < len(path)
    assert all(r.successful for r in panda.set_parameters(planner__jump_threshold=1.5))
    try:
        cut = panda.call('plan_cartesian_path', _square_request())
    finally:
        panda.set_parameters(planner__jump_threshold=10.0)
    assert cut.stop_reason == PlanCartesianPath.Response.JOINT_JUMP, cut.message
    assert cut.error_code.val == PlannerErrorCode.PARTIAL_PATH and 0.0 < cut.fraction < 1.0
    kept = np.array([p.positions for p in cut.trajectory.points])
    assert np.allclose(kept, path[:expected], atol=1e-9)
    # A budget too short for the path (steps of 10 um: 40 000 of them): cancelled where it
    # got to, and said so.
    assert all(r.successful for r in panda.set_parameters(planner__max_linear_step=1e-5))
    try:
        late = panda.call('plan_cartesian_path', _square_request(timeout=0.05))
    finally:
        panda.set_parameters(planner__max_linear_step=0.01)
    assert late.stop_reason == PlanCartesianPath.Response.CANCELLED, late.message
    assert late.fraction < 1.0 and not late.success
    # A path tolerance the tip cannot hold between points even at the shortest step (it
    # leaves the straight line by 10-30 nm between two points): PATH_DEVIATION.
    assert all(r.successful for r in panda.set_parameters(planner__path_position_tolerance=2e-8))
    try:
        tight = panda.call('plan_cartesian_path', _square_request())
    finally:
        panda.set_parameters(planner__path_position_tolerance=5e-4)
    assert tight.stop_reason == PlanCartesianPath.Response.PATH_DEVIATION, tight.message
    assert not tight.success and tight.fraction < 1.0 and 'leave the path' in tight.message
    assert tight.max_position_deviation <= 2e-8


def _distance_to_segment(point, a, b):
    t = np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * (b - a))))


def test_services_stay_responsive_while_a_plan_runs(panda):
    # about 56 000 tiny steps (stall detection off): the plan runs for over a second
    assert all(r.successful for r in panda.set_parameters(
        planner__max_linear_step=5e-6, planner__stall_iterations=10**6,
        planner__max_iterations=10**6))
    try:
        goal = moved_goal(0.2, -0.2)
        slow = panda.call_async('plan_to_pose', PlanToPose.Request(
            goal=stamped(goal, 'panda_link0'), timeout=2.0))
        time.sleep(0.2)
        started = time.monotonic()
        target = tcp_pose(PANDA_HOME + 0.1)
        response = panda.call('compute_ik', ik_request(target))
        assert response.success and time.monotonic() - started < 1.0
        assert not slow.done()  # the long plan was still running when IK answered
        while not slow.done():
            time.sleep(0.01)
    finally:
        panda.set_parameters(planner__max_linear_step=0.01, planner__stall_iterations=40,
                             planner__max_iterations=3000)


def test_a_newer_goal_replaces_the_one_being_planned(panda, panda_node):
    # Tiny steps (stall detection off) make the first plan take seconds, so that it is still
    # running when the second goal comes; the budget is raised so that the answer does not
    # depend on the machine's load (this tests pre-emption). The second goal is near.
    assert all(r.successful for r in panda.set_parameters(
        planner__max_linear_step=2e-6, planner__stall_iterations=10**6,
        planner__max_iterations=10**6, node__planning_timeout=5.0))
    try:
        before = len(panda.trajectories)
        first, second = moved_goal(0.15, -0.15), moved_goal(-0.002, 0.001)
        panda.goal_pub.publish(stamped(first, 'panda_link0'))
        time.sleep(0.3)
        panda.goal_pub.publish(stamped(second, 'panda_link0'))
        try:
            msg = panda.wait_trajectory(before + 1)
        except AssertionError:
            raise AssertionError(f'no trajectory; the node said:\n{panda_node.output()}')
        time.sleep(1.0)
        assert len(panda.trajectories) == before + 1  # the first goal was never published
        end = tcp_pose(np.array(msg.points[-1].positions))
        assert np.linalg.norm(end[:3, 3] - second[:3, 3]) < 1e-4
    finally:
        panda.set_parameters(planner__max_linear_step=0.01, planner__stall_iterations=40,
                             planner__max_iterations=3000, node__planning_timeout=1.0)


def test_a_large_rotation_along_the_screw_stays_on_it_between_points(panda):
    # 90 degrees about z and 10 cm along x in one segment, with steps as long as a client
    # may ask (1 rad, 5 cm): the points alone would leave the controller's cubic far off
    # the screw between them, so the midpoint check must shorten the steps. Judged by
    # yourdfpy's FK along the controller's replay against the screw computed with
    # Pinocchio's SE3 exp/log (start * exp(tau * log(start^-1 goal))). Bug tried: the
    # midpoint check disabled (the replay then leaves the screw by 4.2 mm and 17 mrad).
    start = tcp_pose(PANDA_HOME)
    goal = start.copy()
    turn = pin.AngleAxis(np.pi / 2, np.array([0.0, 0.0, 1.0])).matrix()
    goal[:3, :3] = turn @ start[:3, :3]
    goal[:3, 3] += [0.1, 0.0, 0.0]
    response = panda.call('plan_cartesian_path', PlanCartesianPath.Request(
        waypoints=[stamped(goal, 'panda_link0')], max_angular_step=1.0, max_linear_step=0.05))
    assert response.stop_reason == PlanCartesianPath.Response.COMPLETED, response.message
    screw = pin.log6(pin.SE3(start).inverse() * pin.SE3(goal))
    along = [(pin.SE3(start) * pin.exp6(tau * screw)) for tau in np.linspace(0.0, 1.0, 2001)]
    positions = np.array([pose.translation for pose in along])
    worst_position = worst_rotation = 0.0
    for q in replay(response.trajectory, samples_per_segment=20).q:
        tip = tcp_pose(q)
        nearest = int(np.argmin(np.linalg.norm(positions - tip[:3, 3], axis=1)))
        worst_position = max(worst_position,
                             float(np.linalg.norm(positions[nearest] - tip[:3, 3])))
        error = pin.log3(along[nearest].rotation.T @ tip[:3, :3])
        worst_rotation = max(worst_rotation, float(np.linalg.norm(error)))
    assert len(response.trajectory.points) > 3  # the steps were shortened
    assert worst_position <= 5e-4 + 1e-4 and worst_rotation <= 5e-3 + 1e-3, (
        worst_position, worst_rotation)
