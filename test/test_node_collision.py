# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Collision avoidance through the node over real DDS, judged by the tests' own coal model.

Each clearance asserted here is computed by :mod:`scene_geometry` from the URDF and
yourdfpy's FK, along the trajectory as joint_trajectory_controller replays it.
"""

import math
import time

import coal
from conftest import URDF_DIR
from controller_replay import replay
from dq_planner.ros import conversions as conv
from dq_planner_interfaces.msg import AllowedContact, CollisionObject, Motion, PlannerErrorCode
from dq_planner_interfaces.srv import (ApplyPlanningScene, GetPlanningScene, PlanCartesianPath,
                                       PlanToPose)
from geometry_msgs.msg import Pose, PoseStamped
import numpy as np
import pytest
from ros_harness import stamped
from scene_geometry import ArmGeometry, box
from scipy.spatial.transform import Rotation
from shape_msgs.msg import SolidPrimitive
from test_node import (assert_controller_contract, ik_request, PANDA_HOME, PANDA_JOINTS,
                       tcp_pose)
from visualization_msgs.msg import Marker


# The box of these tests: across the straight path of the TCP from home to 40 cm along +y.
BOX_SIZE = (0.1, 0.05, 0.1)
GOAL_OFFSET = np.array([0.0, 0.4, 0.0])
BOX_OFFSET = np.array([0.0, 0.2, 0.03])


@pytest.fixture(scope='module')
def arm():
    """The tests' own model of the shipped Panda's collision geometry."""
    return ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')


@pytest.fixture
def panda(shipped_panda):
    """The shared Panda node's client, its scene emptied before and after the test."""
    clear(shipped_panda)
    yield shipped_panda
    clear(shipped_panda)


def clear(client):
    response = client.call('apply_planning_scene', ApplyPlanningScene.Request(replace=True))
    assert response.success and list(response.object_ids) == [], response.message


def box_object(object_id, size, position, frame='panda_link0', **fields):
    """A CollisionObject holding one box of full side lengths ``size`` at ``position``."""
    obj = CollisionObject(id=object_id, primitives=[SolidPrimitive(
        type=SolidPrimitive.BOX, dimensions=list(size))], primitive_poses=[Pose()], **fields)
    obj.header.frame_id = frame
    obj.pose.position.x, obj.pose.position.y, obj.pose.position.z = (float(v) for v in position)
    obj.pose.orientation.w = 1.0
    return obj


def ball_object(object_id, radius, position):
    """A CollisionObject holding one sphere of ``radius`` at ``position`` (base frame)."""
    obj = CollisionObject(id=object_id, primitives=[SolidPrimitive(
        type=SolidPrimitive.SPHERE, dimensions=[radius])], primitive_poses=[Pose()])
    obj.header.frame_id = 'panda_link0'
    obj.pose.position.x, obj.pose.position.y, obj.pose.position.z = (float(v) for v in position)
    obj.pose.orientation.w = 1.0
    return obj


def apply(client, *objects, replace=False):
    return client.call('apply_planning_scene', ApplyPlanningScene.Request(
        collision_objects=list(objects), replace=replace))


def replayed_clearance(arm, msg, obstacles, joints=PANDA_JOINTS):
    """Smallest clearance [m] along the trajectory as the controller interpolates it."""
    run = replay(msg, samples_per_segment=8)
    return min(arm.clearance(joints, q, obstacles) for q in run.q)


def home_tcp():
    return tcp_pose(PANDA_HOME)


