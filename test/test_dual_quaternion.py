# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""DualQuaternion algebra checked against Pinocchio's SE3, log6 and exp6."""

import pickle

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion, gammas_from_poses, poses_from_gammas
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest


ATOL = 1e-9

vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)
# Rotation vectors of angle below pi - 1e-3 (log is defined up to 2 pi; pin.log6 stops at pi).
rotations = vectors.map(lambda v: v * (np.pi - 1e-3) / max(1.0, np.sqrt(3.0)))
placements = st.tuples(rotations, vectors).map(lambda rv: pin.SE3(pin.exp3(rv[0]), rv[1]))


def same_pose(a: DualQuaternion, placement: pin.SE3) -> bool:
    """Compare as poses: the matrices, so that A and -A count as equal."""
    return np.allclose(a.to_matrix(), placement.homogeneous, atol=ATOL)


@given(placements, placements)
def test_product_is_composition_of_poses(m1, m2):
    product = DualQuaternion.from_se3(m1) * DualQuaternion.from_se3(m2)
    assert same_pose(product, m1 * m2)
    assert product.is_unit(1e-9)


@given(placements)
def test_quaternion_conjugate_is_the_inverse(m):
    a = DualQuaternion.from_se3(m)
    identity = a * a.conjugate()
    assert np.allclose(identity.real, [1, 0, 0, 0], atol=ATOL)
    assert np.allclose(identity.dual, 0, atol=ATOL)
    assert same_pose(a.conjugate(), m.inverse())


def test_combined_conjugate_of_the_notes_is_not_the_inverse():
    m = pin.SE3(pin.exp3(np.array([0.3, 0.1, -0.2])), np.array([1, 2, 3.0]))
    a = DualQuaternion.from_se3(m)
    product = a * a.combined_conjugate()
    assert not np.allclose(product.dual, 0, atol=1e-3)


@given(placements, st.floats(1.5, 5.0), st.floats(-3.0, 3.0))
def test_inverse_of_a_non_unit_dual_quaternion(m, scale, skew):
    a = DualQuaternion.from_se3(m)
    # Scale the real part and add a component along it: A is no longer unit.
    b = DualQuaternion(scale * a.real, scale * a.dual + skew * a.real)
    assert not b.is_unit()
    one = b * b.inverse()
    assert np.allclose(one.real, [1, 0, 0, 0], atol=1e-8)
    assert np.allclose(one.dual, 0, atol=1e-8)


def test_zero_real_part_is_refused_not_turned_into_identity():
    zero = DualQuaternion(np.zeros(4), np.array([0, 1, 0, 0.]))
    with pytest.raises(ZeroDivisionError):
        zero.inverse()


@given(placements)
def test_matrix_and_pose_round_trips(m):
    a = DualQuaternion.from_matrix(m.homogeneous)
    assert same_pose(a, m)
    assert np.allclose(a.to_se3().homogeneous, m.homogeneous, atol=ATOL)
    position, rotation = a.to_pose()
    assert np.allclose(position, m.translation, atol=ATOL)
    pin_xyzw = pin.Quaternion(m.rotation).coeffs()
    ours = quat.xyzw_from_wxyz(rotation)
    assert np.allclose(ours, pin_xyzw, atol=ATOL) or np.allclose(ours, -pin_xyzw, atol=ATOL)


@given(placements)
def test_log_equals_pinocchio_log6(m):
    twist = DualQuaternion.from_se3(m).log()
    reference = pin.log6(m)
    assert np.allclose(twist[:3], reference.angular, atol=1e-8)
    assert np.allclose(twist[3:], reference.linear, atol=1e-8)


@given(rotations, vectors)
def test_exp_equals_pinocchio_exp6(omega, rho):
    assert same_pose(DualQuaternion.exp(np.concatenate((omega, rho))),
                     pin.exp6(pin.Motion(rho, omega)))


@pytest.mark.parametrize('angle', [0.0, 1e-14, 1e-9, 1e-6, 1e-4 * 0.999, 1e-4 * 1.001, 1e-2,
                                   np.pi / 2, np.pi - 1e-6, np.pi])
@pytest.mark.parametrize('t', [0.0, 0.3, 1.0, 1.7])
def test_power_near_zero_and_pi(angle, t):
    axis = np.array([0.48, -0.6, 0.64])
    m = pin.SE3(pin.exp3(angle * axis), np.array([0.4, -0.3, 0.2]))
    expected = pin.exp6(t * pin.log6(m)) if angle < np.pi else None
    got = DualQuaternion.from_se3(m).power(t)
    if expected is not None:
        assert same_pose(got, expected)
    else:  # at pi pin.log6 may pick either axis sign; compare A^t with the screw formula
        assert np.isclose(quat.angle_between(np.array([1, 0, 0, 0.]), got.real), t * np.pi
                          if t <= 1 else 2 * np.pi - t * np.pi, atol=1e-9)


