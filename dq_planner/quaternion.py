# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Unit-quaternion helpers on plain numpy arrays.

Convention, used everywhere in dq_planner: a quaternion is a float array of shape (4,)
stored scalar first, ``(w, x, y, z)``. geometry_msgs and Pinocchio store ``(x, y, z, w)``;
they are converted only through :func:`wxyz_from_xyzw` and :func:`xyzw_from_wxyz`.
"""

import math

import numpy as np

try:
    # The compiled kernel holds the one quaternion-from-matrix and rotation-angle formulas.
    from dq_planner.step_kernel import quaternion_from_rotation, rotation_angle
except ModuleNotFoundError as missing:  # e.g. imported from the source tree, not install/
    raise ImportError(
        'dq_planner.step_kernel, the compiled part of dq_planner, is not built here: build '
        "the package ('make setup' or colcon build) and import it from the install space "
        "('source env.sh')") from missing


# Below this norm of the vector part a rotation is treated as the identity [-].
SMALL_ANGLE = 1e-9


def multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Return the Hamilton product ``p q`` of two (w, x, y, z) quaternions."""
    # Python floats: scalar arithmetic on numpy elements is several times slower.
    pw, px, py, pz = np.asarray(p, dtype=float).tolist()
    qw, qx, qy, qz = np.asarray(q, dtype=float).tolist()
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])


def conjugate(q: np.ndarray) -> np.ndarray:
    """Return ``q* = (w, -x, -y, -z)``, the inverse of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def angle_between(p: np.ndarray, q: np.ndarray) -> float:
    """Return the rotation angle [rad] in [0, pi] taking unit quaternion p to q."""
    w, x, y, z = multiply(q, conjugate(p)).tolist()
    return rotation_angle(w, math.sqrt(x * x + y * y + z * z))


def from_rotation_vector(omega: np.ndarray) -> np.ndarray:
    """Return the unit quaternion of the rotation vector ``omega`` [rad] (axis times angle)."""
    theta = float(np.linalg.norm(omega))
    # sin(theta/2)/theta written with np.sinc, which is exact at theta = 0.
    return np.concatenate(([np.cos(0.5 * theta)], 0.5 * np.sinc(theta / (2.0 * np.pi)) * omega))


def to_rotation_vector(q: np.ndarray) -> np.ndarray:
    """Return the rotation vector [rad] of unit quaternion q, angle in [0, 2 pi)."""
    s = float(np.linalg.norm(q[1:]))
    theta = 2.0 * np.arctan2(s, q[0])
    if s < SMALL_ANGLE and q[0] > 0.0:
        return (2.0 / q[0]) * q[1:]  # theta / s -> 2 / w as s -> 0
    if s == 0.0:
        raise ValueError('rotation vector of q = -1 (a full turn) has no axis; negate q first')
    return (theta / s) * q[1:]


def from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (w >= 0) of a 3x3 rotation matrix (Shepperd's method)."""
    q = quaternion_from_rotation(np.asarray(rotation, dtype=float))
    norm = math.sqrt(float(q @ q))
    return q * (-1.0 / norm if q[0] < 0.0 else 1.0 / norm)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Return the 3x3 rotation matrix of unit quaternion q."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def wxyz_from_xyzw(q_xyzw: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from (x, y, z, w) (ROS, Pinocchio) to (w, x, y, z)."""
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]], dtype=float)


def xyzw_from_wxyz(q_wxyz: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from (w, x, y, z) to (x, y, z, w) (ROS, Pinocchio)."""
    return np.array([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]], dtype=float)
