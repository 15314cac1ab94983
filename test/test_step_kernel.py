# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled steps against independent oracles: SciPy's BVLS, Pinocchio, the Python step."""

from conftest import ARMS
from dq_planner import DualQuaternion, load_chain
from dq_planner.differential import gamma_step, pose_error, tip_twist
from dq_planner.sclerp import relative_screw
from dq_planner.step import bounded_step, posture_step
from dq_planner.step_kernel import bounded_least_squares, GoalStep, ScrewStep
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import lsq_linear


def _random_problem(rng):
    """Return (J, t, lower, upper, damping) of every kind the solver meets, and harder."""
    n = int(rng.integers(1, 13))
    jacobian = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-2, 1)
    if n > 2 and rng.random() < 0.3:
        jacobian[:, 1] = jacobian[:, 0]  # two joints with the same effect: rank deficient
    twist = rng.normal(size=6) * 10.0 ** rng.uniform(-4, 0)
    lower, upper = -rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    lower[rng.random(n) < 0.2] = 0.0  # a joint at its lower limit
    upper[rng.random(n) < 0.1] = 0.0
    upper[rng.random(n) < 0.1] = np.inf  # continuous joints
    lower[rng.random(n) < 0.1] = -np.inf
    if rng.random() < 0.5:
        jacobian = np.asfortranarray(jacobian)  # Pinocchio's (Eigen's) column-major layout
    return jacobian, twist, lower, upper, 10.0 ** rng.uniform(-10, -1)


def test_bounded_least_squares_matches_scipy_bvls():
    rng = np.random.default_rng(41)
    for _ in range(3000):
        jacobian, twist, lower, upper, damping = _random_problem(rng)
        n = jacobian.shape[1]
        x = bounded_least_squares(jacobian, twist, lower, upper, damping)
        assert np.all(x >= lower) and np.all(x <= upper)
        # SciPy needs lower < upper: a joint with lower == upper (0) is fixed at 0.
        movable = lower < upper
        stacked = np.vstack((jacobian[:, movable], np.sqrt(damping) * np.eye(movable.sum())))
        reference = np.zeros(n)
        if movable.any():
            reference[movable] = lsq_linear(
                stacked, np.concatenate((twist, np.zeros(movable.sum()))),
                bounds=(lower[movable], upper[movable]), method='bvls', tol=1e-15).x

        def cost(z):
            return np.sum((jacobian @ z - twist) ** 2) + damping * z @ z

        assert cost(x) <= cost(reference) + 1e-12 * (1.0 + cost(reference))
        # KKT: the gradient vanishes on free variables and points out of active bounds.
        gradient = jacobian.T @ (jacobian @ x - twist) + damping * x
        scale = 1e-8 * (1.0 + np.abs(jacobian.T @ twist).max())
        free = (x > lower) & (x < upper)
        assert np.all(np.abs(gradient[free]) <= scale)
        assert np.all(gradient[(x == lower) & (lower < upper)] >= -scale)
        assert np.all(gradient[(x == upper) & (lower < upper)] <= scale)


def test_an_unbounded_step_is_the_damped_pseudo_inverse():
    rng = np.random.default_rng(42)
    for n in (3, 6, 7, 9):
        jacobian, twist = rng.normal(size=(6, n)), rng.normal(size=6)
        free = np.full(n, np.inf)
        x = bounded_least_squares(jacobian, twist, -free, free, 1e-3)
        expected = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-3 * np.eye(6), twist)
        assert np.allclose(x, expected, atol=1e-10)


def test_bad_problems_are_refused():
    jacobian, twist, bound = np.ones((6, 3)), np.ones(6), np.ones(3)
    with pytest.raises(ValueError, match='sizes'):
        bounded_least_squares(jacobian, np.ones(5), -bound, bound, 1e-3)
    with pytest.raises(ValueError, match='damping'):
        bounded_least_squares(jacobian, twist, -bound, bound, 0.0)
    with pytest.raises(ValueError, match='lower'):
        bounded_least_squares(jacobian, twist, bound, -bound, 1e-3)


# A chain whose base link is not Pinocchio's root: base_from_world is not the identity.
OFFSET_BASE = (ARMS['panda'][0], 'panda_link2', 'panda_hand')


@pytest.mark.parametrize('spec', [ARMS['panda'], ARMS['ur5e'], OFFSET_BASE])
def test_goal_step_twist_is_the_notes_step(spec):
    chain = load_chain(*spec)
    rng = np.random.default_rng(43)
    for _ in range(20):
        goal = chain.tip_pose(chain.random_configuration(rng))
        q = chain.random_configuration(rng)
        p, a, _ = chain.pose_and_jacobian(q)
        expected = tip_twist(a, gamma_step(p, a, goal))
        for real in (goal.real, -goal.real):  # either quaternion of the goal
            step = GoalStep(goal.position(), real, chain.base_from_world, chain.lower,
                            chain.upper, 1e-10, 0.0, 1e-5, 1e-5)
            assert np.allclose(step.tip_twist(chain.world_tip(q)), expected, atol=1e-12)


