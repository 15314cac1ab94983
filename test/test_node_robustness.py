# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Bad input, faults and limits, each sent to a running node (issues: reliability, security)."""

import math
import signal
import time

from conftest import ERD, URDF_DIR
from dq_planner.ros import conversions as conv
from dq_planner_interfaces.msg import Motion, PlannerErrorCode
from dq_planner_interfaces.srv import ComputeIK, PlanCartesianPath, PlanToPose
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from ros_harness import NodeProcess, stamped
from sensor_msgs.msg import JointState
from test_node import (ik_request, panda_client, PANDA_HOME, PANDA_JOINTS, PANDA_PARAMS,
                       tcp_pose, UR5E_PARAMS, urdf_limits)
from test_robot import yourdfpy_pose


REACHABLE = tcp_pose(PANDA_HOME + 0.1)
ROBUST = '/robust'  # the namespace of this module's node


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    # In a namespace of its own: the shipped Panda node of the other modules runs at the root.
    process = NodeProcess(tmp_path_factory.mktemp('robust'), PANDA_PARAMS,
                          {'node.max_request_timeout': 0.5, 'node.max_joint_state_age': 0.5},
                          namespace=ROBUST)
    yield process
    assert process.stop(signal.SIGTERM) == 0, process.output()


@pytest.fixture(scope='module')
def module_client(node, module_client_factory):
    return panda_client(module_client_factory, ROBUST)


@pytest.fixture
def client(node, module_client):
    made = module_client
    made.play_state(PANDA_JOINTS, PANDA_HOME)
    yield made
    assert node.alive(), node.output()
    made.play_state(PANDA_JOINTS, PANDA_HOME)
    assert made.call('compute_ik', ik_request(REACHABLE)).success


