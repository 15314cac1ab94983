# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Timing and the trajectory contract, replayed as joint_trajectory_controller runs it."""

from builtin_interfaces.msg import Duration
from conftest import random_targets
from controller_replay import replay, replay_arrays, violations
from dq_planner import InvalidInputError, plan_to_pose, TimingConfig
from dq_planner.joint_space import densify
from dq_planner.timing import acceleration_limits, gridpoints, time_parametrize
from dq_planner.topp_kernel import time_optimal_speeds
from dq_planner.trajectory_contract import (check_trajectory, cubic_segments, Limits,
                                            segment_extremes, UnsafeTrajectoryError)
import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
FULL = TimingConfig(velocity_scaling=1.0, acceleration_scaling=1.0)


@pytest.fixture(scope='module')
def plans(chains):
    """Successful plans from the middle of the limits, on the Panda and on a UR5."""
    out = []
    for name in ('panda', 'erd_ur5'):
        chain = chains[name]
        _, targets = random_targets(chain, 8, seed=61)
        results = [plan_to_pose(chain, chain.center, t) for t in targets]
        out += [(chain, r) for r in results if r.success]
    return out


def accelerations_of(chain):
    return ACCELERATION if chain.dof == 7 else np.full(chain.dof, 3.14)


@pytest.mark.parametrize('timing', [FULL, TimingConfig()], ids=['full', 'default'])
def test_the_controllers_replay_of_timed_plans_stays_within_every_limit(plans, timing):
    assert len(plans) >= 10
    for chain, plan in plans:
        accelerations = accelerations_of(chain)
        timed = time_parametrize(plan.path, chain.velocity_limits, accelerations, timing)
        # the published points are planned configurations, first and last kept exactly
        assert np.array_equal(timed.positions[0], plan.path[0])
        assert np.array_equal(timed.positions[-1], plan.path[-1])
        for q in timed.positions:
            assert np.min(np.abs(plan.path - q).max(axis=1)) == 0.0
        assert np.all(np.diff(timed.times) > 0) and timed.times[0] == 0.0
        assert not np.any(timed.velocities[0]) and not np.any(timed.velocities[-1])
        velocity = chain.velocity_limits * timing.velocity_scaling
        acceleration = accelerations * timing.acceleration_scaling
        run = replay_arrays(timed.times, timed.positions, timed.velocities)
        assert violations(run, chain.lower, chain.upper, velocity, acceleration) == {}
        check_trajectory(chain.joint_names, timed.times, timed.positions, timed.velocities,
                         np.zeros((len(timed.times), 0)),
                         Limits(chain.lower, chain.upper, velocity, acceleration, 0.2))


