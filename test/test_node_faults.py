# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A node that never goes deaf: goal storms, oversized input and shutdown, sent from outside."""

import signal
import subprocess
import time

from action_msgs.msg import GoalStatus
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import CollisionObject, PlannerErrorCode
from dq_planner_interfaces.srv import (ApplyPlanningScene, ComputeIK, GetPlanningScene,
                                       PlanCartesianPath, PlanToPose)
from geometry_msgs.msg import Pose
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from ros_harness import action_client, NODE_EXE, NodeProcess, probe_pose, stamped, WAIT
from sensor_msgs.msg import JointState
from shape_msgs.msg import SolidPrimitive
from test_node import ik_request, moved_goal, panda_client, PANDA_PARAMS, tcp_pose


FAULTS = '/faults'  # the namespace of this module's node (the shipped params file, unmodified)
BIG = 1_000_000  # characters of a hostile string


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    process = NodeProcess(tmp_path_factory.mktemp('faults'), PANDA_PARAMS, namespace=FAULTS)
    yield process
    assert process.stop(signal.SIGTERM) == 0, process.output()


@pytest.fixture
def client(node, module_client_factory):
    made = panda_client(module_client_factory, FAULTS)
    yield made
    assert node.alive(), node.output()
    assert made.call('compute_ik', ik_request(moved_goal())).success, node.output()


def reaches(msg, goal, tolerance=1e-3):
    """Whether a trajectory ends at ``goal`` (4x4, base frame), by yourdfpy's FK."""
    end = tcp_pose(np.array(msg.points[-1].positions))
    return np.linalg.norm(end[:3, 3] - goal[:3, 3]) < tolerance


def wait_quiet(client, seconds=1.5):
    """Wait until no trajectory has arrived for ``seconds`` [s]."""
    count, since = len(client.trajectories), time.monotonic()
    while time.monotonic() - since < seconds:
        time.sleep(0.05)
        if len(client.trajectories) != count:
            count, since = len(client.trajectories), time.monotonic()


def test_a_bad_goal_then_a_storm_leaves_goal_pose_served(node, client):
    # The reproduction: the bad goal was logged at ERROR and the storm's pre-emptions at
    # INFO from the same line, which rclpy refuses, and the worker thread died.
    client.goal_pub.publish(stamped(moved_goal(), 'no_such_link'))
    assert node.wait_for_log("goal.header.frame_id: 'no_such_link' is not a link")
    line = next(x for x in node.output().splitlines() if 'no_such_link' in x)
    assert line.startswith('[WARN]'), line  # the client's error, not the node's
    goals = [moved_goal(0.1, -0.1), moved_goal(-0.1, -0.05)]
    for i in range(50):
        client.goal_pub.publish(stamped(goals[i % 2], 'panda_link0'))
        time.sleep(0.01)
    wait_quiet(client)
    before, last = len(client.trajectories), moved_goal(0.05, 0.05)
    client.goal_pub.publish(stamped(last, 'panda_link0'))
    assert reaches(client.wait_trajectory(before + 1), last), node.output()[-3000:]
    assert 'Traceback' not in node.output()


def test_a_superseded_goal_is_never_published(node, client):
    # 100 goals, each a little apart (told apart by FK), sent four times as often as a plan
    # of the test's settings (steps of 0.2 mm: some 560 points, timed and checked) is
    # answered at the fastest of five timed here first: a plan is published only when the
    # next goal was late (its delivery held up), so nearly every superseded goal must go
    # unpublished, and the last one be reached, however fast the machine and the planner
    # are (a fixed 10 ms period let 10 of 99 through once plans got faster than that, and a
    # quarter of the median of three let 6 and once 30 through: later plans came sooner).
    # Bug tried: the serial check before publishing and the cancels removed (superseded()
    # always False): 32 of the 99 superseded goals were then published; with them, the
    # test passed in 5 runs in a row (the old period failed 2 of 4 on the same code).
    goals = [moved_goal(0.12 * (i % 2) - 0.06, 0.002 * i - 0.1) for i in range(100)]
    assert all(r.successful for r in client.set_parameters(
        planner__max_linear_step=2e-4, planner__stall_iterations=10**6,
        planner__max_iterations=10**6))
    try:
        answered = []
        for goal in goals[:5]:  # the round trip of one plan, goal to trajectory
            count, started = len(client.trajectories), time.monotonic()
            client.goal_pub.publish(stamped(goal, 'panda_link0'))
            while len(client.trajectories) == count:
                assert time.monotonic() - started < WAIT, node.output()[-3000:]
                time.sleep(0.001)
            answered.append(time.monotonic() - started)
        period = min(answered) / 4  # the fastest: a first plan's warm-up inflates a median
        before = len(client.trajectories)
        for goal in goals:
            client.goal_pub.publish(stamped(goal, 'panda_link0'))
            time.sleep(period)
        end = time.monotonic() + WAIT
        while not (client.trajectories[before:]
                   and reaches(client.trajectories[-1], goals[-1])):
            assert time.monotonic() < end, node.output()[-3000:]
            time.sleep(0.01)
        wait_quiet(client, 0.5)
    finally:
        client.set_parameters(planner__max_linear_step=0.01, planner__stall_iterations=40,
                              planner__max_iterations=3000)
    published = [next(i for i, goal in enumerate(goals) if reaches(msg, goal, 5e-4))
                 for msg in client.trajectories[before:]]
    assert published[-1] == len(goals) - 1
    superseded = published[:-1]
    assert len(superseded) <= 5, f'superseded goals published: {superseded}'