def test_a_goal_behind_a_box_is_reached_around_it(panda, arm):
    start = home_tcp()
    centre = start[:3, 3] + BOX_OFFSET
    response = apply(panda, box_object('shelf', BOX_SIZE, centre))
    assert response.success and list(response.object_ids) == ['shelf'], response.message
    obstacle = [box(BOX_SIZE, centre)]
    goal = start.copy()
    goal[:3, 3] += GOAL_OFFSET
    # The straight screw of the TCP runs through the box: the test's own geometry says so.
    assert any(np.all(np.abs(start[:3, 3] + s * GOAL_OFFSET - centre) < np.array(BOX_SIZE) / 2)
               for s in np.linspace(0.0, 1.0, 50))
    before = len(panda.trajectories)
    panda.goal_pub.publish(stamped(goal, 'panda_link0'))
    msg = panda.wait_trajectory(before + 1)
    assert_controller_contract(msg, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
    end = tcp_pose(np.array(msg.points[-1].positions))
    assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-4
    assert replayed_clearance(arm, msg, obstacle) > 0.0
    planned = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, 'panda_link0'),
                                                            timeout=2.0))
    assert planned.success, planned.message
    assert replayed_clearance(arm, planned.trajectory, obstacle) > 0.0
    assert planned.screw_deviation > 0.05  # it went around the box, and says so
    assert planned.motion.val == Motion.JOINT  # joint space before the damped screw


def test_the_scene_is_read_back_and_shown_in_rviz(panda):
    centre = (0.5, -0.3, 0.2)
    assert apply(panda, box_object('crate', (0.2, 0.3, 0.4), centre)).success
    scene = panda.call('get_planning_scene', GetPlanningScene.Request())
    [crate] = scene.collision_objects
    assert crate.id == 'crate' and crate.header.frame_id == 'panda_link0'
    assert np.allclose([crate.pose.position.x, crate.pose.position.y, crate.pose.position.z],
                       centre)
    assert list(crate.primitives[0].dimensions) == pytest.approx([0.2, 0.3, 0.4])
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        shown = [m for a in panda.markers for m in a.markers if m.action == Marker.ADD]
        if any(m.text == 'crate' for m in shown[-1:]):
            break
        time.sleep(0.05)
    marker = shown[-1]
    assert marker.type == Marker.CUBE and marker.header.frame_id == 'panda_link0'
    assert (marker.scale.x, marker.scale.y, marker.scale.z) == pytest.approx((0.2, 0.3, 0.4))


def test_the_collision_object_topic_applies_like_the_service(panda):
    panda.object_pub.publish(box_object('bin', (0.1, 0.1, 0.1), (0.4, 0.4, 0.1)))
    deadline = time.monotonic() + 5.0
    ids = []
    while time.monotonic() < deadline and ids != ['bin']:
        ids = [o.id for o in panda.call('get_planning_scene',
                                        GetPlanningScene.Request()).collision_objects]
        time.sleep(0.05)
    assert ids == ['bin']
    remove = CollisionObject(id='', operation=CollisionObject.REMOVE)
    panda.object_pub.publish(remove)
    while time.monotonic() < deadline + 5.0 and ids:
        ids = [o.id for o in panda.call('get_planning_scene',
                                        GetPlanningScene.Request()).collision_objects]
        time.sleep(0.05)
    assert ids == []


@pytest.mark.parametrize('change, field', [
    (lambda o: o.primitives[0].dimensions.__setitem__(0, math.nan), 'dimensions'),
    (lambda o: o.primitives[0].dimensions.__setitem__(1, -0.1), 'dimensions'),
    (lambda o: setattr(o.primitives[0], 'type', SolidPrimitive.CONE), 'CONE is not supported'),
    (lambda o: o.primitive_poses.clear(), 'primitive_poses'),
    (lambda o: setattr(o.header, 'frame_id', 'no_such_link'), 'no_such_link'),
    (lambda o: setattr(o.pose.orientation, 'w', 0.0), 'quaternion'),
    (lambda o: setattr(o, 'operation', bytes([7])), 'operation'),
])
def test_a_bad_object_is_refused_and_nothing_of_the_request_applied(panda, change, field):
    assert apply(panda, box_object('kept', (0.1, 0.1, 0.1), (0.5, 0.5, 0.5))).success
    bad = box_object('bad', (0.1, 0.1, 0.1), (0.5, -0.5, 0.5))
    change(bad)
    response = apply(panda, box_object('good', (0.1, 0.1, 0.1), (0.6, 0.0, 0.5)), bad,
                     replace=True)
    assert not response.success and field in response.message, response.message
    assert response.error_code.val in (PlannerErrorCode.INVALID_REQUEST,
                                       PlannerErrorCode.FRAME_TRANSFORM_FAILURE)
    assert list(response.object_ids) == ['kept']