def test_a_dense_path_keeps_its_limits_as_the_message_carries_its_times(panda):
    # 5000 points 0.06 mrad apart (as a Cartesian path of 10 um steps): a segment lasts
    # about 50 us, and rounding it to the Duration's whole nanoseconds moves the cubic's
    # accelerations by up to 1.4 %. Bug tried: the limits fitted on the unrounded times
    # (the replay of the message 1.4 % over an acceleration limit; the node refused it).
    path = np.linspace(panda.center, panda.clip(panda.center + 0.3), 5000)
    timed = time_parametrize(path, panda.velocity_limits, ACCELERATION, FULL)
    msg = JointTrajectory(joint_names=list(panda.joint_names))
    for t, q, v in zip(timed.times, timed.positions, timed.velocities):
        ns = int(round(t * 1e9))
        msg.points.append(JointTrajectoryPoint(
            positions=list(q), velocities=list(v),
            time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    run = replay(msg, samples_per_segment=8)
    assert violations(run, panda.lower, panda.upper, panda.velocity_limits, ACCELERATION) == {}


@pytest.mark.parametrize('name', ['ur5e', 'panda'])
def test_joint_space_paths_timed_at_full_scaling_pass_the_exact_check(chains, name):
    # Straight joint motions as the fallback densifies them (points 0.05 rad apart), at
    # full scaling, from 40 random starts. Bug tried: the slowing on the rounded times
    # with a fixed margin of 4 ns over the shortest segment: the ratio crept down
    # (1.0000022, 1.0000009, 1.0000003) and stopped above the limit (3.14018 against 3.14).
    chain = chains[name]
    accelerations = np.full(chain.dof, 3.14)
    limits = Limits(chain.lower, chain.upper, chain.velocity_limits, accelerations)
    rng = np.random.default_rng(62)
    for a, b in zip(*[chain.random_configuration(rng, 40) for _ in range(2)]):
        timed = time_parametrize(densify(np.array([a, b])), chain.velocity_limits,
                                 accelerations, FULL, (chain.lower, chain.upper))
        check_trajectory(chain.joint_names, timed.times, timed.positions, timed.velocities,
                         np.zeros((len(timed.times), 0)), limits)


def test_default_scaling_is_a_tenth_and_slows_the_motion(plans):
    chain, plan = plans[0]
    assert TimingConfig().velocity_scaling == 0.1 == TimingConfig().acceleration_scaling
    fast = time_parametrize(plan.path, chain.velocity_limits, ACCELERATION, FULL)
    slow = time_parametrize(plan.path, chain.velocity_limits, ACCELERATION)
    assert slow.duration > 3.0 * fast.duration
    assert np.all(np.abs(slow.velocities) <= 0.1 * chain.velocity_limits + 1e-12)


def test_single_configuration_and_short_paths(panda):
    still = time_parametrize(np.array([panda.center, panda.center]), panda.velocity_limits,
                             ACCELERATION)
    assert len(still.times) == 1 and still.duration == 0.0
    nudge = panda.center + 1e-3
    short = time_parametrize(np.array([panda.center, nudge]), panda.velocity_limits,
                             ACCELERATION)
    assert short.duration > 0 and np.allclose(short.positions[-1], nudge)


def test_the_grid_is_toppras_own_proposal():
    import toppra
    import toppra.interpolator
    rng = np.random.default_rng(17)
    for points in (2, 5, 40, 200):
        steps = rng.uniform(0.0, 0.1, (points - 1, 7)) * rng.choice([-1, 1], (points - 1, 7))
        path = np.vstack((np.zeros(7), np.cumsum(steps, axis=0)))
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(steps, axis=1))))
        spline = toppra.SplineInterpolator(arc, path)
        expected = toppra.interpolator.propose_gridpoints(spline)
        assert np.allclose(gridpoints(spline, arc[-1]), expected, rtol=0.0, atol=1e-12)


def test_the_compiled_passes_give_toppras_speeds(plans):
    # toppra's own TOPPRA (seidel solver, its default interpolation of the acceleration
    # bounds) on the same spline and grid: the compiled passes give the same speeds, on
    # random joint paths and on planned ones, at random limits. Bugs tried: the acceleration
    # bounds at the stage's far end left out (collocation only: sd 39 % off), the backward
    # pass without the landing in K_{i+1} (the forward pass then finds no speed: None).
    import toppra
    import toppra.algorithm
    import toppra.constraint
    rng = np.random.default_rng(23)
    paths = [np.vstack((np.zeros(7), np.cumsum(rng.uniform(-0.1, 0.1, (n - 1, 7)), axis=0)))
             for n in (2, 6, 40, 150)] + [r.path for chain, r in plans if chain.dof == 7][:6]
    for path in paths:
        path = path[np.concatenate(([True], np.linalg.norm(np.diff(path, axis=0), axis=1)
                                    > 1e-4))]  # no repeated points: the arc must increase
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
        spline = toppra.SplineInterpolator(arc, path)
        grid = np.union1d(arc, gridpoints(spline, arc[-1], max_error=1e-3, min_points=5))
        velocity, acceleration = rng.uniform(0.2, 3.0, 7), rng.uniform(0.5, 20.0, 7)
        expected = toppra.algorithm.TOPPRA(
            [toppra.constraint.JointVelocityConstraint(np.column_stack((-velocity, velocity))),
             toppra.constraint.JointAccelerationConstraint(
                 np.column_stack((-acceleration, acceleration)))],
            spline, gridpoints=grid, solver_wrapper='seidel').compute_parameterization(
                0.0, 0.0)[1]
        got = time_optimal_speeds(grid, spline(grid, 1), spline(grid, 2), velocity,
                                  acceleration)
        assert np.allclose(got, expected, rtol=0.0, atol=1e-6 * expected.max())


