# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""J1, J2, the Jacobians and the joint step against finite differences and Pinocchio."""

from dq_planner import quaternion as quat
from dq_planner.differential import gamma, gamma_step, hat, j1, j2, tip_twist
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.step import bounded_step, null_space_projection
import numpy as np
import pinocchio as pin
import pytest


H = 1e-7  # finite-difference step
FD_ATOL = 1e-6


def test_j1_gives_the_spatial_angular_velocity():
    rng = np.random.default_rng(11)
    for _ in range(20):
        a0 = quat.from_rotation_vector(rng.uniform(-2, 2, 3))
        omega = rng.uniform(-1, 1, 3)
        # a(h) = exp(omega h / 2) a0 rotates with spatial angular velocity omega.
        a_h = quat.multiply(quat.from_rotation_vector(omega * H), a0)
        assert np.allclose(2.0 * j1(a0) @ ((a_h - a0) / H), omega, atol=FD_ATOL)


def test_j2_maps_gamma_rate_to_the_spatial_twist():
    rng = np.random.default_rng(12)
    for _ in range(20):
        m0 = pin.SE3(pin.exp3(rng.uniform(-2, 2, 3)), rng.uniform(-1, 1, 3))
        twist = pin.Motion(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))  # (v_s, omega_s)
        m_h = pin.exp6(twist * H) * m0  # a constant spatial twist acting from the left
        g0 = gamma(DualQuaternion.from_se3(m0))
        g_h = gamma(DualQuaternion.from_se3(m_h))
        if g_h[3:] @ g0[3:] < 0:
            g_h[3:] *= -1
        assert np.allclose(j2(g0[:3], g0[3:]) @ ((g_h - g0) / H), twist.vector, atol=1e-5)


def test_tip_twist_is_j2_step_seen_from_the_tip():
    rng = np.random.default_rng(13)
    p = rng.uniform(-1, 1, 3)
    a = quat.from_rotation_vector(rng.uniform(-2, 2, 3))
    dgamma = rng.uniform(-0.01, 0.01, 7)
    x_inverse = np.block([[np.eye(3), -hat(p)], [np.zeros((3, 3)), np.eye(3)]])
    assert np.allclose(tip_twist(a, dgamma), x_inverse @ j2(p, a) @ dgamma, atol=1e-12)


def test_gamma_step_keeps_the_quaternion_hemisphere():
    a = quat.from_rotation_vector(np.array([0.0, 0.0, 0.1]))
    turned = quat.from_rotation_vector(np.array([0, 0, 0.2]))
    target = DualQuaternion.from_pose(np.zeros(3), -turned)
    step = gamma_step(np.zeros(3), a, target)
    assert np.linalg.norm(step[3:]) < 0.1


@pytest.mark.parametrize('arm', ['panda', 'ur5e', 'erd_ur5'])
def test_tip_jacobian_matches_finite_differences(chains, arm):
    chain = chains[arm]
    rng = np.random.default_rng(14)
    for _ in range(5):
        q = chain.random_configuration(rng)
        p, a, jacobian = chain.pose_and_jacobian(q)
        for i in range(chain.dof):
            dq = np.zeros(chain.dof)
            dq[i] = H
            m0, m1 = chain.tip_placement(q), chain.tip_placement(q + dq)
            pdot = (m1.translation - m0.translation) / H
            omega = pin.log3(m1.rotation @ m0.rotation.T) / H
            assert np.allclose(jacobian[:, i], np.concatenate((pdot, omega)), atol=FD_ATOL)


def pinocchio_spatial_jacobian(urdf, tip, q):
    """The notes' J_s from Pinocchio: the WORLD frame Jacobian, [v_s; omega_s] at the origin."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    arm = len(q)
    q = np.concatenate([q, np.zeros(model.nq - arm)])  # the fingers (after the arm) shut
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.getFrameJacobian(model, data, model.getFrameId(tip), pin.WORLD)[:, :arm]


def test_unbounded_step_is_the_notes_pseudo_inverse(panda):
    rng = np.random.default_rng(16)
    q = panda.random_configuration(rng)
    p, a, jacobian = panda.pose_and_jacobian(q)
    dgamma = rng.uniform(-1e-3, 1e-3, 7)
    urdf, _, tip = __import__('conftest').ARMS['panda']
    j_s = pinocchio_spatial_jacobian(urdf, tip, q)  # the shipped Panda: base at the root
    notes_b = j_s.T @ np.linalg.inv(j_s @ j_s.T) @ j2(p, a)  # B = J^T (J J^T)^-1 J2
    unbounded = np.full(panda.dof, np.inf)
    # damping must be > 0 (J^T J is singular on a 7-joint arm); 1e-10 is all but undamped.
    step = bounded_step(jacobian, tip_twist(a, dgamma), -unbounded, unbounded, 1e-10)
    assert np.allclose(step, notes_b @ dgamma, atol=1e-8)


def test_bounded_step_respects_the_box_and_null_space_keeps_the_tip(panda):
    rng = np.random.default_rng(17)
    q = panda.random_configuration(rng)
    _, _, jacobian = panda.pose_and_jacobian(q)
    twist = rng.uniform(-1, 1, 6)
    lower, upper = np.full(7, -0.01), np.full(7, 0.02)
    step = bounded_step(jacobian, twist, lower, upper, 1e-4)
    assert np.all(step >= lower - 1e-12) and np.all(step <= upper + 1e-12)
    assert np.isclose(np.abs(step).max(), 0.02) or np.isclose(np.abs(step).max(), 0.01)
    motion = null_space_projection(jacobian, rng.uniform(-1, 1, 7))
    assert np.allclose(jacobian @ motion, 0, atol=1e-10)
    assert np.linalg.norm(motion) > 0.1
    # A posture step adds null-space motion only, and only as far as the box allows.
    small = 1e-3 * twist
    step = bounded_step(jacobian, small, lower, upper, 1e-4)
    with_posture = bounded_step(jacobian, small, lower, upper, 1e-4, rng.uniform(-1, 1, 7))
    assert np.all(with_posture >= lower - 1e-12) and np.all(with_posture <= upper + 1e-12)
    assert np.allclose(jacobian @ with_posture, jacobian @ step, atol=1e-10)
    assert np.abs(with_posture - step).max() > 1e-3