def test_more_objects_than_the_cap_are_refused(panda):
    # 64 objects at most per request (the interface's bound), so in two requests
    objects = [box_object(f'b{i}', (0.01, 0.01, 0.01), (1.0, 0.0, 0.02 * i)) for i in range(65)]
    assert apply(panda, *objects[:40]).success
    response = apply(panda, *objects[40:])
    assert not response.success and 'node.max_collision_objects' in response.message
    assert len(response.object_ids) == 40  # all or nothing: the second request left nothing


def test_a_start_in_collision_is_refused(panda):
    assert apply(panda, box_object('wall', (0.05, 0.05, 0.05), home_tcp()[:3, 3])).success
    goal = home_tcp()
    goal[0, 3] += 0.05
    response = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, '')))
    assert response.error_code.val == PlannerErrorCode.START_STATE_IN_COLLISION
    assert "'wall'" in response.message, response.message


def test_a_start_in_self_collision_is_refused_naming_the_links(panda):
    folded = np.array([0.0, 0.3, 0.0, -3.0, 0.0, 0.3, 0.0])  # elbow shut: hand on upper arm
    start = conv.joint_state(PANDA_JOINTS, folded)
    response = panda.call('plan_to_pose', PlanToPose.Request(
        goal=stamped(home_tcp(), ''), start_state=start))
    assert response.error_code.val == PlannerErrorCode.START_STATE_IN_COLLISION
    assert 'start_state is in collision: panda_' in response.message, response.message


def test_ik_rejects_colliding_solutions_and_names_the_pair(panda, arm):
    target = home_tcp()
    target[:3, 3] += [0.1, 0.0, -0.1]
    # A ball round the target's TCP: every solution puts the fingers in it.
    assert apply(panda, ball_object('ball', 0.03, target[:3, 3])).success
    response = panda.call('compute_ik', ik_request(target))
    assert response.error_code.val == PlannerErrorCode.GOAL_IN_COLLISION, response.message
    assert "'ball'" in response.message
    blind = panda.call('compute_ik', ik_request(target, avoid_collisions=False))
    assert blind.success, blind.message
    # A box beside the arm at home leaves solutions that clear it: the one returned does.
    clear(panda)
    centre = target[:3, 3] + [0.0, 0.25, 0.0]
    assert apply(panda, box_object('post', (0.1, 0.1, 0.6), centre)).success
    response = panda.call('compute_ik', ik_request(target))
    assert response.success, response.message
    q = np.array(response.solution.position)
    assert arm.clearance(PANDA_JOINTS, q, [box((0.1, 0.1, 0.6), centre)]) > 0.0


def test_a_plan_to_a_goal_inside_an_object_is_goal_in_collision(panda):
    target = home_tcp()
    target[:3, 3] += [0.1, 0.0, -0.1]
    assert apply(panda, ball_object('ball', 0.03, target[:3, 3])).success
    response = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(target, ''),
                                                             timeout=2.0))
    assert response.error_code.val == PlannerErrorCode.GOAL_IN_COLLISION, response.message
    assert "'ball'" in response.message
    # Found out before planning (issue 22: the screw ran half the budget first) and said
    # first. Bug tried: the IK probe before the screw removed (the message then begins
    # with the screw's stall).
    assert response.message.startswith('the goal is in collision'), response.message
    assert 'no motion was planned' in response.message


def test_a_cartesian_path_stops_before_a_collision(panda, arm):
    start = home_tcp()
    centre = start[:3, 3] + BOX_OFFSET
    assert apply(panda, box_object('shelf', BOX_SIZE, centre)).success
    goal = start.copy()
    goal[:3, 3] += GOAL_OFFSET
    response = panda.call('plan_cartesian_path', PlanCartesianPath.Request(
        waypoints=[stamped(goal, 'panda_link0')], timeout=2.0))
    assert response.error_code.val == PlannerErrorCode.PARTIAL_PATH, response.message
    assert 0.0 < response.fraction < 0.5 and 'collision' in response.message
    assert response.stop_reason == PlanCartesianPath.Response.COLLISION
    assert "'shelf'" in response.message
    assert replayed_clearance(arm, response.trajectory, [box(BOX_SIZE, centre)]) > 0.0


