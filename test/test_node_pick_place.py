# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Pick and place through the node, every stage judged by the tests' own coal model.

A part on a table is picked from above and placed on a shelf board; the tests' model
(:mod:`scene_geometry`) opens and closes its own fingers and carries its own copy of the
part while it is held, along each stage as joint_trajectory_controller replays it.
"""

import time

from action_msgs.msg import GoalStatus
import coal
from conftest import URDF_DIR
from controller_replay import replay
from dq_planner.ros import conversions as conv
from dq_planner_interfaces.action import PickAndPlace
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import PlanPickAndPlace
from geometry_msgs.msg import Vector3
import numpy as np
import pytest
from ros_harness import action_client, stamped, WAIT
from scene_geometry import ArmGeometry, box
from sensor_msgs.msg import JointState
from test_node import assert_controller_contract, PANDA_HOME, PANDA_JOINTS, tcp_pose
from test_node_collision import apply, box_object, clear
from test_node_motion import wait


TABLE = ((0.4, 0.4, 0.04), (0.5, -0.2, 0.18))  # (size, centre): its top at 0.2 m
SHELF = ((0.3, 0.3, 0.04), (0.5, 0.25, 0.38))  # its top at 0.4 m
PART = (0.04, 0.04, 0.08)
PART_AT = np.array([0.5, -0.2, 0.24])  # standing on the table
PLACE_AT = np.array([0.5, 0.25, 0.44])  # standing on the shelf
OPEN, CLOSED = 0.04, 0.02  # each finger [m]: open, and closed on the 4 cm part
CLEARANCE = 0.005 - 1e-6
FINGERS = ('panda_leftfinger', 'panda_rightfinger')


def grasp_in_part():
    """The tool from above, 2 cm below the part's top, its fingers on two of its faces."""
    grasp = np.diag([1.0, -1.0, -1.0, 1.0])
    grasp[2, 3] = PART[2] / 2 - 0.02
    return grasp


def gripper(opening):
    return JointState(name=['panda_finger_joint1'], position=[opening])


def pick_request(place_at=PLACE_AT):
    place = np.eye(4)
    place[:3, 3] = place_at
    return PlanPickAndPlace.Request(
        object_id='part', grasps=[conv.matrix_to_pose(grasp_in_part())], approach_distance=0.08,
        lift_distance=0.1, place=stamped(place, 'panda_link0'), open_gripper=gripper(OPEN),
        closed_gripper=gripper(CLOSED), supports=['table', 'shelf'], timeout=2.0)


@pytest.fixture
def scene(shipped_panda):
    clear(shipped_panda)
    assert apply(shipped_panda, box_object('table', *TABLE), box_object('shelf', *SHELF),
                 box_object('part', PART, PART_AT)).success
    yield shipped_panda
    clear(shipped_panda)


def model(opening, held=False):
    """The tests' own Panda, fingers at ``opening``, holding its own part when ``held``."""
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0', {'panda_finger_joint1': opening})
    if held:
        arm.attach('panda_hand_tcp', coal.Box(*PART), np.linalg.inv(grasp_in_part()))
    return arm


def least(arm, msg, obstacles, exclude=()):
    run = replay(msg, samples_per_segment=8)
    return min(arm.clearance(PANDA_JOINTS, q, obstacles, exclude=exclude) for q in run.q)