def test_stopping_at_corners_keeps_the_controllers_cubic_on_the_path():
    # Two legs in joint space turning by 30 degrees, points every 0.02 rad: at speed the
    # cubic cuts the corner.
    turn = np.radians(30.0)
    corner = np.array([0.4, 0.0])
    legs = [np.linspace(0.0, 1.0, 21)[:, None] * corner,
            corner + np.linspace(0.0, 0.4, 21)[1:, None] * [np.cos(turn), np.sin(turn)]]
    path = np.vstack(legs)

    def off_path(q):
        ends = (np.zeros(2), corner, path[-1])
        gaps = []
        for a, b in zip(ends[:-1], ends[1:]):
            t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)[:, None]
            gaps.append(np.linalg.norm(q - (a + t * (b - a)), axis=1))
        return np.minimum(*gaps).max()

    limits = np.ones(2)
    timings = {stop: time_parametrize(path, limits, limits, TimingConfig(1.0, 1.0),
                                      stop_at_corners=stop) for stop in (False, True)}
    runs = {stop: replay_arrays(t.times, t.positions, t.velocities)
            for stop, t in timings.items()}
    assert off_path(runs[False].q) > 1e-4
    assert off_path(runs[True].q) < 1e-9
    at_corner = np.flatnonzero(np.all(np.isclose(timings[True].positions, corner), axis=1))
    assert np.all(timings[True].velocities[at_corner] == 0.0)


def test_acceleration_limits_are_validated():
    assert np.allclose(acceleration_limits(3, [], 4.0), [4.0, 4.0, 4.0])
    with pytest.raises(InvalidInputError, match='expected 3 positive'):
        acceleration_limits(3, [1.0, -2.0, 3.0], 4.0)
    with pytest.raises(InvalidInputError, match='expected 3 positive'):
        acceleration_limits(3, [1.0, 2.0], 4.0)


def test_exact_segment_extremes_agree_with_a_dense_replay():
    rng = np.random.default_rng(5)
    for _ in range(200):
        k, dof = rng.integers(2, 6), 3
        times = np.concatenate(([0.0], np.cumsum(rng.uniform(0.05, 1.0, k - 1))))
        positions = rng.uniform(-1, 1, (k, dof))
        velocities = rng.uniform(-3, 3, (k, dof))
        lowest, highest, speed, accel = segment_extremes(
            cubic_segments(times, positions, velocities))
        run = replay_arrays(times, positions, velocities, samples_per_segment=4000)
        # exact: never less extreme than a sample, and as extreme as the densest samples
        # (which miss the one-sided limits of the acceleration at the points)
        for exact, sampled in ((-lowest.min(axis=0), -run.q.min(axis=0)),
                               (highest.max(axis=0), run.q.max(axis=0)),
                               (speed.max(axis=0), np.abs(run.qd).max(axis=0)),
                               (accel.max(axis=0), np.abs(run.qdd).max(axis=0))):
            assert np.all(exact >= sampled - 1e-9)
            assert np.all(exact <= sampled + 2e-3 * np.abs(sampled) + 1e-6)


def safe_trajectory():
    names = ('a', 'b')
    times = np.array([0.0, 0.5, 1.0])
    positions = np.array([[0.0, 0.0], [0.1, -0.1], [0.2, -0.2]])
    velocities = np.array([[0.0, 0.0], [0.2, -0.2], [0.0, 0.0]])
    return names, times, positions, velocities


def overshoot(times, positions, velocities):
    """Points inside the limits whose cubic interpolation swings past the upper limit."""
    positions[1:, 0] = [0.95, 1.0]
    velocities[1, 0] = 0.9


def vertex_too_fast(times, positions, velocities):
    """Speeds within the limit at both ends, beyond it between them (the cubic's vertex)."""
    positions[1, 0] = 0.14
    velocities[1, 0] = 0.0


def unchanged(times, positions, velocities):
    """The safe trajectory itself (the limits make it unsafe)."""


LIMITS = {'lower': np.array([-1.0, -1.0]), 'upper': np.array([1.0, 1.0]),
          'velocity': np.array([0.3, 1.0]), 'acceleration': np.array([3.0, 3.0]),
          'max_joint_jump': 0.15}
NO_ACCELERATIONS = np.zeros((3, 0))
# Between points only: each rule of the cubic, and the limits under which it is the first broken.
BETWEEN_POINTS = [
    (overshoot, {'velocity': np.array([10.0, 10.0]), 'acceleration': np.array([100.0, 100.0]),
                 'max_joint_jump': 1.0}, 'a position reaches 1.03'),
    (vertex_too_fast, {}, 'a speed reaches 0.42'),
    (unchanged, {'acceleration': np.array([1.0, 3.0])}, 'a acceleration reaches 1.6'),
]


