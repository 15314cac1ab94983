# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cartesian path following: along the screws, partial paths, deviation and jumps.

Tip positions are judged by yourdfpy's FK, between path points too (the joint path
interpolated as a controller moving straight in joint space would).
"""

from conftest import ARMS
from dq_planner import DualQuaternion, PlannerConfig
from dq_planner.cartesian import plan_cartesian_path, StopReason
from dq_planner.ik import solve_ik
from dq_planner.sclerp import screw_deviation
import numpy as np
import pinocchio as pin
import pytest
from test_robot import yourdfpy_pose


def square(panda, side=0.1):
    start = panda.forward_kinematics(panda.center)
    corners = []
    for offset in ([side, 0, 0], [side, side, 0], [0, side, 0], [0, 0, 0]):
        pose = start.copy()
        pose[:3, 3] += offset
        corners.append(pose)
    return corners


def test_a_square_is_followed_within_the_path_tolerance(panda):
    corners = square(panda)
    result = plan_cartesian_path(panda, panda.center, corners)
    assert result.fraction == 1.0 and result.plan.success, result.message
    assert result.stop_reason is StopReason.COMPLETED
    tolerance = PlannerConfig().path_position_tolerance
    assert tolerance <= 1e-3  # sub-millimetre by default
    assert result.max_position_deviation <= tolerance
    path = result.plan.path
    assert np.all(path >= panda.lower) and np.all(path <= panda.upper)
    # every tip position, at the points and between them, lies on the square's edges
    urdf, base, tip = ARMS['panda']
    between = [a + (b - a) * t for a, b in zip(path[:-1], path[1:]) for t in (0.25, 0.5, 0.75)]
    starts = [panda.forward_kinematics(panda.center)] + corners[:-1]
    edges = [(a[:3, 3], b[:3, 3]) for a, b in zip(starts, corners)]
    worst = max(min(_distance_to_segment(yourdfpy_pose(urdf, panda.joint_names, q, base,
                                                       tip)[:3, 3], a, b) for a, b in edges)
                for q in list(path) + between)
    assert worst <= tolerance
    # and the path ends at the last corner
    end = yourdfpy_pose(urdf, panda.joint_names, path[-1], base, tip)[:3, 3]
    assert np.linalg.norm(end - corners[-1][:3, 3]) < PlannerConfig().position_tolerance


def _distance_to_segment(point, a, b):
    t = np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * (b - a))))


def test_an_unreachable_waypoint_returns_the_part_that_can_be_followed(panda):
    corners = square(panda)
    far = corners[0].copy()
    far[:3, 3] += [1.0, 0, 0]
    result = plan_cartesian_path(panda, panda.center, [corners[0], far])
    assert not result.plan.success and 0.5 <= result.fraction < 1.0
    assert 'segment 1' in result.message and result.stop_reason is StopReason.UNREACHABLE
    assert result.max_position_deviation <= PlannerConfig().path_position_tolerance
    end = panda.forward_kinematics(result.plan.path[-1])
    assert end[0, 3] > corners[0][0, 3]  # it went part of the way towards the far waypoint


def test_a_tighter_tolerance_is_met_by_tracking_and_an_impossible_one_stops(panda):
    corners = square(panda, 0.1)
    default = plan_cartesian_path(panda, panda.center, corners)
    tight = plan_cartesian_path(panda, panda.center, corners,
                                PlannerConfig(path_position_tolerance=2e-5,
                                              path_orientation_tolerance=2e-4))
    assert default.fraction == tight.fraction == 1.0, tight.message
    assert tight.max_position_deviation <= 2e-5 < default.max_position_deviation
    assert len(tight.plan.path) > len(default.plan.path)  # shorter steps where needed
    impossible = plan_cartesian_path(panda, panda.center, corners,
                                     PlannerConfig(path_position_tolerance=1e-10))
    assert impossible.fraction < 1.0
    assert impossible.stop_reason in (StopReason.PATH_DEVIATION, StopReason.UNREACHABLE)


def test_a_line_is_followed_from_branches_far_from_mid_range(panda):
    # test_node_pick_place's place line: 10 cm down (0, -1, -2) / sqrt(5) onto the shelf,
    # from the IK branches of its start that random seeds find. Far from mid-range the
    # posture pull is strong; a pull that did not shrink with the step left the path
    # between two points however close (63 of 118 branches stopped so, most at 0 %).
    end = np.diag([1.0, -1.0, -1.0, 1.0])
    end[:3, 3] = (0.5, 0.25, 0.44)
    start = end.copy()
    start[:3, 3] += 0.1 * np.array([0.0, 1.0, 2.0]) / np.sqrt(5.0)
    rng = np.random.default_rng(0)
    branches = []
    while len(branches) < 24:
        ik = solve_ik(panda, start, panda.random_configuration(rng, 1)[0], timeout=0.05)
        if ik.success and all(np.abs(ik.q - q).max() > 1e-2 for q in branches):
            branches.append(ik.q)
    urdf, base, tip = ARMS['panda']
    tolerance = PlannerConfig().path_position_tolerance
    followed = 0
    for q in branches:
        result = plan_cartesian_path(panda, q, [end])
        assert result.stop_reason in (StopReason.COMPLETED, StopReason.UNREACHABLE), (
            result.message)  # joint limits end some branches; leaving the path none
        if result.fraction < 1.0:
            assert 'joints at their limits' in result.message, result.message
            continue
        followed += 1
        path = result.plan.path
        between = [a + (b - a) * t for a, b in zip(path[:-1], path[1:]) for t in (0.25, 0.5, 0.75)]
        worst = max(_distance_to_segment(yourdfpy_pose(urdf, panda.joint_names, x, base,
                                                       tip)[:3, 3], start[:3, 3], end[:3, 3])
                    for x in between)
        assert worst <= tolerance
    assert followed >= 0.75 * len(branches)


def test_screw_deviation_against_pinocchio():
    rng = np.random.default_rng(71)
    a = pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
    b = pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
    screw = pin.log6(a.inverse() * b)
    on_path = [DualQuaternion.from_se3(a * pin.exp6(t * screw)) for t in (0.0, 0.33, 0.71, 1.0)]
    distances, angles = screw_deviation(on_path, DualQuaternion.from_se3(a),
                                        DualQuaternion.from_se3(b))
    assert np.all(distances < 1e-3) and np.all(angles < 1e-3)
    shifted = a * pin.exp6(0.5 * screw)
    shifted.translation = shifted.translation + np.array([0.0, 0.0, 0.01])
    distance, _ = screw_deviation([DualQuaternion.from_se3(shifted)],
                                  DualQuaternion.from_se3(a), DualQuaternion.from_se3(b))
    assert distance[0] == pytest.approx(0.01, abs=2e-3)


def moveit_relative_cut(path, factor):
    """MoveIt's checkRelativeJointSpaceJump, written here: the points it keeps."""
    distances = np.abs(np.diff(path, axis=0)).sum(axis=1)
    over = np.flatnonzero(distances > factor * distances.mean())
    return len(path) if not len(over) else int(over[0]) + 1