def pose_msg(position, xyzw, frame='panda_link0'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = xyzw
    return msg


GOOD = conv.matrix_to_pose(REACHABLE)
GOOD_XYZ = (GOOD.position.x, GOOD.position.y, GOOD.position.z)
GOOD_XYZW = (GOOD.orientation.x, GOOD.orientation.y, GOOD.orientation.z, GOOD.orientation.w)


@pytest.mark.parametrize('target, code, text', [
    (pose_msg((math.nan, 0.0, 0.5), GOOD_XYZW), 'INVALID_REQUEST', 'position: is not finite'),
    (pose_msg(GOOD_XYZ, (0.0, math.inf, 0.0, 1.0)), 'INVALID_REQUEST', 'orientation: is not fin'),
    (pose_msg(GOOD_XYZ, (0.0, 0.0, 0.0, 0.0)), 'INVALID_REQUEST', 'zero quaternion'),
    (pose_msg(GOOD_XYZ, tuple(2 * v for v in GOOD_XYZW)), 'INVALID_REQUEST', 'not unit'),
    (pose_msg(GOOD_XYZ, GOOD_XYZW, 'no_such_link'), 'FRAME_TRANSFORM_FAILURE', 'no_such_link'),
    (pose_msg(GOOD_XYZ, GOOD_XYZW, 'panda_joint4'), 'FRAME_TRANSFORM_FAILURE', 'not a link'),
    (pose_msg(GOOD_XYZ, GOOD_XYZW, 'universe'), 'FRAME_TRANSFORM_FAILURE', 'not a link'),
    (pose_msg((2.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0)), 'NO_IK_SOLUTION', 'best found'),
    (PoseStamped(), 'NO_IK_SOLUTION', 'no solution'),  # empty: the base origin, out of reach
])
def test_bad_ik_targets_get_a_failed_response_with_a_reason(client, target, code, text):
    response = client.call('compute_ik', ComputeIK.Request(target=target))
    assert not response.success
    assert response.error_code.val == getattr(PlannerErrorCode, code)
    assert text in response.message
    if code == 'NO_IK_SOLUTION':  # the best errors reached are reported, as FK confirms
        reached = tcp_pose(np.array(response.solution.position))
        goal = conv.pose_to_matrix(target.pose)
        distance = np.linalg.norm(reached[:3, 3] - goal[:3, 3])
        assert response.position_error == pytest.approx(distance, abs=1e-9)
        assert response.position_error > 0.01  # clearly not a solution


def test_near_unit_quaternion_is_normalised(client):
    scaled = tuple(v * 1.0005 for v in GOOD_XYZW)
    request = ComputeIK.Request(target=pose_msg(GOOD_XYZ, scaled), timeout=0.5)
    response = client.call('compute_ik', request)
    assert response.success, response.message


def test_zero_or_negative_timeout_uses_the_default(client):
    # A literal 0 or -5 s budget would be refused by IkConfig; success shows the default
    # (made 0.5 s here so that the answer does not depend on the machine's load) applied.
    assert client.set_parameters(ik__timeout=0.5)[0].successful
    try:
        for timeout in (0.0, -5.0, math.nan):
            request = ComputeIK.Request(target=stamped(REACHABLE, ''), timeout=timeout)
            response = client.call('compute_ik', request)
            assert response.success, response.message
    finally:
        client.set_parameters(ik__timeout=0.005)


def test_a_huge_timeout_is_capped_and_the_response_says_so(client):
    far = pose_msg((2.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    started = time.monotonic()
    response = client.call('compute_ik', ComputeIK.Request(target=far, timeout=3600.0,
                                                           closest_to_seed=True))
    elapsed = time.monotonic() - started
    assert not response.success and 'capped to 0.5 s' in response.message
    assert elapsed < 0.5 + 0.5  # the cap (node.max_request_timeout) plus the round trip
    plan = client.call('plan_to_pose', PlanToPose.Request(goal=far, timeout=3600.0))
    assert not plan.success and plan.error_code.val == PlannerErrorCode.PLANNING_FAILED


def test_bad_seeds_and_start_states(client):
    seed = JointState(name=list(PANDA_JOINTS[:5]), position=[0.0] * 5)
    response = client.call('compute_ik', ik_request(REACHABLE, seed=seed))
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'missing chain joints: panda_joint6, panda_joint7' in response.message
    seed = JointState(name=list(PANDA_JOINTS), position=[0.0] * 6)
    response = client.call('compute_ik', ik_request(REACHABLE, seed=seed))
    assert '7 names but 6 positions' in response.message
    start = conv.joint_state(PANDA_JOINTS, PANDA_HOME)
    start.position[3] = 0.5  # joint 4 must stay below -0.0698
    plan = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(REACHABLE, ''),
                                                          start_state=start))
    assert plan.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'panda_joint4' in plan.message and 'outside its limits' in plan.message


def test_joint_state_faults(client):
    request = PlanToPose.Request(goal=stamped(REACHABLE, ''))
    # NaN in the published state
    q = PANDA_HOME.copy()
    q[2] = math.nan
    client.play_state(PANDA_JOINTS, q)
    response = client.call('plan_to_pose', request)
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'panda_joint3' in response.message and 'not finite' in response.message
    # slightly outside a limit: clamped and planned; far outside: refused
    # (joint 7: joint 6 at its lower limit puts link7 into link5's mesh here)
    q = PANDA_HOME.copy()
    q[6] = 2.8973 + 5e-4
    client.play_state(PANDA_JOINTS, q)
    response = client.call('plan_to_pose', request)
    assert response.success, response.message
    assert response.trajectory.points[0].positions[6] == pytest.approx(2.8973)
    q[6] = 3.3
    client.play_state(PANDA_JOINTS, q)
    response = client.call('plan_to_pose', request)
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'panda_joint7' in response.message
    # extra joints are ignored
    client.play_state(PANDA_JOINTS + ('panda_finger_joint1',), np.append(PANDA_HOME, 0.02))
    assert client.call('plan_to_pose', request).success


def test_a_malformed_joint_state_is_dropped_and_the_old_state_kept(node, client):
    # The stream stops so that only the malformed message arrives after the good state;
    # the node's log shows that it arrived and was dropped, and the plan starts from the
    # old state, not from the malformed one (all zeros, outside joint 4's limits).
    client.play_state((), None)
    client.state_pub.publish(JointState(name=list(PANDA_JOINTS), position=[0.0] * 3))
    time.sleep(0.1)
    response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(REACHABLE, '')))
    assert response.success, response.message
    assert np.allclose(response.trajectory.points[0].positions, PANDA_HOME)
    assert node.wait_for_log('joint_states message ignored: joint_state: 7 names but 3 '
                             'positions'), node.output()[-3000:]


def test_stale_joint_state_is_refused(client):
    client.play_state(PANDA_JOINTS, None)  # the robot goes silent
    time.sleep(0.7)  # beyond node.max_joint_state_age = 0.5 s
    response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(REACHABLE, '')))
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'old' in response.message and 'max_joint_state_age = 0.5' in response.message


