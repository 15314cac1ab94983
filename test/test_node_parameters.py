# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Params files and parameters as users give them: shipped files in namespaces, bounds fixed."""

from pathlib import Path

from dq_planner import load_chain
from dq_planner_interfaces.msg import PlannerErrorCode
from dq_planner_interfaces.srv import PlanToPose
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters
from ros_harness import NodeProcess, ROOT, stamped
from test_node import (assert_controller_contract, ik_request, panda_client, PANDA_HOME,
                       PANDA_JOINTS, PANDA_PARAMS, tcp_pose, UR5E_PARAMS)
import yaml


UR5E_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint')
UR5E_HOME = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])
# Every node.* bound that protects the robot, and one value beyond today's for each.
BOUNDS = {'node.max_joint_jump': 100.0, 'node.max_joint_state_age': 1000.0,
          'node.max_request_timeout': 3600.0, 'node.max_waypoints': 1000,
          'node.max_path_length': 1e6, 'node.max_trajectory_points': 10**7,
          'node.start_state_tolerance': 10.0, 'node.max_position_tolerance': 1000.0,
          'node.max_orientation_tolerance': 10.0, 'timing.default_acceleration_limit': 1e4,
          'node.max_collision_objects': 10**6, 'node.max_primitives': 10**6,
          # the collision bounds are weakened by lowering them, or turning them off
          'collision.safety_distance': 0.0, 'collision.padding': 0.05,
          'collision.self_collision': False, 'collision.sampled_pairs': 10}


def write_params(path: Path, key: str, parameters: dict) -> Path:
    path.write_text(yaml.safe_dump({key: {'ros__parameters': parameters}}))
    return path


def users_robot_params(tmp_path: Path, **changes) -> Path:
    """A params file as a user writes it for a robot of their own: no acceleration limits."""
    parameters = {'urdf_path': str(ROOT / 'urdf/panda.urdf'), 'base_link': 'panda_link0',
                  'tip_link': 'panda_hand_tcp', **changes}
    return write_params(tmp_path / 'my_robot.yaml', '/**', parameters)


@pytest.fixture(scope='module')
def ur5e_in_a_namespace(tmp_path_factory):
    """config/ur5e.yaml as shipped, the README's example: a UR5e in /right_arm."""
    node = NodeProcess(tmp_path_factory.mktemp('ur5e'), UR5E_PARAMS, namespace='/right_arm')
    yield node
    assert node.stop() == 0, node.output()


def test_a_shipped_params_file_works_in_a_namespace(ur5e_in_a_namespace, client_factory):
    client = client_factory('/right_arm')
    client.wait_ready()
    client.play_state(UR5E_JOINTS, UR5E_HOME)
    chain = load_chain(ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0')
    target = chain.forward_kinematics(UR5E_HOME + 0.1)
    response = client.call('compute_ik', ik_request(target, 'base_link'))
    assert response.success and tuple(response.solution.name) == UR5E_JOINTS
    plan = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(target, 'base_link')))
    assert plan.success, plan.message
    assert_controller_contract(plan.trajectory, UR5E_JOINTS, ROOT / 'urdf/ur5e.urdf')
    reached = chain.forward_kinematics(np.array(plan.trajectory.points[-1].positions))
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-4  # planner.position_tolerance
    assert np.allclose(reached[:3, :3], target[:3, :3], atol=2e-3)


def test_the_namespaced_ur5e_plans_around_a_box(ur5e_in_a_namespace, client_factory):
    from scene_geometry import ArmGeometry, box
    from test_node_collision import apply, box_object, clear, replayed_clearance
    client = client_factory('/right_arm')
    client.wait_ready()
    client.play_state(UR5E_JOINTS, UR5E_HOME)
    chain = load_chain(ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0')
    start = chain.forward_kinematics(UR5E_HOME)
    goal = start.copy()
    goal[1, 3] += 0.3
    centre = start[:3, 3] + (0.0, 0.15, 0.0)
    response = apply(client, box_object('post', (0.05, 0.05, 0.05), centre, 'base_link'))
    try:
        assert response.success, response.message
        plan = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, 'base_link')))
        assert plan.success, plan.message
        assert_controller_contract(plan.trajectory, UR5E_JOINTS, ROOT / 'urdf/ur5e.urdf')
        arm = ArmGeometry(ROOT / 'urdf/ur5e.urdf', 'base_link')
        obstacle = [box((0.05, 0.05, 0.05), centre)]
        clearance = replayed_clearance(arm, plan.trajectory, obstacle, UR5E_JOINTS)
        assert clearance > 0.0 and plan.screw_deviation > 0.03
    finally:
        clear(client)


def test_a_params_file_for_another_node_name_fails_naming_the_node(tmp_path):
    params = write_params(tmp_path / 'root_only.yaml', 'dq_planner',
                          yaml.safe_load(UR5E_PARAMS.read_text())['/**']['ros__parameters'])
    process = NodeProcess(tmp_path, params, namespace='/right_arm')
    assert process.wait_exit() == 1
    output = process.output()
    fatal = [line for line in output.splitlines() if 'FATAL' in line]
    assert len(fatal) == 1 and '/right_arm/dq_planner' in fatal[0], output