def _moveit_absolute_cut(path, revolute):
    """MoveIt 2's checkAbsoluteJointSpaceJump for revolute joints: the points it keeps."""
    over = np.flatnonzero((np.abs(np.diff(path, axis=0)) > revolute).any(axis=1))
    return len(path) if not len(over) else int(over[0]) + 1


def test_the_jump_tests_cut_the_path_where_moveits_do(panda):
    corners = square(panda, 0.1)
    free = plan_cartesian_path(panda, panda.center, corners,
                               PlannerConfig(jump_threshold=0.0))
    assert free.fraction == 1.0
    # an absolute threshold above the first steps' joint changes, below some later one's
    revolute = 1.001 * np.abs(np.diff(free.plan.path[:5], axis=0)).max()
    for options, expected in (
            ({'jump_threshold': 1.5}, moveit_relative_cut(free.plan.path, 1.5)),
            ({'jump_threshold': 0.0, 'revolute_jump_threshold': revolute},
             _moveit_absolute_cut(free.plan.path, revolute)),
            # Both set: both run, the earlier cut wins (MoveIt 2 would run the relative
            # test alone; the README says why not).
            ({'jump_threshold': 1.5, 'revolute_jump_threshold': revolute},
             min(moveit_relative_cut(free.plan.path, 1.5),
                 _moveit_absolute_cut(free.plan.path, revolute)))):
        cut = plan_cartesian_path(panda, panda.center, corners, PlannerConfig(**options))
        assert 1 < expected < len(free.plan.path), options  # the test exercises a cut
        if len(options) == 2 and options['jump_threshold']:
            assert expected < moveit_relative_cut(free.plan.path, 1.5)  # not MoveIt's cut
        assert cut.stop_reason is StopReason.JOINT_JUMP and 'joint-space jump' in cut.message
        assert np.array_equal(cut.plan.path, free.plan.path[:expected])
        assert 0.0 < cut.fraction < 1.0