@pytest.mark.parametrize('change, limits, reason', [
    (lambda t, p, v: p.__setitem__((1, 0), np.nan), {}, 'position is not a finite'),
    (lambda t, p, v: v.__setitem__((1, 1), np.inf), {}, 'velocity is not a finite'),
    (lambda t, p, v: p.__setitem__((2, 1), -1.01), {}, 'b = -1.01 is outside'),
    (lambda t, p, v: v.__setitem__((1, 0), 0.35), {}, 'velocity 0.35 exceeds'),
    (lambda t, p, v: p.__setitem__((2, 0), 0.3), {}, 'a jumps 0.2'),
    (lambda t, p, v: t.__setitem__(2, 0.5), {}, 'strictly increasing'),
    (lambda t, p, v: v.__setitem__((2, 0), 1e-3), {}, 'not at rest'),
] + BETWEEN_POINTS)
def test_every_unsafe_trajectory_is_refused_with_its_reason(change, limits, reason):
    names, times, positions, velocities = safe_trajectory()
    check_trajectory(names, times, positions, velocities, NO_ACCELERATIONS, Limits(**LIMITS))
    change(times, positions, velocities)
    with pytest.raises(UnsafeTrajectoryError, match=reason):
        check_trajectory(names, times, positions, velocities, NO_ACCELERATIONS,
                         Limits(**{**LIMITS, **limits}))


@pytest.mark.parametrize('change, limits, reason', BETWEEN_POINTS)
def test_what_the_check_refuses_between_points_the_controllers_replay_breaks(change, limits,
                                                                             reason):
    names, times, positions, velocities = safe_trajectory()
    bounds = {**LIMITS, **limits}
    safe = replay_arrays(times, positions, velocities)
    assert violations(safe, bounds['lower'], bounds['upper'], LIMITS['velocity'],
                      LIMITS['acceleration']) == {}
    change(times, positions, velocities)
    run = replay_arrays(times, positions, velocities)
    broken = violations(run, bounds['lower'], bounds['upper'], bounds['velocity'],
                        bounds['acceleration'])
    named = reason.split()[1]  # the quantity the check names, as the replay calls it
    assert {'speed': 'velocity'}.get(named, named) in broken


def test_accelerations_in_the_message_are_refused():
    names, times, positions, velocities = safe_trajectory()
    with pytest.raises(UnsafeTrajectoryError, match='carry accelerations'):
        check_trajectory(names, times, positions, velocities, np.zeros((3, 2)), Limits(**LIMITS))


def test_malformed_shapes_are_refused():
    names, times, positions, velocities = safe_trajectory()
    with pytest.raises(UnsafeTrajectoryError, match='no points'):
        check_trajectory(names, times[:0], positions[:0], velocities[:0], NO_ACCELERATIONS[:0],
                         Limits(**LIMITS))
    with pytest.raises(UnsafeTrajectoryError, match='expected 3 points of 2'):
        check_trajectory(names, times, positions[:, :1], velocities, NO_ACCELERATIONS,
                         Limits(**LIMITS))


def test_the_replay_selects_the_controllers_interpolant_by_the_fields():
    msg = JointTrajectory(joint_names=['a'])
    for t, q, v, a in ((0, 0.0, 0.0, 0.0), (1, 1.0, 0.0, 0.0)):
        msg.points.append(JointTrajectoryPoint(positions=[q], velocities=[v], accelerations=[a],
                                               time_from_start=Duration(sec=t)))
    quintic = replay(msg)
    assert quintic.interpolant == 'quintic'
    # the rest-to-rest quintic q = 10 s^3 - 15 s^4 + 6 s^5 peaks at 1.875 in speed
    assert np.abs(quintic.qd).max() == pytest.approx(1.875, rel=1e-4)
    for point in msg.points:
        point.accelerations = []
    cubic = replay(msg)
    assert cubic.interpolant == 'cubic' and np.abs(cubic.qd).max() == pytest.approx(1.5, 1e-4)
    for point in msg.points:
        point.velocities = []
    assert replay(msg).interpolant == 'linear'