def test_bad_parameter_values_are_refused_and_the_old_value_stays(client):
    for name, value, reason in (('planner__position_tolerance', -1.0, 'out of range'),
                                ('planner__max_linear_step', 0.0, '> 0'),
                                ('ik__timeout', 0.0, '> 0'),
                                ('timing__velocity_scaling', 1.5, 'out of range'),
                                ('timing__acceleration_scaling', 0.0, '> 0'),
                                ('ik__mode', 'fastest', 'one of')):
        old = client.get_parameter(name.replace('__', '.'))
        result = client.set_parameters(**{name: value})[0]
        assert not result.successful and reason in result.reason, (name, result.reason)
        assert client.get_parameter(name.replace('__', '.')) == old
    wrong_type = ParameterMsg(name='planner.beta', value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value='fast'))
    result = client.set_raw_parameter(wrong_type)[0]
    assert not result.successful and 'expected a floating-point number' in result.reason
    assert client.get_parameter('planner.beta') == 1.0


@pytest.mark.parametrize('name, value', [('urdf_path', '/etc/passwd'), ('tip_link', 'panda_link3'),
                                         ('robot_description', '<robot name="x"/>'),
                                         ('base_link', 'panda_link1'),
                                         ('srdf_path', '/etc/passwd'),
                                         ('robot_description_semantic', '<robot name="x"/>')])
def test_robot_parameters_are_read_only(client, name, value):
    result = client.set_parameters(**{name: value})[0]
    assert not result.successful and 'read-only' in result.reason
    response = client.call('compute_ik', ik_request(REACHABLE))
    assert tuple(response.solution.name) == PANDA_JOINTS


def test_a_plan_with_too_many_points_is_refused(tmp_path, ros, client_factory):
    process = NodeProcess(tmp_path, PANDA_PARAMS, {'node.max_trajectory_points': 10},
                          namespace='/few_points')
    try:
        client = panda_client(client_factory, '/few_points')
        goal = tcp_pose(PANDA_HOME)
        goal[:3, 3] += [0.1, 0.0, -0.1]
        # The screw's 14 points are refused before timing; the joint-space fallback's 8 fit.
        response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, '')))
        assert response.success, response.message
        assert response.motion.val == Motion.JOINT and len(response.trajectory.points) <= 10
        assert 'more than node.max_trajectory_points = 10' in response.message
        # Without the fallback, and for a Cartesian path, the request is refused.
        assert client.set_parameters(planner__fallback='none')[0].successful
        response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, '')))
        assert response.error_code.val == PlannerErrorCode.PLANNING_FAILED
        assert 'more than node.max_trajectory_points = 10' in response.message
        assert not response.trajectory.points
        response = client.call('plan_cartesian_path', PlanCartesianPath.Request(
            waypoints=[stamped(goal, '')]))
        assert response.error_code.val == PlannerErrorCode.PLANNING_FAILED
        assert 'more than node.max_trajectory_points = 10' in response.message
    finally:
        assert process.stop() == 0


def test_cartesian_requests_are_bounded(client):
    response = client.call('plan_cartesian_path', PlanCartesianPath.Request(waypoints=[]))
    assert response.error_code.val == PlannerErrorCode.INVALID_REQUEST
    assert 'empty' in response.message
    many = [stamped(REACHABLE, '')] * 201
    response = client.call('plan_cartesian_path', PlanCartesianPath.Request(waypoints=many))
    assert 'more than node.max_waypoints = 200' in response.message
    far = [pose_msg((x, 0.0, 0.5), (0, 0, 0, 1.0)) for x in (-0.8, 0.8) * 8]  # 25 m of zig-zag
    response = client.call('plan_cartesian_path', PlanCartesianPath.Request(waypoints=far))
    assert 'more than node.max_path_length' in response.message


def test_a_flood_from_one_client_does_not_starve_another(client, client_factory):
    flooder = client_factory(ROBUST)
    flooder.wait_ready()
    far = pose_msg((2.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    # 50 requests that each use the whole (capped) budget of 0.5 s would take 25 s in order.
    floods = [flooder.call_async('compute_ik', ComputeIK.Request(target=far, timeout=0.5))
              for _ in range(50)]
    time.sleep(0.2)
    started = time.monotonic()
    response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(REACHABLE, '')))
    assert response.success, response.message
    assert time.monotonic() - started < 2.0  # another service is not queued behind the flood
    time.sleep(1.0)
    assert sum(f.done() for f in floods) < 50  # the flood was still being served meanwhile


