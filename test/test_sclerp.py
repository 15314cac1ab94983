# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ScLERP against Pinocchio's ``a * exp6(t * log6(a^-1 b))``."""

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.sclerp import (distance_from_screw, DISTANCE_SAMPLES, relative_screw, sclerp,
                               screw_origin_path, screw_path)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest


def _random_placement(seed: int) -> pin.SE3:
    """Return a pose with a uniformly random rotation (any angle) and translation."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    return pin.SE3(pin.Quaternion(*(q / np.linalg.norm(q))).matrix(), rng.uniform(-1, 1, 3))


placements = st.integers(0, 2**31 - 1).map(_random_placement)


@given(placements, placements, st.floats(0.0, 1.0))
def test_sclerp_equals_pinocchio_screw_motion(ma, mb, tau):
    expected = ma * pin.exp6(tau * pin.log6(ma.inverse() * mb))
    got = sclerp(DualQuaternion.from_se3(ma), DualQuaternion.from_se3(mb), tau)
    assert np.allclose(got.to_matrix(), expected.homogeneous, atol=1e-9)


@given(placements, placements)
def test_end_points_and_sign_of_b_do_not_matter(ma, mb):
    a, b = DualQuaternion.from_se3(ma), DualQuaternion.from_se3(mb)
    assert np.allclose(sclerp(a, b, 0.0).to_matrix(), ma.homogeneous, atol=1e-9)
    assert np.allclose(sclerp(a, b, 1.0).to_matrix(), mb.homogeneous, atol=1e-9)
    assert np.allclose(sclerp(a, -b, 0.4).to_matrix(), sclerp(a, b, 0.4).to_matrix(), atol=1e-9)


def test_shortest_path_takes_the_short_way_round():
    a = DualQuaternion.identity()
    b = DualQuaternion.from_pose(np.zeros(3), quat.from_rotation_vector(np.array([0, 0, 2.0])))
    b_far = -b  # same pose; without the flip the power would turn 2 pi - 2 rad the other way
    assert b_far.real[0] < 0
    assert relative_screw(a, b_far).real[0] >= 0
    middle = sclerp(a, b_far, 0.5)
    assert np.isclose(quat.angle_between(a.real, middle.real), 1.0, atol=1e-12)


@given(placements, placements)
def test_screw_path_has_a_constant_twist(ma, mb):
    poses = screw_path(DualQuaternion.from_se3(ma), DualQuaternion.from_se3(mb), 9)
    steps = [pin.log6(p.to_se3().inverse() * q.to_se3()).vector for p, q in zip(poses, poses[1:])]
    for step in steps[1:]:
        assert np.allclose(step, steps[0], atol=1e-8)
    assert np.allclose(poses[-1].to_matrix(), mb.homogeneous, atol=1e-9)


def test_screw_path_needs_two_samples():
    with pytest.raises(ValueError, match='2 samples'):
        screw_path(DualQuaternion.identity(), DualQuaternion.identity(), 1)


@settings(max_examples=20, deadline=None)
@given(ma=placements, mb=placements, seed=st.integers(0, 1000))
def test_distance_from_screw_matches_a_dense_sampling_of_sclerp(ma, mb, seed):
    a, b = DualQuaternion.from_se3(ma), DualQuaternion.from_se3(mb)
    rng = np.random.default_rng(seed)
    dense = np.array([p.position() for p in screw_path(a, b, 4001)])
    points = dense[rng.integers(0, len(dense), 5)] + rng.normal(0.0, 0.05, (5, 3))
    expected = np.linalg.norm(points[:, None] - dense[None], axis=2).min(axis=1).max()
    # The dense samples are at most ~1e-3 m apart: the nearest one is that close to exact.
    assert distance_from_screw(points, a, b) == pytest.approx(expected, abs=2e-3)
    assert distance_from_screw(dense[::400], a, b) < 1e-4


def _to_every_chord(points, a, b):
    """The largest distance of the points to the nearest of all the screw's chords."""
    samples = screw_origin_path(a, b, DISTANCE_SAMPLES + 1)
    heads, chords = samples[:-1], np.diff(samples, axis=0)
    offsets = points[:, None] - heads[None]
    along = np.clip((offsets * chords).sum(-1) / np.maximum((chords * chords).sum(-1), 1e-300),
                    0.0, 1.0)
    gaps = offsets - along[..., None] * chords
    return np.sqrt((gaps * gaps).sum(-1).min(axis=1).max())


@settings(max_examples=40, deadline=None)
@given(ma=placements, mb=placements, seed=st.integers(0, 1000),
       spread=st.sampled_from([0.0, 1e-5, 1e-3, 0.05, 0.5]), count=st.integers(1, 700))
def test_distance_from_screw_is_that_of_every_chord(ma, mb, seed, spread, count):
    # The compiled search (outwards from the last point's nearest chord, stopping where a
    # point cannot raise the answer) gives the answer of every point to every chord, on
    # points near the screw (where most tie) and far from it, in random order. Bugs tried:
    # only the 5 chords around the last nearest one searched (1.39 m for 2.0e-5), a point's
    # search stopped at 4x the largest distance so far (1.80 mm for 1.62).
    a, b = DualQuaternion.from_se3(ma), DualQuaternion.from_se3(mb)
    rng = np.random.default_rng(seed)
    path = screw_origin_path(a, b, 400)
    points = path[rng.integers(0, len(path), count)] + rng.normal(0.0, spread, (count, 3))
    assert distance_from_screw(points, a, b) == pytest.approx(_to_every_chord(points, a, b),
                                                              rel=1e-9, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(ma=placements, mb=placements, turn=st.sampled_from([1.0, 1e-3, 1e-6, 0.0]))
def test_screw_origin_path_matches_pinocchio_exp6(ma, mb, turn):
    # turn scales the relative rotation down to the closed form's series range and to none
    twist = pin.log6(ma.inverse() * mb)
    twist = pin.Motion(twist.linear, turn * twist.angular)
    b = DualQuaternion.from_se3(ma * pin.exp6(twist))
    taus = np.linspace(0.0, 1.0, 11)
    expected = np.array([(ma * pin.exp6(tau * twist)).translation for tau in taus])
    got = screw_origin_path(DualQuaternion.from_se3(ma), b, 11)
    assert np.allclose(got, expected, atol=1e-9)
