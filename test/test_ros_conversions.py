# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Message conversions: (x, y, z, w) order, validation naming the field."""

import math

from dq_planner import InvalidInputError
from dq_planner.ros import conversions as conv
from geometry_msgs.msg import Pose
import numpy as np
import pinocchio as pin
import pytest
from sensor_msgs.msg import JointState


def test_pose_round_trip_uses_geometry_msgs_order():
    rng = np.random.default_rng(81)
    for _ in range(20):
        m = pin.SE3(pin.exp3(rng.uniform(-3, 3, 3)), rng.uniform(-1, 1, 3))
        msg = conv.matrix_to_pose(m.homogeneous)
        xyzw = np.array([msg.orientation.x, msg.orientation.y, msg.orientation.z,
                         msg.orientation.w])
        reference = pin.Quaternion(m.rotation).coeffs()  # Pinocchio stores (x, y, z, w) too
        assert np.allclose(xyzw, reference) or np.allclose(xyzw, -reference)
        assert np.allclose(conv.pose_to_matrix(msg), m.homogeneous, atol=1e-12)


@pytest.mark.parametrize('xyzw, text', [((0, 0, 0, 0), 'zero quaternion'),
                                        ((0, 0, 0, 1.2), 'norm 1.2'),
                                        ((0, math.nan, 0, 1), 'orientation: is not finite')])
def test_bad_orientations(xyzw, text):
    msg = Pose()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = xyzw
    with pytest.raises(InvalidInputError, match=text):
        conv.pose_to_matrix(msg, 'goal.pose')


def test_joint_states_by_name():
    msg = JointState(name=['b', 'a', 'extra'], position=[2.0, 1.0, 9.0])
    assert np.allclose(conv.chain_positions(conv.joint_positions(msg), ('a', 'b')), [1.0, 2.0])
    with pytest.raises(InvalidInputError, match='missing chain joints: c'):
        conv.chain_positions(conv.joint_positions(msg), ('a', 'c'))
    with pytest.raises(InvalidInputError, match='2 names but 1 positions'):
        conv.joint_positions(JointState(name=['a', 'b'], position=[1.0]))
    with pytest.raises(InvalidInputError, match='appears twice'):
        conv.joint_positions(JointState(name=['a', 'a'], position=[1.0, 2.0]))


def test_durations():
    for seconds in (0.0, 1e-9, 0.25, 12.345678901):
        assert conv.duration_to_seconds(conv.seconds_to_duration(seconds)) == \
            pytest.approx(seconds, abs=1e-9)