def test_a_burst_beyond_the_queue_is_answered_busy_and_logged(node, client, client_factory):
    flooder = client_factory(ROBUST)
    flooder.wait_ready()
    far = pose_msg((2.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    # 30 requests at once, each using the whole capped budget of 0.5 s; the node queues 8.
    burst = [flooder.call_async('compute_ik', ComputeIK.Request(target=far, timeout=0.5))
             for _ in range(30)]
    end = time.monotonic() + 8 * 0.5 + 5.0  # the queue's work plus a margin
    while not all(f.done() for f in burst) and time.monotonic() < end:
        time.sleep(0.05)
    assert all(f.done() for f in burst), 'a request of the burst was never answered'
    codes = [f.result().error_code.val for f in burst]
    busy = [f.result() for f in burst if f.result().error_code.val == PlannerErrorCode.BUSY]
    assert 1 <= codes.count(PlannerErrorCode.NO_IK_SOLUTION) <= 8 + 1  # +1: one may be done
    assert len(busy) + codes.count(PlannerErrorCode.NO_IK_SOLUTION) == 30
    assert all('request dropped' in r.message and 'try again later' in r.message for r in busy)
    assert node.wait_for_log('compute_ik failed: busy'), node.output()[-2000:]


def test_a_client_keeping_requests_outstanding_does_not_starve_another(client, client_factory):
    flooder = client_factory(ROBUST)
    flooder.wait_ready()
    far = pose_msg((2.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    request = ComputeIK.Request(target=far, timeout=0.5)
    outstanding = [flooder.call_async('compute_ik', request) for _ in range(2)]
    end = time.monotonic() + 4.0
    waits = []
    while time.monotonic() < end:  # the flooder re-sends each answered request at once
        outstanding = [f if not f.done() else flooder.call_async('compute_ik', request)
                       for f in outstanding]
        if len(waits) < 3 and time.monotonic() > end - 3.5 + len(waits):
            started = time.monotonic()
            response = client.call('compute_ik', ik_request(REACHABLE))
            assert response.success, response.message
            waits.append(time.monotonic() - started)
        time.sleep(0.01)
    # served in order: behind at most the flooder's two requests of 0.5 s each
    assert len(waits) == 3 and max(waits) < 2 * 0.5 + 0.5, waits


def test_goal_before_any_joint_state_and_bad_goals_are_logged(tmp_path, ros, client_factory):
    process = NodeProcess(tmp_path, PANDA_PARAMS, namespace='/fresh')
    try:
        client = client_factory('/fresh')
        client.wait_ready()
        response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(REACHABLE, '')))
        assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
        assert 'no joint state received' in response.message
        # A goal in a moving link's frame cannot be converted without a state ...
        offset = np.eye(4)
        offset[:3, 3] = [0.0, 0.0, 0.03]
        response = client.call('compute_ik', ik_request(offset, 'panda_hand_tcp'))
        assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
        assert 'panda_joint1' in response.message
        # ... and is converted with the request's own start state when it has one.
        start = PANDA_HOME + 0.05
        response = client.call('plan_to_pose', PlanToPose.Request(
            goal=stamped(offset, 'panda_hand_tcp'),
            start_state=conv.joint_state(PANDA_JOINTS, start)))
        assert response.success, response.message
        end = tcp_pose(np.array(response.trajectory.points[-1].positions))
        assert np.linalg.norm(end[:3, 3] - (tcp_pose(start) @ offset)[:3, 3]) < 1e-4
        client.goal_pub.publish(stamped(REACHABLE, ''))
        assert process.wait_for_log('goal_pose not executed: no joint state received')
        client.play_state(PANDA_JOINTS, PANDA_HOME)
        client.goal_pub.publish(pose_msg((0.4, 0.0, 0.4), (0.0, 0.0, 0.0, 0.0)))
        assert process.wait_for_log('goal_pose not executed: goal.pose.orientation: is the zero')
        assert process.alive()
    finally:
        assert process.stop() == 0


@pytest.mark.parametrize('overrides, text', [
    ({'urdf_path': 'missing/robot.urdf'}, 'file not found: missing/robot.urdf'),
    ({'urdf_path': '', 'robot_description': '<robot name="x"><link name="a"></robot>'},
     'malformed XML'),
    ({'tip_link': 'no_such_link'}, "tip_link 'no_such_link' is not a link"),
    ({'base_link': 'panda_hand', 'tip_link': 'panda_link3'}, 'no kinematic chain'),
    ({'base_link': 'panda_link8', 'tip_link': 'panda_hand_tcp'}, 'no movable joint'),
    ({'base_link': ''}, 'base_link and tip_link must both be set'),
    ({'planner.beta': -1.0}, 'planner.beta = -1.0: must be > 0'),
    ({'planner.beta': 1}, 'expected a floating-point number'),
    ({'ik.mode': 'quick'}, 'ik.mode'),
    ({'urdf_path': '', 'robot_description': (URDF_DIR / 'panda.urdf').read_text().replace(
        'package://dq_planner/urdf/meshes/panda/link0.stl',
        'package://no_such_pkg/meshes/link0.stl')},
     "collision mesh package://no_such_pkg/meshes/link0.stl: package 'no_such_pkg' is not found"),
    ({'srdf_path': 'missing/robot.srdf'}, 'srdf_path: file not found: missing/robot.srdf'),
    ({'collision.influence_distance': 0.004}, 'must be above safety_distance'),
])
def test_startup_errors_log_one_clear_line_and_exit_non_zero(tmp_path, overrides, text):
    process = NodeProcess(tmp_path, PANDA_PARAMS, overrides)
    code = process.wait_exit()
    output = process.output()
    assert code == 1, output
    assert text in output and 'Traceback' not in output
    assert len([line for line in output.splitlines() if 'FATAL' in line]) == 1


def test_without_a_description_it_waits_for_the_topic(tmp_path, ros, client_factory):
    process = NodeProcess(tmp_path, PANDA_PARAMS, {'urdf_path': '', 'robot_description': ''},
                          namespace='/waiting')
    try:
        assert process.wait_for_log('waiting for the robot description on /waiting/robot_descr')
        client = client_factory('/waiting')
        client.wait_ready()
        response = client.call('compute_ik', ik_request(REACHABLE))
        assert response.error_code.val == PlannerErrorCode.ROBOT_NOT_READY
        client.publish_description('<robot name="broken"><link name="a"/></robot>')
        assert process.wait_for_log('still waiting for a valid description')
        client.publish_description((URDF_DIR / 'panda.urdf').read_text())
        assert process.wait_for_log('robot loaded from the robot_description topic')
        response = client.call('compute_ik', ik_request(REACHABLE))
        assert response.success
    finally:
        assert process.stop() == 0


def test_signals_end_the_node_cleanly_and_it_restarts_at_once(tmp_path, ros, client_factory):
    # SIGINT twice (Ctrl-C under ros2 launch: once from the terminal, once from launch),
    # then a start right after the stop, in the same namespace, ended by SIGTERM.
    for sig in (signal.SIGINT, signal.SIGTERM):
        process = NodeProcess(tmp_path, PANDA_PARAMS, namespace='/signals')
        client = panda_client(client_factory, '/signals')
        assert client.call('compute_ik', ik_request(REACHABLE)).success
        if sig == signal.SIGINT:
            process.process.send_signal(sig)
            time.sleep(0.1)  # the second arrives while the node stops its core processes
        assert process.stop(sig) == 0, process.output()
        assert 'Traceback' not in process.output()


def test_two_robots_side_by_side_without_crosstalk(tmp_path, ros, client_factory):
    left = NodeProcess(tmp_path, PANDA_PARAMS, namespace='/left')
    right = NodeProcess(tmp_path, UR5E_PARAMS, namespace='/right')
    try:
        panda, ur = client_factory('/left'), client_factory('/right')
        panda.wait_ready()
        ur.wait_ready()
        ur_joints = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
                     'wrist_2_joint', 'wrist_3_joint')
        panda.play_state(PANDA_JOINTS, PANDA_HOME)
        ur.play_state(ur_joints, np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0]))
        goal = tcp_pose(PANDA_HOME)
        goal[:3, 3] += [0.05, 0.0, -0.05]
        panda.goal_pub.publish(stamped(goal, 'panda_link0'))
        msg = panda.wait_trajectory()
        assert tuple(msg.joint_names) == PANDA_JOINTS
        time.sleep(1.0)
        assert ur.trajectories == []
        response = ur.call('compute_ik', ik_request(REACHABLE, 'base_link'))
        assert tuple(response.solution.name) == ur_joints
        assert len(panda.trajectories) == 1
    finally:
        assert left.stop() == 0 and right.stop() == 0