def test_sigterm_while_planning_answers_the_action_and_ends_cleanly(tmp_path, client_factory):
    process = NodeProcess(tmp_path, PANDA_PARAMS, namespace='/term')
    client = panda_client(client_factory, '/term')
    action = action_client(client.node, MoveToPose, 'move_to_pose',
                           MoveToPose.Goal(goal=probe_pose()))
    # Tiny steps (stall detection off): the plan runs its whole budget.
    assert all(r.successful for r in client.set_parameters(
        planner__max_linear_step=2e-6, planner__stall_iterations=10**6,
        planner__max_iterations=10**6))
    goal = MoveToPose.Goal(goal=stamped(moved_goal(0.15, -0.15), 'panda_link0'), timeout=2.0)
    sent = action.send_goal_async(goal)
    end = time.monotonic() + WAIT
    while not sent.done():
        assert time.monotonic() < end
        time.sleep(0.01)
    handle = sent.result()
    assert handle.accepted
    result = handle.get_result_async()
    time.sleep(0.3)
    process.process.send_signal(signal.SIGTERM)
    while not result.done():
        assert time.monotonic() < end, f'no result; the node said:\n{process.output()}'
        time.sleep(0.01)
    answer = result.result().result
    assert not answer.success and answer.error_code.val == PlannerErrorCode.PREEMPTED, answer
    assert answer.message == 'the node is shutting down'
    assert result.result().status == GoalStatus.STATUS_ABORTED
    assert process.stop(signal.SIGTERM) == 0
    assert 'Traceback' not in process.output(), process.output()
    action.destroy()


def test_oversized_strings_and_joint_lists_are_refused_with_the_field_named(client):
    target = stamped(moved_goal(), 'x' * BIG)
    response = client.call('compute_ik', ComputeIK.Request(target=target))
    assert response.error_code.val == PlannerErrorCode.INVALID_REQUEST
    assert 'target.header.frame_id: ' in response.message
    assert 'longer than 256 characters' in response.message and len(response.message) < 300

    names = [f'j{i}' for i in range(100_000)]
    seed = JointState(name=names, position=[0.0] * len(names))
    response = client.call('compute_ik', ik_request(moved_goal(), seed=seed))
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'seed.name: 100000 joint names, more than 1024' in response.message

    request = PlanToPose.Request(goal=stamped(moved_goal(), 'panda_link0'), start_state=seed)
    response = client.call('plan_to_pose', request)
    assert response.error_code.val == PlannerErrorCode.INVALID_START_STATE
    assert 'start_state.name: 100000 joint names' in response.message


def box(object_id='box', frame='panda_link0'):
    msg = CollisionObject(id=object_id, operation=CollisionObject.ADD)
    msg.header.frame_id = frame
    msg.pose.orientation.w = 1.0
    msg.pose.position.x = 2.0
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.1, 0.1, 0.1])]
    msg.primitive_poses = [Pose()]
    msg.primitive_poses[0].orientation.w = 1.0
    return msg