def test_a_part_is_picked_from_the_table_and_placed_on_the_shelf(scene):
    paths, trajectories = len(scene.paths), len(scene.trajectories)
    answer = scene.call('plan_pick_and_place', pick_request(), timeout=60.0)
    assert answer.success, answer.message
    assert list(answer.stage_names) == ['pre_grasp', 'approach', 'lift', 'carry', 'place',
                                        'retreat']
    stages = dict(zip(answer.stage_names, answer.stage_trajectories))
    start = PANDA_HOME
    for name, msg in stages.items():  # each stage starts where the one before ends
        assert tuple(msg.joint_names) == PANDA_JOINTS
        np.testing.assert_allclose(msg.points[0].positions, start, atol=1e-9, err_msg=name)
        assert_controller_contract(msg, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
        start = np.array(msg.points[-1].positions)
    table, shelf = box(*TABLE), box(*SHELF)
    part, placed = box(PART, PART_AT), box(PART, PLACE_AT)
    free, holding = model(OPEN), model(CLOSED, held=True)
    # Nothing touches anything but where the task allows it: the fingers the part while
    # approaching and leaving it, the held part its table leaving and its shelf arriving.
    assert least(free, stages['pre_grasp'], [table, shelf, part]) >= CLEARANCE
    assert least(free, stages['approach'], [table, shelf]) >= CLEARANCE
    assert least(free, stages['approach'], [part], exclude=FINGERS) >= CLEARANCE
    assert least(holding, stages['lift'], [shelf]) >= CLEARANCE
    assert least(holding, stages['lift'], [table], exclude=('panda_hand_tcp',)) >= CLEARANCE
    assert least(holding, stages['carry'], [table, shelf]) >= CLEARANCE
    assert least(holding, stages['place'], [table]) >= CLEARANCE
    assert least(holding, stages['place'], [shelf], exclude=('panda_hand_tcp',)) >= CLEARANCE
    assert least(free, stages['retreat'], [table, shelf]) >= CLEARANCE
    assert least(free, stages['retreat'], [placed], exclude=FINGERS) >= CLEARANCE
    # The part is where it was asked to be when the gripper opens (by yourdfpy's FK).
    at_grasp = tcp_pose(np.array(stages['approach'].points[-1].positions))
    np.testing.assert_allclose((at_grasp @ np.linalg.inv(grasp_in_part()))[:3, 3], PART_AT,
                               atol=1e-3)
    at_place = tcp_pose(np.array(stages['place'].points[-1].positions))
    np.testing.assert_allclose((at_place @ np.linalg.inv(grasp_in_part()))[:3, 3], PLACE_AT,
                               atol=1e-3)
    # For RViz: the whole task's tip path on planned_path, from the start to the retreat's
    # end (by yourdfpy's FK); nothing on joint_trajectory (the task is only planned).
    end = time.monotonic() + 10.0
    while len(scene.paths) == paths and time.monotonic() < end:
        time.sleep(0.01)
    assert len(scene.paths) == paths + 1, 'no path (or more than one) on planned_path'
    shown = scene.paths[-1]
    tips = [np.array([p.pose.position.x, p.pose.position.y, p.pose.position.z])
            for p in shown.poses]
    np.testing.assert_allclose(tips[0], tcp_pose(PANDA_HOME)[:3, 3], atol=1e-4)
    end = tcp_pose(np.array(stages['retreat'].points[-1].positions))[:3, 3]
    np.testing.assert_allclose(tips[-1], end, atol=1e-4)
    assert len(shown.poses) >= len(stages)
    assert len(scene.trajectories) == trajectories


def test_a_stage_that_cannot_be_planned_is_named(scene):
    # The place is 2 m from the base, out of the arm's reach: the carry cannot get there.
    answer = scene.call('plan_pick_and_place', pick_request(PLACE_AT + [1.5, 0.0, 0.0]),
                        timeout=60.0)
    assert not answer.success
    assert answer.failed_stage == 'carry', answer.message
    assert answer.message.startswith(f"stage '{answer.failed_stage}'"), answer.message
    assert list(answer.stage_trajectories) == []


@pytest.mark.parametrize('field, value', [('object_id', 'no_such_part'),
                                          ('grasps', []),
                                          ('supports', ['no_such_support']),
                                          ('approach_distance', 0.0),
                                          ('gripper_links', ['no_such_link'])])
def test_bad_fields_are_refused_naming_them(scene, field, value):
    request = pick_request()
    setattr(request, field, value)
    answer = scene.call('plan_pick_and_place', request)
    assert answer.error_code.val == PlannerErrorCode.INVALID_REQUEST, answer.message
    assert answer.message.startswith(field) and answer.failed_stage == '', answer.message


BAR = (0.16, 0.04, 0.04)  # a bar lying along x
BAR_AT = np.array([0.5, -0.2, 0.22])  # on the table
BAR_PLACE = np.array([0.45, 0.25, 0.42])  # on the shelf
WALL = ((0.05, 0.2, 0.15), (0.585, 0.25, 0.475))  # on the shelf, 3 cm beyond the bar's end


def off_centre_grasp():
    """The tool from above, 5 cm along the bar from its centre: not its own inverse."""
    grasp = np.diag([1.0, -1.0, -1.0, 1.0])
    grasp[0, 3] = 0.05
    return grasp


def test_an_off_centre_grasp_holds_the_bar_where_the_hand_has_it(shipped_panda):
    """The held bar is attached at the inverse of the grasp: beside the wall, not in it.

    Attached at the grasp itself, the bar would sit 10 cm further along x, 7 cm into the
    wall at the place (the grasp's translation flips; a grasp with no offset along the
    tool's x axis cannot tell the two apart).
    """
    clear(shipped_panda)
    try:
        assert apply(shipped_panda, box_object('table', *TABLE), box_object('shelf', *SHELF),
                     box_object('wall', *WALL), box_object('bar', BAR, BAR_AT)).success
        place = np.eye(4)
        place[:3, 3] = BAR_PLACE
        answer = shipped_panda.call('plan_pick_and_place', PlanPickAndPlace.Request(
            object_id='bar', grasps=[conv.matrix_to_pose(off_centre_grasp())],
            approach_distance=0.08, lift_distance=0.1, place=stamped(place, 'panda_link0'),
            open_gripper=gripper(OPEN), closed_gripper=gripper(CLOSED),
            supports=['table', 'shelf'], timeout=2.0), timeout=60.0)
        assert answer.success, answer.message
        stages = dict(zip(answer.stage_names, answer.stage_trajectories))
        holding = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0',
                              {'panda_finger_joint1': CLOSED})
        holding.attach('panda_hand_tcp', coal.Box(*BAR), np.linalg.inv(off_centre_grasp()))
        wall, table, shelf = box(*WALL), box(*TABLE), box(*SHELF)
        for name in ('lift', 'carry', 'place'):
            assert least(holding, stages[name], [wall]) >= CLEARANCE, name
        assert least(holding, stages['carry'], [table, shelf]) >= CLEARANCE
        at_place = tcp_pose(np.array(stages['place'].points[-1].positions))
        np.testing.assert_allclose((at_place @ np.linalg.inv(off_centre_grasp()))[:3, 3],
                                   BAR_PLACE, atol=1e-3)
    finally:
        clear(shipped_panda)