def test_concurrent_conversions_in_link_frames_are_each_right(client):
    """Requests of one kind convert their frames at once, each with its own seed."""
    rng = np.random.default_rng(17)
    offset = np.eye(4)
    offset[:3, 3] = [0.0, 0.02, 0.04]
    seeds = [PANDA_HOME + rng.uniform(-0.2, 0.2, 7) for _ in range(8)]
    futures = [client.call_async('compute_ik', ik_request(
        offset, 'panda_hand_tcp', seed=conv.joint_state(PANDA_JOINTS, seed))) for seed in seeds]
    end = time.monotonic() + 30.0
    while not all(f.done() for f in futures):
        assert time.monotonic() < end
        time.sleep(0.01)
    for seed, future in zip(seeds, futures):
        response = future.result()
        assert response.success, response.message
        reached = tcp_pose(np.array(response.solution.position))
        assert np.linalg.norm(reached[:3, 3] - (tcp_pose(seed) @ offset)[:3, 3]) < 1e-5


def test_a_plan_that_breaks_the_contract_is_never_published(tmp_path, ros, client_factory):
    """The gate end to end: a bound the planner's steps exceed makes every plan unsafe."""
    process = NodeProcess(tmp_path, PANDA_PARAMS, {'node.max_joint_jump': 0.001},
                          namespace='/tight')
    try:
        client = panda_client(client_factory, '/tight')
        goal = tcp_pose(PANDA_HOME)
        goal[:3, 3] += [0.05, 0.0, -0.05]
        response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, ''),
                                                                  execute=True))
        assert response.error_code.val == PlannerErrorCode.UNSAFE_TRAJECTORY
        assert 'jumps' in response.message and 'bound 0.001' in response.message
        assert not response.trajectory.points
        client.goal_pub.publish(stamped(goal, ''))
        assert process.wait_for_log('goal_pose not executed: unsafe trajectory, not published')
        time.sleep(0.5)
        assert client.trajectories == []
    finally:
        assert process.stop() == 0