def screw_parameters(a: DualQuaternion) -> tuple[float, float, np.ndarray, np.ndarray]:
    """The screw (angle, distance, axis, moment) of a unit dual quaternion, from Pinocchio."""
    twist = pin.log6(a.to_se3())  # linear part v, angular part omega
    omega, v = twist.angular, twist.linear
    theta = float(np.linalg.norm(omega))
    if theta < 1e-9:
        distance = float(np.linalg.norm(v))
        return 0.0, distance, v / distance if distance else np.array([0, 0, 1.0]), np.zeros(3)
    axis = omega / theta
    distance = float(axis @ v)
    return theta, distance, axis, (v - distance * axis) / theta


def power_from_screw(a: DualQuaternion, t: float) -> DualQuaternion:
    """The notes' A^t = cos(t th^/2) + s^ sin(t th^/2), expanded with eps^2 = 0."""
    angle, distance, axis, moment = screw_parameters(a)
    half, half_d = 0.5 * t * angle, 0.5 * t * distance
    if angle == 0.0:  # pure translation: 1 + eps t b
        return DualQuaternion(np.array([1, 0, 0, 0.]),
                              np.concatenate(([0.0], t * a.dual[1:])))
    real = np.concatenate(([np.cos(half)], np.sin(half) * axis))
    dual = np.concatenate(([-half_d * np.sin(half)],
                           np.sin(half) * moment + half_d * np.cos(half) * axis))
    return DualQuaternion(real, dual)


@given(placements, st.floats(-2.0, 2.0))
def test_power_equals_the_screw_formula(m, t):
    a = DualQuaternion.from_se3(m)
    reference = power_from_screw(a, t)
    assert np.allclose(a.power(t).real, reference.real, atol=1e-8)
    assert np.allclose(a.power(t).dual, reference.dual, atol=1e-8)


def test_pure_translation_has_a_direction_for_axis():
    a = DualQuaternion.from_pose(np.array([0.0, 0.3, 0.4]), np.array([1, 0, 0, 0.]))
    angle, distance, axis, _ = screw_parameters(a)
    assert angle == 0.0 and np.isclose(distance, 0.5) and np.allclose(axis, [0, 0.6, 0.8])
    assert np.allclose(a.power(0.5).position(), [0, 0.15, 0.2], atol=ATOL)


@given(placements, st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
@settings(max_examples=50)
def test_powers_add(m, s, t):
    a = DualQuaternion.from_se3(m)
    assert np.allclose((a.power(s) * a.power(t)).to_matrix(), a.power(s + t).to_matrix(),
                       atol=1e-8)


def test_quaternion_converters_and_rotation_vector_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(100):
        r = pin.exp3(rng.uniform(-np.pi, np.pi, 3))
        q = quat.from_matrix(r)
        assert np.allclose(quat.to_matrix(q), r, atol=ATOL)
        assert np.allclose(quat.wxyz_from_xyzw(quat.xyzw_from_wxyz(q)), q)
        omega = rng.uniform(-1, 1, 3)
        assert np.allclose(quat.to_rotation_vector(quat.from_rotation_vector(omega)), omega)
        assert np.allclose(quat.to_matrix(quat.from_rotation_vector(omega)), pin.exp3(omega))
    with pytest.raises(ValueError, match='full turn'):
        quat.to_rotation_vector(np.array([-1.0, 0, 0, 0]))


def test_the_one_rotation_angle_formula_against_pinocchio():
    rng = np.random.default_rng(8)
    edges = [0.0, 1e-9, 1e-5, np.pi - 1e-7, np.pi]
    for angle in np.concatenate((edges, rng.uniform(0, np.pi, 50))):
        axis = rng.normal(size=3)
        rotation = pin.exp3(angle * axis / np.linalg.norm(axis))
        q = quat.from_matrix(rotation)
        expected = np.linalg.norm(pin.log3(rotation))
        got = quat.rotation_angle(q[0], np.linalg.norm(q[1:]))
        assert got == pytest.approx(expected, abs=1e-9)
        got = quat.angle_between(np.array([1.0, 0, 0, 0]), -q)  # either sign of q
        assert got == pytest.approx(expected, abs=1e-9)


@settings(max_examples=20)
@given(st.lists(placements, min_size=1, max_size=12))
def test_stacked_poses_are_pinocchios_translations_and_rotations(ms):
    # gammas_from_poses (vectorised: the planned path's messages) against Pinocchio's
    # translation and quaternion, and back through poses_from_gammas.
    gammas = gammas_from_poses([DualQuaternion.from_se3(m) for m in ms])
    for gamma, m in zip(gammas, ms):
        x, y, z, w = pin.Quaternion(m.rotation).coeffs()
        assert np.allclose(gamma[:3], m.translation, atol=ATOL)
        assert np.allclose(gamma[3:], [w, x, y, z], atol=ATOL) or np.allclose(
            gamma[3:], [-w, -x, -y, -z], atol=ATOL)
    poses = pickle.loads(pickle.dumps(poses_from_gammas(gammas)))  # as between processes
    assert len(poses) == len(ms) and len(poses[1:]) == len(ms) - 1
    for pose, m in zip(poses, ms):
        assert same_pose(pose, m)
    assert same_pose(poses[-1], ms[-1]) and same_pose(poses[1:][0] if len(ms) > 1 else
                                                      poses[0], ms[min(1, len(ms) - 1)])
    assert np.array_equal(gammas_from_poses(poses), gammas)
