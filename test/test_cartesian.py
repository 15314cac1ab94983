# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cartesian path following: along the screws, partial paths, deviation and jumps."""

from conftest import ARMS
from dq_planner import DualQuaternion, PlannerConfig
from dq_planner.cartesian import JUMP_MIN_STEPS, plan_cartesian_path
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


def test_a_square_is_followed_closely(panda):
    corners = square(panda)
    result = plan_cartesian_path(panda, panda.center, corners)
    assert result.fraction == 1.0 and result.plan.success, result.message
    assert result.max_position_deviation < 1e-3
    path = result.plan.path
    assert np.all(path >= panda.lower) and np.all(path <= panda.upper)
    # every tip position lies on the square's edges (yourdfpy's FK, not the chain's own)
    urdf, base, tip = ARMS['panda']
    points = [yourdfpy_pose(urdf, panda.joint_names, q, base, tip)[:3, 3] for q in path]
    starts = [panda.forward_kinematics(panda.center)] + corners[:-1]
    edges = [(a[:3, 3], b[:3, 3]) for a, b in zip(starts, corners)]
    for point in points:
        distance = min(_distance_to_segment(point, a, b) for a, b in edges)
        assert distance < 1e-3
    # and the path ends at the last corner
    assert np.linalg.norm(points[-1] - corners[-1][:3, 3]) < PlannerConfig().position_tolerance


def _distance_to_segment(point, a, b):
    t = np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * (b - a))))


def test_an_unreachable_waypoint_returns_the_part_that_can_be_followed(panda):
    corners = square(panda)
    far = corners[0].copy()
    far[:3, 3] += [1.0, 0, 0]
    result = plan_cartesian_path(panda, panda.center, [corners[0], far])
    assert not result.plan.success and 0.5 <= result.fraction < 1.0
    assert 'segment 1' in result.message
    assert result.max_position_deviation <= PlannerConfig().path_position_tolerance
    end = panda.forward_kinematics(result.plan.path[-1])
    assert end[0, 3] > corners[0][0, 3]  # it went part of the way towards the far waypoint


def test_tighter_path_tolerance_stops_earlier(panda):
    corners = square(panda, 0.2)
    loose = plan_cartesian_path(panda, panda.center, corners)
    tight = plan_cartesian_path(panda, panda.center, corners,
                                PlannerConfig(path_position_tolerance=1e-6))
    assert tight.fraction < loose.fraction
    assert 'leave the path' in tight.message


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


def test_a_joint_space_jump_ends_the_path(panda):
    # A low threshold: a step 1.5 times the mean so far counts as a flip (after 10 steps here).
    threshold = 1.5
    result = plan_cartesian_path(panda, panda.center, square(panda, 0.2),
                                 PlannerConfig(jump_threshold=threshold))
    assert not result.plan.success and result.fraction < 1.0
    assert 'joint-space jump' in result.message
    # Nothing past the jump is kept: every kept step (largest joint change) after the first
    # JUMP_MIN_STEPS is at most the threshold times the mean of the steps before it.
    steps = np.abs(np.diff(result.plan.path, axis=0)).max(axis=1)
    assert len(steps) > JUMP_MIN_STEPS
    for i in range(JUMP_MIN_STEPS, len(steps)):
        assert steps[i] <= threshold * steps[:i].mean(), i