UR5_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
              'wrist_2_joint', 'wrist_3_joint')
UR5_HOME = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])


def test_a_mesh_robot_resolves_its_meshes_through_ros_package_path_and_plans(
        tmp_path, monkeypatch, client_factory):
    """example-robot-data's UR5 names its meshes package://example-robot-data/...: found.

    And the node plans on them: goals of random configurations near home, each answered
    by a trajectory that ends at the goal by yourdfpy's FK of the same URDF, within limits.
    """
    monkeypatch.setenv('ROS_PACKAGE_PATH', str(ERD))
    urdf = ERD / 'robots/ur_description/urdf/ur5_robot.urdf'
    process = NodeProcess(tmp_path, None, {'urdf_path': str(urdf), 'base_link': 'base_link',
                                           'tip_link': 'tool0'}, namespace='/ur5_meshes')
    try:
        assert process.wait_for_log('collision bodies'), process.output()
        bodies = int(process.output().split(' collision bodies')[0].rsplit(' ', 1)[-1])
        assert bodies >= 6
        client = client_factory('/ur5_meshes')
        client.wait_ready()
        client.play_state(UR5_JOINTS, UR5_HOME)
        rng = np.random.default_rng(5)
        lower, upper, _ = urdf_limits(urdf, UR5_JOINTS)
        for _ in range(3):
            goal = yourdfpy_pose(urdf, UR5_JOINTS, UR5_HOME + rng.uniform(-0.4, 0.4, 6),
                                 'base_link', 'tool0')
            response = client.call('plan_to_pose', PlanToPose.Request(
                goal=stamped(goal, 'base_link'), timeout=2.0))
            assert response.success, response.message
            points = response.trajectory.points
            q = np.array([p.positions for p in points])
            assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)
            reached = yourdfpy_pose(urdf, UR5_JOINTS, q[-1], 'base_link', 'tool0')
            assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < 1e-3
            assert np.allclose(reached[:3, :3], goal[:3, :3], atol=1e-3)
    finally:
        assert process.stop() == 0


@pytest.mark.parametrize('delay', [0.0, 0.05, 0.2])
def test_a_sigint_while_starting_ends_the_node_cleanly(tmp_path, delay):
    """Ctrl-C as soon as the robot is loaded, while services are still being created."""
    process = NodeProcess(tmp_path, PANDA_PARAMS)
    assert process.wait_for_log('robot loaded'), process.output()
    time.sleep(delay)
    assert process.stop() == 0, process.output()
    assert 'Traceback' not in process.output()