def test_an_attached_object_moves_with_the_hand_and_is_kept_clear(panda, arm):
    start = home_tcp()
    # A 10 cm bar held below the hand, touching the fingers.
    bar = box_object('bar', (0.02, 0.02, 0.1), (0.0, 0.0, 0.05), frame='panda_hand_tcp',
                     attach_link='panda_hand', touch_links=['panda_hand'])
    table_centre = start[:3, 3] + [0.0, 0.0, -0.17]
    table = box_object('table', (0.6, 0.6, 0.04), table_centre)
    response = apply(panda, bar, table)
    assert response.success, response.message
    [held] = [o for o in panda.call('get_planning_scene', GetPlanningScene.Request())
              .collision_objects if o.id == 'bar']
    assert held.header.frame_id == 'panda_hand' and held.attach_link == 'panda_hand'
    # Down 10 cm: the bar would go 2 cm into the table, so the hand stops short of the goal.
    goal = start.copy()
    goal[2, 3] -= 0.1
    response = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, ''),
                                                             timeout=1.0))
    assert not response.success and "'bar'" in response.message, response.message


def test_a_screw_the_contract_refuses_falls_back_to_joint_space(panda, arm):
    # Issue 21's reproduction: with collision.influence_distance 0.006 the screw detour
    # passes the straight-segment check but its timed cubic cuts the box by 0.15 mm; the
    # contract refused it (UNSAFE_TRAJECTORY) and the fallback was never tried. Bug tried:
    # the core's contract check of the timed screw removed (the answer is UNSAFE again).
    ready = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    xyzw = np.array([-0.365479, 0.079586, -0.239075, 0.896066])
    centre = np.array([0.283588, 0.234531, 0.640909])
    plate = box_object('plate', (0.15, 0.25, 0.02), centre)
    o = plate.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in xyzw / np.linalg.norm(xyzw))
    goal = PoseStamped()
    goal.header.frame_id = 'panda_link0'
    goal.pose.position.x, goal.pose.position.y, goal.pose.position.z = 0.460408, 0.310865, 0.842214
    q = goal.pose.orientation
    q.x, q.y, q.z, q.w = 0.919826, -0.140399, 0.361758, -0.05778
    assert apply(panda, plate).success
    panda.play_state(PANDA_JOINTS, ready)
    assert all(r.successful for r in panda.set_parameters(collision__influence_distance=0.006))
    try:
        answer = panda.call('plan_to_pose', PlanToPose.Request(goal=goal, timeout=2.0))
    finally:
        panda.set_parameters(collision__influence_distance=0.05)
        panda.play_state(PANDA_JOINTS, PANDA_HOME)
    assert answer.success, answer.message
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(xyzw).as_matrix()
    pose[:3, 3] = centre
    obstacle = [(coal.Box(0.15, 0.25, 0.02), pose)]
    assert replayed_clearance(arm, answer.trajectory, obstacle) > 0.0


