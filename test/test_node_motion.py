# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The planning pipeline and the move_to_pose action through the node, over real DDS."""

import time

from action_msgs.msg import GoalStatus
from conftest import URDF_DIR
from dq_planner.ros import conversions as conv
from dq_planner_interfaces.action import MoveToPose
from dq_planner_interfaces.msg import Motion, PlannerErrorCode
from dq_planner_interfaces.srv import PlanToPose
import numpy as np
import pytest
from ros_harness import action_client, probe_pose, stamped, WAIT, wait_done
from scene_geometry import ArmGeometry
from test_node import (assert_controller_contract, moved_goal, panda_client, PANDA_JOINTS,
                       tcp_pose)


# Joint 1 turned 150 degrees from home: the tip behind the robot, which the screw from home
# cannot reach (it would pass the base's axis), and a joint-space motion can.
BEHIND = np.array([2.598, 0.0188, -0.316, -1.1846, 0.1147, 2.205, -2.0664])


class MoveClient:
    """An rclpy action client of move_to_pose on a test client's node."""

    def __init__(self, client) -> None:
        """Create the action client and wait for the server."""
        self.action = action_client(client.node, MoveToPose, 'move_to_pose',
                                    MoveToPose.Goal(goal=probe_pose()))
        self.feedback = []

    def send(self, goal):
        """Send a goal and return its handle once accepted."""
        future = self.action.send_goal_async(goal, feedback_callback=lambda f: self.feedback
                                             .append(f.feedback))
        handle = wait(future)
        assert handle.accepted
        return handle


def wait(future, timeout=WAIT):
    assert wait_done(future, timeout), 'no answer in time'
    return future.result()


@pytest.fixture
def panda(shipped_panda):
    return shipped_panda


def test_move_to_pose_plans_publishes_and_reports(panda):
    mover = MoveClient(panda)
    goal = moved_goal()
    before = len(panda.trajectories)
    handle = mover.send(MoveToPose.Goal(goal=stamped(goal, 'panda_link0')))
    result = wait(handle.get_result_async()).result
    assert result.success and result.error_code.val == PlannerErrorCode.SUCCESS, result.message
    assert result.motion.val == Motion.SCREW
    published = panda.wait_trajectory(before + 1)
    assert published.points[-1].positions == result.trajectory.points[-1].positions
    assert_controller_contract(published, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    end = tcp_pose(np.array(result.trajectory.points[-1].positions))
    assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-4
    time.sleep(0.2)
    phases = [f.phase for f in mover.feedback]
    assert phases[0] == MoveToPose.Feedback.PLANNING
    assert phases[-1] == MoveToPose.Feedback.PUBLISHED
    progress = [f.progress for f in mover.feedback if f.phase == MoveToPose.Feedback.PLANNING]
    assert progress == sorted(progress) and 0.0 <= progress[0] and progress[-1] <= 1.0
    assert not result.planned_path.poses  # not asked for
    asked = wait(mover.send(MoveToPose.Goal(goal=stamped(moved_goal(0.05, 0.05), ''),
                                            return_planned_path=True)).get_result_async())
    assert asked.result.success, asked.result.message
    tip = conv.pose_to_matrix(asked.result.planned_path.poses[-1].pose)
    end = tcp_pose(np.array(asked.result.trajectory.points[-1].positions))
    assert np.linalg.norm(tip[:3, 3] - end[:3, 3]) < 1e-6


def test_a_goal_the_screw_cannot_reach_is_reached_in_joint_space(panda):
    goal = tcp_pose(BEHIND)
    response = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, ''),
                                                             timeout=2.0))
    assert response.success, response.message
    assert response.motion.val == Motion.JOINT and 'joint space' in response.message
    assert 'the screw was not completed' in response.message
    assert_controller_contract(response.trajectory, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    end = tcp_pose(np.array(response.trajectory.points[-1].positions))
    assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-4
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    pairs = [('panda_hand', 'panda_link1'), ('panda_hand', 'panda_link2'),
             ('panda_link6', 'panda_link1'), ('panda_link7', 'panda_link1')]
    assert min(arm.self_clearance(PANDA_JOINTS, p.positions, pairs)
               for p in response.trajectory.points) > 0.0


def test_with_fallback_none_the_screws_failure_is_the_answer(panda):
    assert panda.set_parameters(planner__fallback='none')[0].successful
    try:
        request = PlanToPose.Request(goal=stamped(tcp_pose(BEHIND), ''))
        response = panda.call('plan_to_pose', request)
        assert not response.success
        assert response.error_code.val == PlannerErrorCode.PLANNING_FAILED
        assert 'joint space' not in response.message
    finally:
        assert panda.set_parameters(planner__fallback='joint')[0].successful
    refused = panda.set_parameters(planner__fallback='sometimes')[0]
    assert not refused.successful and 'joint, none' in refused.reason


def test_a_cancel_while_planning_stops_the_plan(slow_node, client_factory):
    client = panda_client(client_factory, '/slow')
    mover = MoveClient(client)
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.5)  # out of reach: the loop would run for 30 s
    before = len(client.trajectories)
    handle = mover.send(MoveToPose.Goal(goal=stamped(far, ''), timeout=30.0))
    deadline = time.monotonic() + WAIT
    while not mover.feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert mover.feedback and mover.feedback[0].phase == MoveToPose.Feedback.PLANNING
    started = time.monotonic()
    wait(handle.cancel_goal_async())
    outcome = wait(handle.get_result_async(), timeout=10.0)
    assert time.monotonic() - started < 5.0
    assert outcome.status == GoalStatus.STATUS_CANCELED
    assert not outcome.result.success
    time.sleep(0.5)
    assert len(client.trajectories) == before
    # The node serves the next goal at once.
    result = wait(mover.send(MoveToPose.Goal(goal=stamped(moved_goal(), ''))).get_result_async())
    assert result.result.success, result.result.message
    assert slow_node.alive()