def test_oversized_scene_requests_are_refused_before_they_cost(node, client):
    # The header's frame_id is not bounded by any interface: the node refuses it, with the
    # field's path right (it said collision_objects[0].header.header.frame_id).
    request = ApplyPlanningScene.Request(collision_objects=[box(frame='f' * BIG)])
    response = client.call('apply_planning_scene', request)
    assert not response.success
    assert response.message.startswith('collision_objects[0].header.frame_id: ')
    assert len(response.message) < 300
    # Beyond the interface's bounds a client cannot even send the request (rmw prints
    # "array size exceeds upper bound"; at the bound it goes and is answered).
    ok = client.call('apply_planning_scene', ApplyPlanningScene.Request(
        collision_objects=[box(f'b{i}') for i in range(64)]))
    assert ok.success and len(ok.object_ids) == 64, ok.message
    with pytest.raises(Exception, match='failed to send request'):
        client.call_async('apply_planning_scene',
                          ApplyPlanningScene.Request(collision_objects=[box()] * 65))
    # A string's bound is not checked by the sender: the node refuses it.
    response = client.call('apply_planning_scene',
                           ApplyPlanningScene.Request(collision_objects=[box('i' * BIG)]))
    assert response.message.startswith('collision_objects[0].id: ')
    assert 'longer than 256 characters' in response.message and len(response.message) < 300
    with pytest.raises(Exception, match='failed to send request'):
        waypoints = [stamped(moved_goal(), 'panda_link0')] * 1001
        client.call_async('plan_cartesian_path', PlanCartesianPath.Request(waypoints=waypoints))
    # On the topic a message larger than any the bounds allow is dropped unread, and logged.
    raw = client.node.create_publisher(CollisionObject, 'collision_object', 10)
    raw.publish(serialize_message(box(frame='f' * BIG)))
    assert node.wait_for_log('collision_object: a message of')
    scene = client.call('get_planning_scene', GetPlanningScene.Request())
    assert len(scene.collision_objects) == 64
    cleared = client.call('apply_planning_scene', ApplyPlanningScene.Request(replace=True))
    assert cleared.success and not cleared.object_ids


def test_a_joint_state_flood_is_dropped_and_memory_stays_bounded(node, client):
    # 100 000 names per message (the next compute_ik took 5-12 s, every later one 125 ms),
    # then ever new names within the byte cap (the cache grew without bound).
    names = [f'joint_{i}' for i in range(100_000)]
    for _ in range(20):
        client.state_pub.publish(JointState(name=names, position=[0.0] * len(names)))
    assert client.call('compute_ik', ik_request(moved_goal())).success
    # 3000 names: small enough for the best-effort reader to get them for sure
    flood = JointState(name=names[:3000], position=[0.0] * 3000)
    end = time.monotonic() + WAIT
    while 'joint_states message ignored: joint_states: ' not in node.output():
        assert time.monotonic() < end, node.output()[-2000:]
        client.state_pub.publish(flood)
        assert client.call('compute_ik', ik_request(moved_goal())).success
    for k in range(200):
        fresh = [f'n{k}_{i}' for i in range(300)]
        client.state_pub.publish(JointState(name=fresh, position=[0.0] * 300))
    time.sleep(0.5)
    response = client.call('compute_ik', ik_request(moved_goal()))
    assert response.success, response.message
    assert node.output().count('joint_states message ignored') <= 2  # rate-limited


def run_node(*arguments):
    """Run the installed node executable with ``arguments``; return (exit code, output)."""
    done = subprocess.run([str(NODE_EXE), *arguments], capture_output=True, text=True,
                          timeout=WAIT)
    return done.returncode, done.stdout + done.stderr


def test_first_contact_help_describe_and_a_missing_params_file():
    code, out = run_node('--help')
    assert code == 0 and out.startswith('usage: dq_planner_node') and '--params-file' in out
    code, out = run_node('--describe')
    assert code == 0
    for name in ('urdf_path', 'base_link', 'tip_link', 'acceleration_limits', 'srdf_path',
                 'robot_description', 'robot_description_semantic'):
        line = next(i for i, x in enumerate(out.splitlines()) if x.startswith(f'{name} = '))
        assert out.splitlines()[line + 1].endswith('(read-only)'), name
    assert 'node.max_waypoints = 200' in out and 'planner.max_linear_step' in out
    code, out = run_node('--ros-args', '--params-file', '/no/such/params.yaml')
    assert code == 1 and 'Traceback' not in out
    assert out.strip().splitlines() == [out.strip()]  # one line
    assert '[FATAL]' in out and '/no/such/params.yaml: no such file' in out