def test_the_grasps_are_tried_in_order_and_the_first_that_plans_is_used(scene):
    """A grasp from below the table cannot be reached; the next one, from above, is used."""
    from_below = grasp_in_part()
    from_below[:3, :3] = np.diag([1.0, 1.0, 1.0])  # tool z up: the hand under the part
    request = pick_request()
    request.grasps = [conv.matrix_to_pose(from_below), conv.matrix_to_pose(grasp_in_part())]
    answer = scene.call('plan_pick_and_place', request, timeout=60.0)
    assert answer.success, answer.message
    assert answer.grasp_index == 1 and 'grasps[1]' in answer.message
    approach = answer.stage_trajectories[1]
    at_grasp = tcp_pose(np.array(approach.points[-1].positions))
    np.testing.assert_allclose(at_grasp, box_pose(PART_AT) @ grasp_in_part(), atol=1e-3)


def test_when_no_grasp_plans_the_stage_of_the_furthest_is_named(scene):
    # Both grasps reach the part, but the place is out of reach: both fail at 'carry'.
    request = pick_request(PLACE_AT + [1.5, 0.0, 0.0])
    turned = grasp_in_part()
    turned[:3, :3] = turned[:3, :3] @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0],
                                                [0.0, 0.0, 1.0]])
    request.grasps = [conv.matrix_to_pose(grasp_in_part()), conv.matrix_to_pose(turned)]
    answer = scene.call('plan_pick_and_place', request, timeout=120.0)
    assert not answer.success and answer.failed_stage == 'carry', answer.message
    expected = "stage 'carry' (no grasp of 2 plans; grasps[0] got furthest)"
    assert answer.message.startswith(expected), answer.message


def box_pose(position):
    pose = np.eye(4)
    pose[:3, 3] = position
    return pose


class PickClient:
    """An rclpy action client of pick_and_place on a test client's node."""

    def __init__(self, client) -> None:
        """Create the action client and wait for the server."""
        self.action = action_client(client.node, PickAndPlace, 'pick_and_place',
                                    PickAndPlace.Goal())  # no object: aborted at once
        self.feedback = []

    def send(self, request: PlanPickAndPlace.Request):
        """Send the request's fields as a goal; return its handle once accepted."""
        goal = PickAndPlace.Goal(**{field: getattr(request, field) for field in
                                    PlanPickAndPlace.Request.get_fields_and_field_types()})
        handle = wait(self.action.send_goal_async(
            goal, feedback_callback=lambda f: self.feedback.append(f.feedback)))
        assert handle.accepted
        return handle