@pytest.mark.parametrize('spec', [ARMS['panda'], ARMS['ur5e'], OFFSET_BASE])
def test_goal_step_update_converges_quadratically_within_the_limits(spec):
    chain = load_chain(*spec)
    rng = np.random.default_rng(44)
    for _ in range(20):
        q_goal = chain.random_configuration(rng)
        goal = chain.tip_pose(q_goal)
        step = GoalStep(goal.position(), goal.real, chain.base_from_world, chain.lower,
                        chain.upper, 1e-10, 0.0, 1e-9, 1e-9)
        q = chain.clip(q_goal + rng.uniform(-1e-3, 1e-3, chain.dof))
        before = sum(pose_error(chain.tip_pose(q), goal))
        converged, position_error, orientation_error, q_next = step.update(
            *chain.world_jacobian_and_tip(q), q)
        assert not converged
        assert np.isclose(position_error + orientation_error, before, rtol=1e-9)
        assert np.all(q_next >= chain.lower) and np.all(q_next <= chain.upper)
        if np.all((q_goal > chain.lower + 2e-3) & (q_goal < chain.upper - 2e-3)):
            # no bound in the way: a Gauss-Newton step squares the error (about 1e-3)
            assert sum(pose_error(chain.tip_pose(q_next), goal)) < 1e-2 * before
    goal = chain.tip_pose(chain.center)
    step = GoalStep(goal.position(), goal.real, chain.base_from_world, chain.lower,
                    chain.upper, 1e-10, 0.0, 1e-9, 1e-9)
    converged, _, _, q_next = step.update(*chain.world_jacobian_and_tip(chain.center),
                                          chain.center)
    assert converged and q_next is chain.center
    jacobian, tip = chain.world_jacobian_and_tip(chain.center)
    with pytest.raises(ValueError, match='does not match'):
        step.update(jacobian, tip, chain.center[:-1])
    with pytest.raises(ValueError, match='4x4'):
        step.update(jacobian, tip[:3], chain.center)
    with pytest.raises(ValueError, match='4x4'):
        step.distance(tip[:, :3], 0.3)


def _screw_step(chain, goal, **overrides):
    settings = {'beta': 0.7, 'damping': 1e-4, 'posture_gain': 0.1, 'max_joint_step': 0.1,
                'max_linear_step': 0.01, 'max_angular_step': 0.05} | overrides
    return ScrewStep(goal.position(), goal.real, chain.base_from_world, chain.lower,
                     chain.upper, *settings.values())


@pytest.mark.parametrize('spec', [ARMS['panda'], ARMS['ur5e'], OFFSET_BASE])
def test_screw_step_targets_are_pinocchios_exp6_of_the_screw(spec):
    # the target at tau is start * exp6(tau * log6(start^-1 goal)), by Pinocchio
    chain = load_chain(*spec)
    rng = np.random.default_rng(45)
    for _ in range(20):
        start = chain.tip_pose(chain.random_configuration(rng))
        goal = chain.tip_pose(chain.random_configuration(rng))
        step = _screw_step(chain, goal, beta=1.0)
        step.anchor(start.real, start.dual, relative_screw(start, goal).log())
        q = chain.random_configuration(rng)
        position_error, orientation_error = step.measure(*chain.world_jacobian_and_tip(q))
        assert np.allclose((position_error, orientation_error),
                           pose_error(chain.tip_pose(q), goal), atol=1e-12)
        p, a, jacobian = chain.pose_and_jacobian(q)
        assert np.allclose(step.gamma(), np.concatenate((p, a)), atol=1e-12)
        assert np.allclose(step.jacobian(), jacobian, atol=1e-12)
        screw = pin.log6(start.to_se3().inverse() * goal.to_se3())
        for tau in (0.0, 0.3, 0.999, 1.0):
            target = DualQuaternion.from_se3(start.to_se3() * pin.exp6(tau * screw))
            assert np.allclose(step.twist(tau), tip_twist(a, gamma_step(p, a, target)),
                               atol=1e-9)
            assert np.allclose(step.lag(tau), pose_error(chain.tip_pose(q), target), atol=1e-9)


@pytest.mark.parametrize('spec', [ARMS['panda'], ARMS['ur5e'], OFFSET_BASE])
def test_screw_step_is_the_bounded_step_with_posture(spec):
    # the compiled step against dq_planner.step's Python, whose projection is numpy's lstsq
    chain = load_chain(*spec)
    rng = np.random.default_rng(46)
    for _ in range(50):
        q = chain.random_configuration(rng)
        if rng.random() < 0.3:  # joints at their limits
            q = np.where(rng.random(chain.dof) < 0.3, chain.lower, q)
            q = np.where(rng.random(chain.dof) < 0.3, chain.upper, q)
        goal = chain.tip_pose(chain.random_configuration(rng))
        step = _screw_step(chain, goal)
        step.measure(*chain.world_jacobian_and_tip(q))
        p, a, jacobian = chain.pose_and_jacobian(q)
        twist = 0.7 * tip_twist(a, gamma_step(p, a, goal))
        lower = np.maximum(chain.lower - q, -0.1)
        upper = np.minimum(chain.upper - q, 0.1)
        expected = chain.clip(q + bounded_step(jacobian, twist, lower, upper, 1e-4,
                                               posture_step(q, chain.lower, chain.upper, 0.1)))
        got = step.step(q, 1.0)
        assert np.all(got >= chain.lower) and np.all(got <= chain.upper)
        assert np.all(np.abs(got - q) <= 0.1 + 1e-12)
        assert np.allclose(got, expected, atol=1e-9)


def test_screw_step_keeps_up_within_one_step_of_its_target():
    chain = load_chain(*ARMS['panda'])
    q = chain.center
    start = chain.tip_pose(q)
    goal = DualQuaternion.from_matrix(chain.forward_kinematics(q) @ np.array(
        [[1, 0, 0, 0.2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))  # 0.2 m along x
    step = _screw_step(chain, goal)
    step.anchor(start.real, start.dual, relative_screw(start, goal).log())
    step.measure(*chain.world_jacobian_and_tip(q))
    assert step.keeps_up(0.0) and step.keeps_up(0.049)  # 9.8 mm ahead
    assert not step.keeps_up(0.051)  # 10.2 mm ahead
    with pytest.raises(ValueError, match='does not match'):
        step.step(q[:-1], 0.5)
    with pytest.raises(RuntimeError, match='measure'):
        _screw_step(chain, goal).twist(0.5)