# Scenes where the screw detour runs close along an obstacle, found by a seeded search
# (on the shipped Panda from home) in which the timed cubic of the old code came closer
# than the 5 mm safety distance less its 0.5 mm tolerance between points (3.7-4.4 mm by the
# project's own model). Objects: (id, shape, dimensions as SolidPrimitive, centre in
# panda_link0, orientation wxyz); the goal: TCP position and xyzw; collision settings.
ADVERSARIAL = {
    'narrow gap': {
        'objects': [('wall0', 'box', (0.1, 0.1, 0.3), (0.310603, -0.135765, 0.408442),
                     None),
                    ('wall1', 'box', (0.1, 0.1, 0.3), (0.308274, 0.137649, 0.408442), None)],
        'goal': ((0.204146, -0.002396, 0.350863), (0.998724, -0.007292, 0.049978, -0.000365)),
        'influence': 0.05},
    'gap, small influence distance': {
        'objects': [('wall0', 'box', (0.1, 0.1, 0.3), (0.273691, -0.090616, 0.522555),
                     None),
                    ('wall1', 'box', (0.1, 0.1, 0.3), (0.360282, 0.194251, 0.522555), None)],
        'goal': ((0.150095, 0.101931, 0.524665), (0.975288, -0.163862, 0.144612, 0.032395)),
        'influence': 0.02},
    'tilted post': {
        'objects': [('post', 'cylinder', (0.4, 0.02), (0.306725, -0.100844, 0.492438),
                     (0.308331, -0.014983, -0.029072, 0.950717))],
        'goal': ((0.111782, -0.197671, 0.477213), (0.998724, -0.007292, 0.049978, -0.000365)),
        'influence': 0.05},
    'wall moved in beside the arm': {
        'objects': [('moved', 'box', (0.5, 0.05, 0.3), (0.398218, -0.190699, 0.404245),
                     None)],
        'goal': ((0.492341, -0.378081, 0.31745), (0.998724, -0.007292, 0.049978, -0.000365)),
        'influence': 0.02, 'moved_from': (0.398218, -0.190699, 1.5)},
}


def primitive_object(object_id, shape, dimensions, centre, wxyz=None, operation=None):
    """A CollisionObject of one box or cylinder at ``centre`` (panda_link0), turned by wxyz."""
    kind = {'box': SolidPrimitive.BOX, 'cylinder': SolidPrimitive.CYLINDER}[shape]
    obj = CollisionObject(id=object_id, primitives=[SolidPrimitive(
        type=kind, dimensions=list(dimensions))], primitive_poses=[Pose()])
    if operation is not None:
        obj.operation = operation
    obj.header.frame_id = 'panda_link0'
    obj.pose.position.x, obj.pose.position.y, obj.pose.position.z = (float(v) for v in centre)
    w, x, y, z = (1.0, 0.0, 0.0, 0.0) if wxyz is None else np.array(wxyz) / np.linalg.norm(wxyz)
    o = obj.pose.orientation
    o.w, o.x, o.y, o.z = float(w), float(x), float(y), float(z)
    return obj