def test_the_action_reports_each_stage_as_it_is_planned(scene):
    picker = PickClient(scene)
    from_below = grasp_in_part()
    from_below[:3, :3] = np.eye(3)
    request = pick_request()
    request.grasps = [conv.matrix_to_pose(from_below), conv.matrix_to_pose(grasp_in_part())]
    outcome = wait(picker.send(request).get_result_async(), timeout=60.0)
    assert outcome.status == GoalStatus.STATUS_SUCCEEDED, outcome.result.message
    result = outcome.result
    assert result.success and result.grasp_index == 1
    stages = ['pre_grasp', 'approach', 'lift', 'carry', 'place', 'retreat']
    assert list(result.stage_names) == stages
    seen = [(f.grasp_index, f.stage_index, f.stage) for f in picker.feedback]
    # The grasp from below fails at its first stage; the next one plans all six, in order.
    assert seen == [(0, 0, 'pre_grasp')] + [(1, k, name) for k, name in enumerate(stages)]
    start = PANDA_HOME
    for msg in result.stage_trajectories:
        np.testing.assert_allclose(msg.points[0].positions, start, atol=1e-9)
        start = np.array(msg.points[-1].positions)


def test_a_cancel_stops_the_task_at_once(scene):
    """16 grasps that each fail at the carry (the place is out of reach), cancelled early.

    Without the cancel the task tries every grasp (feedback up to grasps[15]); with it, the
    task ends in the stage it is in, or at the next stage's start.
    """
    picker = PickClient(scene)
    request = pick_request(PLACE_AT + [1.5, 0.0, 0.0])
    request.grasps = [conv.matrix_to_pose(grasp_in_part())] * 16
    handle = picker.send(request)
    end = time.monotonic() + WAIT
    while not any(f.grasp_index == 1 for f in picker.feedback):
        assert time.monotonic() < end, f'no second grasp: {picker.feedback}'
        time.sleep(0.005)
    wait(handle.cancel_goal_async())
    outcome = wait(handle.get_result_async(), timeout=60.0)
    assert outcome.status == GoalStatus.STATUS_CANCELED, outcome.result.message
    assert not outcome.result.success
    assert outcome.result.message.endswith(': cancelled'), outcome.result.message
    assert max(f.grasp_index for f in picker.feedback) <= 2, picker.feedback


def test_the_approach_and_lift_go_the_directions_asked(scene):
    """Approach along (1, 0, 2) in the tool frame, lift along (0, 1, 2) in the base frame."""
    request = pick_request()
    request.approach_direction = Vector3(x=1.0, y=0.0, z=2.0)
    request.lift_direction = Vector3(x=0.0, y=1.0, z=2.0)
    answer = scene.call('plan_pick_and_place', request, timeout=60.0)
    assert answer.success, answer.message
    stages = dict(zip(answer.stage_names, answer.stage_trajectories))
    at_grasp = box_pose(PART_AT) @ grasp_in_part()
    approach = at_grasp[:3, :3] @ np.array([1.0, 0.0, 2.0]) / np.sqrt(5.0)
    lift = np.array([0.0, 1.0, 2.0]) / np.sqrt(5.0)
    expected = {  # (stage, first or last point): the tool point by yourdfpy's FK
        ('approach', 0): at_grasp[:3, 3] - 0.08 * approach,
        ('approach', -1): at_grasp[:3, 3],
        ('lift', -1): at_grasp[:3, 3] + 0.1 * lift,
        ('place', -1): PLACE_AT + (grasp_in_part()[:3, 3]),
        ('place', 0): PLACE_AT + grasp_in_part()[:3, 3] + 0.1 * lift,
        ('retreat', -1): PLACE_AT + grasp_in_part()[:3, 3] - 0.08 * approach}
    for (stage, k), point in expected.items():
        reached = tcp_pose(np.array(stages[stage].points[k].positions))[:3, 3]
        np.testing.assert_allclose(reached, point, atol=1e-3, err_msg=f'{stage}[{k}]')
