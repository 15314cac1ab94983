# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Trajectory timing within limits, and the safety check that guards every publication."""

from conftest import random_targets
from dq_planner import InvalidInputError, plan_to_pose, TimingConfig
from dq_planner.safety import check_trajectory, UnsafeTrajectoryError
from dq_planner.timing import acceleration_limits, time_parametrize
import numpy as np
import pytest


ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


@pytest.fixture(scope='module')
def plans(panda):
    _, targets = random_targets(panda, 6, seed=61)
    results = [plan_to_pose(panda, panda.center, t) for t in targets]
    return [r for r in results if r.success]


def test_timed_plans_keep_the_planned_points_and_the_limits(panda, plans):
    assert len(plans) >= 4
    for plan in plans:
        timed = time_parametrize(plan.path, panda.velocity_limits, ACCELERATION)
        # the published points are planned configurations, first and last kept exactly
        assert np.array_equal(timed.positions[0], plan.path[0])
        assert np.array_equal(timed.positions[-1], plan.path[-1])
        for q in timed.positions:
            assert np.min(np.abs(plan.path - q).max(axis=1)) == 0.0
        assert np.all(np.diff(timed.times) > 0) and timed.times[0] == 0.0
        assert np.all(np.abs(timed.velocities) <= panda.velocity_limits)
        assert np.all(np.abs(timed.accelerations) <= ACCELERATION * (1 + 1e-6) + 1e-6)
        assert not np.any(timed.velocities[0]) and not np.any(timed.velocities[-1])
        # the controller's cubic Hermite between points stays between them (hence in limits)
        dt = np.diff(timed.times)[:, None]
        p0, p1 = timed.positions[:-1], timed.positions[1:]
        v0, v1 = timed.velocities[:-1] * dt, timed.velocities[1:] * dt
        for s in np.linspace(0, 1, 21):
            q = ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * v0
                 + (3 * s**2 - 2 * s**3) * p1 + (s**3 - s**2) * v1)
            assert np.all(q >= np.minimum(p0, p1) - 1e-12)
            assert np.all(q <= np.maximum(p0, p1) + 1e-12)
        check_trajectory(panda.joint_names, timed.times, timed.positions, timed.velocities,
                         panda.lower, panda.upper, panda.velocity_limits, 0.2)


def test_scaling_slows_the_trajectory_down(panda, plans):
    fast = time_parametrize(plans[0].path, panda.velocity_limits, ACCELERATION)
    slow = time_parametrize(plans[0].path, panda.velocity_limits, ACCELERATION,
                            TimingConfig(velocity_scaling=0.25, acceleration_scaling=0.25))
    assert slow.duration > 2.0 * fast.duration
    assert np.all(np.abs(slow.velocities) <= 0.25 * panda.velocity_limits + 1e-12)


def test_single_configuration_and_short_paths(panda):
    still = time_parametrize(np.array([panda.center, panda.center]), panda.velocity_limits,
                             ACCELERATION)
    assert len(still.times) == 1 and still.duration == 0.0
    nudge = panda.center + 1e-3
    short = time_parametrize(np.array([panda.center, nudge]), panda.velocity_limits,
                             ACCELERATION)
    assert short.duration > 0 and np.allclose(short.positions[-1], nudge)


def test_acceleration_limits_are_validated():
    assert np.allclose(acceleration_limits(3, [], 4.0), [4.0, 4.0, 4.0])
    with pytest.raises(InvalidInputError, match='expected 3 positive'):
        acceleration_limits(3, [1.0, -2.0, 3.0], 4.0)
    with pytest.raises(InvalidInputError, match='expected 3 positive'):
        acceleration_limits(3, [1.0, 2.0], 4.0)


def safe_trajectory():
    names = ('a', 'b')
    times = np.array([0.0, 0.5, 1.0])
    positions = np.array([[0.0, 0.0], [0.1, -0.1], [0.2, -0.2]])
    velocities = np.array([[0.0, 0.0], [0.2, -0.2], [0.0, 0.0]])
    return names, times, positions, velocities


def overshoot(positions, velocities, limits):
    """Points inside the limits whose cubic interpolation swings past the upper limit."""
    positions[1:, 0] = [0.95, 1.0]
    velocities[1, 0] = 0.9
    limits['max_joint_jump'] = 1.0


LIMITS = {'lower': np.array([-1.0, -1.0]), 'upper': np.array([1.0, 1.0]),
          'velocity_limits': np.array([1.0, 1.0]), 'max_joint_jump': 0.15}


@pytest.mark.parametrize('change, reason', [
    (lambda t, p, v, lim: p.__setitem__((1, 0), np.nan), 'position is not a finite'),
    (lambda t, p, v, lim: v.__setitem__((1, 1), np.inf), 'velocity is not a finite'),
    (lambda t, p, v, lim: p.__setitem__((2, 1), -1.01), 'b = -1.01 is outside'),
    (lambda t, p, v, lim: v.__setitem__((1, 0), 1.5), 'velocity 1.5 exceeds'),
    (lambda t, p, v, lim: p.__setitem__((2, 0), 0.3), 'a jumps 0.2'),
    (lambda t, p, v, lim: t.__setitem__(2, 0.5), 'strictly increasing'),
    (lambda t, p, v, lim: v.__setitem__((2, 0), 1e-3), 'not at rest'),
    (lambda t, p, v, lim: overshoot(p, v, lim), 'interpolated a reaches'),
])
def test_every_unsafe_trajectory_is_refused_with_its_reason(change, reason):
    names, times, positions, velocities = safe_trajectory()
    limits = dict(LIMITS)
    check_trajectory(names, times, positions, velocities, **limits)
    change(times, positions, velocities, limits)
    with pytest.raises(UnsafeTrajectoryError, match=reason):
        check_trajectory(names, times, positions, velocities, **limits)


def test_malformed_shapes_are_refused():
    names, times, positions, velocities = safe_trajectory()
    with pytest.raises(UnsafeTrajectoryError, match='no points'):
        check_trajectory(names, times[:0], positions[:0], velocities[:0], **LIMITS)
    with pytest.raises(UnsafeTrajectoryError, match='expected 3 points of 2'):
        check_trajectory(names, times, positions[:, :1], velocities, **LIMITS)