def obstacle_of(shape, dimensions, centre, wxyz=None):
    """The test's own coal shape and 4x4 pose of a primitive_object."""
    pose = np.eye(4)
    if wxyz is not None:
        w, x, y, z = wxyz
        pose[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    pose[:3, 3] = centre
    shape = (coal.Box(*dimensions) if shape == 'box'
             else coal.Cylinder(dimensions[1], dimensions[0]))  # (height, radius)
    return shape, pose


@pytest.mark.parametrize('name', list(ADVERSARIAL))
def test_adversarial_scenes_keep_the_safety_distance_along_the_replay(panda, arm, name):
    # The published trajectory keeps collision.safety_distance (5 mm) along the
    # controller's cubic, by the test's own model (the planners keep 0.5 mm more at their
    # points). Bugs tried:
    # the core's timing without the rests (plain time_parametrize) and the contract's
    # clearance set to 0 (3.7-4.4 mm: fails); the loop's step halving removed (fails).
    spec = ADVERSARIAL[name]
    objects = [primitive_object(*o) for o in spec['objects']]
    if 'moved_from' in spec:  # added away from the arm, then MOVEd in beside it
        oid, shape, dims, centre, wxyz = spec['objects'][0]
        assert apply(panda, primitive_object(oid, shape, dims, spec['moved_from'])).success
        objects = [primitive_object(oid, shape, dims, centre, wxyz, CollisionObject.MOVE)]
    response = apply(panda, *objects)
    assert response.success, response.message
    obstacles = [obstacle_of(*o[1:]) for o in spec['objects']]
    goal = np.eye(4)
    goal[:3, 3] = spec['goal'][0]
    goal[:3, :3] = Rotation.from_quat(spec['goal'][1]).as_matrix()
    assert all(r.successful for r in panda.set_parameters(
        collision__influence_distance=spec['influence']))
    try:
        before = len(panda.trajectories)
        panda.goal_pub.publish(stamped(goal, 'panda_link0'))
        published = panda.wait_trajectory(before + 1)
        answer = panda.call('plan_to_pose', PlanToPose.Request(
            goal=stamped(goal, 'panda_link0'), timeout=2.0))
    finally:
        panda.set_parameters(collision__influence_distance=0.05)
    assert answer.success, answer.message
    floor = 0.005
    for msg in (published, answer.trajectory):
        assert_controller_contract(msg, PANDA_JOINTS, URDF_DIR / 'panda.urdf')
        end = tcp_pose(np.array(msg.points[-1].positions))
        assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-3
        clearance = replayed_clearance(arm, msg, obstacles)
        assert clearance >= floor - 2e-5, f'{name}: {clearance * 1e3:.3f} mm'


def test_a_held_part_is_carried_over_a_box_the_hand_alone_would_pass(panda):
    # A 10 cm bar held below the hand; a table 5 cm under the bar and, between start and
    # goal, a block the hand clears but the bar would sweep through. Judged along the
    # replay by the tests' own model with the bar on panda_hand. Bug tried: attached
    # objects frozen in the world at their start pose (the bar crosses the block: fails).
    start = home_tcp()
    bar_size, bar_in_tcp = (0.02, 0.02, 0.1), np.array([0.0, 0.0, 0.05])
    bar = box_object('bar', bar_size, bar_in_tcp, frame='panda_hand_tcp',
                     attach_link='panda_hand', touch_links=['panda_hand'])
    table_centre = start[:3, 3] + [0.0, 0.15, -0.17]
    block_size, block_centre = (0.12, 0.06, 0.1), start[:3, 3] + [0.0, 0.15, -0.1]
    response = apply(panda, bar, box_object('table', (0.6, 0.8, 0.04), table_centre),
                     box_object('block', block_size, block_centre))
    assert response.success, response.message
    goal = start.copy()
    goal[1, 3] += 0.3
    answer = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, 'panda_link0'),
                                                           timeout=3.0))
    assert answer.success, answer.message
    model = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    hand_from_tcp = np.array(model.robot.get_transform('panda_hand_tcp', 'panda_hand'))
    tcp_from_bar = np.eye(4)
    tcp_from_bar[:3, 3] = bar_in_tcp
    model.attach('panda_hand', coal.Box(*bar_size), hand_from_tcp @ tcp_from_bar)
    obstacles = [box((0.6, 0.8, 0.04), table_centre), box(block_size, block_centre)]
    floor = 0.005
    assert replayed_clearance(model, answer.trajectory, obstacles) >= floor - 2e-5
    # The scene is what it says: the straight TCP line passes over the block, the bar's
    # lower end (10 cm under the TCP) below the block's top.
    top = block_centre[2] + block_size[2] / 2
    line = [start[:3, 3] + s * (goal[:3, 3] - start[:3, 3]) for s in np.linspace(0, 1, 21)]
    over = [p for p in line if abs(p[1] - block_centre[1]) < block_size[1] / 2]
    assert over and all(p[2] > top + 0.03 and p[2] - 0.1 < top - 0.02 for p in over)


def test_the_fingers_are_where_the_robot_state_says_and_a_cube_fits_between(panda):
    # Issue 22 (a hand that can grasp). Bug tried: the node not passing the joints outside
    # the chain (the fingers stay shut: GOAL_IN_COLLISION for the open hand).
    goal = home_tcp()
    goal[:3, 3] += [0.1, 0.0, -0.1]
    size = (0.02, 0.02, 0.02)
    assert apply(panda, box_object('cube', size, goal[:3, 3])).success
    fingers = ('panda_finger_joint1', 'panda_finger_joint2')
    open_arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0', {fingers[0]: 0.04})
    request = PlanToPose.Request(goal=stamped(goal, ''), timeout=2.0)
    try:
        panda.play_state(PANDA_JOINTS + fingers, np.append(PANDA_HOME, [0.04, 0.04]))
        answer = panda.call('plan_to_pose', request)
        assert answer.success, answer.message
        assert replayed_clearance(open_arm, answer.trajectory,
                                  [box(size, goal[:3, 3])]) >= 0.005 - 1e-6
        panda.play_state(PANDA_JOINTS + fingers, np.append(PANDA_HOME, [0.0, 0.0]))
        shut = panda.call('plan_to_pose', request)
        assert shut.error_code.val == PlannerErrorCode.GOAL_IN_COLLISION, shut.message
        assert 'finger' in shut.message and "'cube'" in shut.message, shut.message
        request.start_state = conv.joint_state(PANDA_JOINTS + fingers,
                                               np.append(PANDA_HOME, [0.04, 0.04]))
        answer = panda.call('plan_to_pose', request)
        assert answer.success, answer.message
    finally:  # the fingers shut (zero, the default) for the module's other tests
        panda.play_state(PANDA_JOINTS + fingers, np.append(PANDA_HOME, [0.0, 0.0]))
        panda.play_state(PANDA_JOINTS, PANDA_HOME)