@pytest.fixture(scope='module')
def users_node(tmp_path_factory):
    """A node from a params file as a user writes it: no acceleration limits, two typos."""
    workdir = tmp_path_factory.mktemp('users')
    params = users_robot_params(workdir, **{'planner.max_linaer_step': 0.02,
                                            'completely_unknown': 1})
    node = NodeProcess(workdir, params, namespace='/mine')
    yield node
    assert node.stop() == 0, node.output()


def test_a_robot_without_acceleration_limits_plans_with_the_documented_default(
        users_node, client_factory):
    client = panda_client(client_factory, '/mine')
    goal = tcp_pose(PANDA_HOME)
    goal[:3, 3] += [0.05, 0.0, -0.05]
    response = client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal, '')))
    assert response.success, response.message
    assert_controller_contract(response.trajectory, PANDA_JOINTS, ROOT / 'urdf/panda.urdf',
                               accelerations=np.full(7, 5.0))
    lines = [line for line in users_node.output().splitlines()
             if 'acceleration_limits not set' in line]
    assert len(lines) == 1 and 'timing.default_acceleration_limit = 5.0' in lines[0]


@pytest.mark.parametrize('limits', [[1.0, 2.0], [15.0, 7.5, 10.0, 0.0, 15.0, 20.0, 20.0]])
def test_bad_acceleration_limits_stop_the_node_with_one_line(tmp_path, limits):
    process = NodeProcess(tmp_path, users_robot_params(tmp_path, acceleration_limits=limits))
    assert process.wait_exit() == 1
    fatal = [line for line in process.output().splitlines() if 'FATAL' in line]
    assert len(fatal) == 1 and 'acceleration_limits' in fatal[0], process.output()
    assert 'expected 7 positive numbers' in fatal[0]


def test_a_misspelt_parameter_is_reported_with_the_nearest_name(users_node, client_factory):
    client_factory('/mine').wait_ready()
    output = users_node.output()
    assert ('unknown parameter ignored: planner.max_linaer_step (did you mean '
            'planner.max_linear_step?)') in output
    assert 'unknown parameter ignored: completely_unknown' in output


@pytest.fixture
def client(shipped_panda):
    """The client of the shipped Panda node shared with test_node (conftest)."""
    return shipped_panda


def describe(client, name):
    request = DescribeParameters.Request(names=[name])
    return client.call('describe_parameters', request).descriptors[0]


def test_descriptors_carry_the_ranges_and_rclpy_enforces_them(client):
    beta = describe(client, 'planner.beta')
    assert beta.type == ParameterType.PARAMETER_DOUBLE
    assert (beta.floating_point_range[0].from_value, beta.floating_point_range[0].to_value) == \
        (0.0, 1.0)
    iterations = describe(client, 'ik.max_iterations')
    assert iterations.integer_range[0].from_value == 0
    assert describe(client, 'node.max_joint_jump').read_only
    result = client.set_parameters(planner__beta=2.0)[0]
    assert not result.successful and 'out of range' in result.reason
    assert client.get_parameter('planner.beta') == 1.0


def test_a_wrong_type_gets_the_same_reason_as_at_start_up(client, tmp_path):
    wrong = ParameterMsg(name='planner.beta', value=ParameterValue(
        type=ParameterType.PARAMETER_INTEGER, integer_value=1))
    result = client.set_raw_parameter(wrong)[0]
    assert not result.successful
    assert 'expected a floating-point number (write 1.0, not 1)' in result.reason
    assert client.get_parameter('planner.beta') == 1.0
    assert describe(client, 'planner.beta').type == ParameterType.PARAMETER_DOUBLE
    process = NodeProcess(tmp_path, PANDA_PARAMS, {'planner.beta': 1})
    assert process.wait_exit() == 1
    assert 'expected a floating-point number (write 1.0, not 1)' in process.output()


@pytest.mark.parametrize('name', sorted(BOUNDS))
def test_no_client_can_raise_a_safety_bound(client, name):
    old = client.get_parameter(name)
    result = client.set_parameters(**{name.replace('.', '__'): BOUNDS[name]})[0]
    assert not result.successful and 'read-only' in result.reason
    assert client.get_parameter(name) == old


def test_acceleration_limits_are_read_only(client):
    result = client.set_parameters(acceleration_limits=[100.0] * 7)[0]
    assert not result.successful and 'read-only' in result.reason


def test_client_tolerances_are_capped_and_the_response_says_so(client):
    goal = tcp_pose(PANDA_HOME)
    goal[:3, 3] += [0.0, 0.0, 5.0]  # 5 m above the arm: out of reach
    response = client.call('compute_ik', ik_request(goal, position_tolerance=1000.0,
                                                    orientation_tolerance=1000.0))
    assert not response.success and response.error_code.val == PlannerErrorCode.NO_IK_SOLUTION
    assert 'capped to node.max_position_tolerance 0.001' in response.message
    reached = tcp_pose(np.array(response.solution.position))
    assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) > 1.0
    loose = tcp_pose(PANDA_HOME + 0.1)
    loose[:3, 3] += [0.0005, 0.0, 0.0]
    response = client.call('compute_ik', ik_request(loose, position_tolerance=0.01))
    assert response.success and response.position_error <= 1e-3
    for name, value in (('ik__position_tolerance', 1.0), ('planner__orientation_tolerance', 1.0)):
        result = client.set_parameters(**{name: value})[0]
        assert not result.successful and 'node.max_' in result.reason