def fingers_allowed(object_id):
    return [AllowedContact(first=object_id, second=f'panda_{side}finger')
            for side in ('left', 'right')]


def test_allowed_contacts_let_the_shut_fingers_close_on_a_cube_for_that_request_only(
        panda, arm):
    # Issue 23. Bug tried: the allowance ignored (GOAL_IN_COLLISION with it). The request
    # after it must be refused again: the allowance belongs to its request.
    goal = home_tcp()
    goal[:3, 3] += [0.1, 0.0, -0.1]
    size = (0.03, 0.03, 0.03)
    block = (0.2, 0.2, 0.03)  # under the cube, 1.5 cm below the fingertips: kept clear
    block_at = goal[:3, 3] + [0.0, 0.0, -0.04]
    assert apply(panda, box_object('cube', size, goal[:3, 3]),
                 box_object('block', block, block_at)).success
    request = PlanToPose.Request(goal=stamped(goal, ''), timeout=2.0)
    refused = panda.call('plan_to_pose', request)
    assert refused.error_code.val == PlannerErrorCode.GOAL_IN_COLLISION, refused.message
    request.allowed_contacts = fingers_allowed('cube')
    answer = panda.call('plan_to_pose', request)
    assert answer.success, answer.message
    fingers = ('panda_leftfinger', 'panda_rightfinger')
    assert replayed_clearance(arm, answer.trajectory, [box(size, goal[:3, 3])],
                              ) < 0.0  # the fingers do touch the cube (the tests' model)
    others = [box(size, goal[:3, 3]), box(block, block_at)]
    run = replay(answer.trajectory, samples_per_segment=8)
    assert min(arm.clearance(PANDA_JOINTS, q, others, exclude=fingers)
               for q in run.q) >= 0.005 - 1e-6  # every other link keeps its distance
    assert min(arm.clearance(PANDA_JOINTS, q, [box(block, block_at)])
               for q in run.q) >= 0.005 - 1e-6  # and the fingers keep it from the block
    again = panda.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, ''), timeout=2.0))
    assert again.error_code.val == PlannerErrorCode.GOAL_IN_COLLISION, again.message
    path = panda.call('plan_cartesian_path', PlanCartesianPath.Request(
        waypoints=[stamped(goal, '')], timeout=2.0, allowed_contacts=fingers_allowed('cube')))
    assert path.success and path.fraction == 1.0, path.message


@pytest.mark.parametrize('first, second, field', [
    ('cube', 'no_such_link', 'allowed_contacts[0].second'),
    ('panda_hand', 'panda_link3', 'allowed_contacts[0]'),
    ('x' * 300, 'panda_hand', 'allowed_contacts[0].first'),
])
def test_a_bad_allowed_contact_is_refused_naming_the_field(panda, first, second, field):
    assert apply(panda, box_object('cube', (0.03, 0.03, 0.03), home_tcp()[:3, 3] + 0.3)).success
    answer = panda.call('plan_to_pose', PlanToPose.Request(
        goal=stamped(home_tcp(), ''), allowed_contacts=[AllowedContact(first=first,
                                                                       second=second)]))
    assert answer.error_code.val == PlannerErrorCode.INVALID_REQUEST, answer.message
    assert field in answer.message and len(answer.message) < 400, answer.message
