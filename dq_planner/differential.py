# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The seed notes' differential kinematics of a pose ``gamma = [p; a]`` in R^7.

p is the tip position [m] and a its unit quaternion (w, x, y, z), both in the base frame.

- ``omega_s = 2 J1(a) adot`` (notes page 3),
- ``[v_s; omega_s] = J2(p, a) [pdot; adot]`` with ``J2 = [[I, 2 hat(p) J1], [0, 2 J1]]``
  (page 9), where ``v_s = pdot + p x omega_s`` is the spatial linear velocity,
- the joint step solves ``J_s dtheta = J2 dgamma`` (page 10).

The solver works on that equation premultiplied by ``X(p)^-1``, ``X = [[I, hat(p)], [0, I]]``,
which changes the reference point from the base origin to the tip: ``X^-1 J_s`` is the tip
Jacobian ``[pdot; omega]`` and ``X^-1 J2 dgamma = [dp; 2 J1 da]``. For a full-rank Jacobian
the step is the same; the residual then weighs tip position and rotation errors, which is
what bounded and damped steps should trade off.
"""

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion
import numpy as np


def j1(a: np.ndarray) -> np.ndarray:
    """Return the 3x4 matrix J1 with ``omega_s = 2 J1(a) adot`` for unit quaternion a."""
    q0, q1, q2, q3 = a
    return np.array([[-q1, q0, -q3, q2],
                     [-q2, q3, q0, -q1],
                     [-q3, -q2, q1, q0]])


def hat(v: np.ndarray) -> np.ndarray:
    """Return the 3x3 skew-symmetric matrix of v: its product with w is the cross product."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def j2(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Return the 6x7 matrix J2 with ``[v_s; omega_s] = J2 [pdot; adot]``."""
    out = np.zeros((6, 7))
    two_j1 = 2.0 * j1(a)
    out[:3, :3] = np.eye(3)
    out[:3, 3:] = hat(p) @ two_j1
    out[3:, 3:] = two_j1
    return out


def gamma(pose: DualQuaternion) -> np.ndarray:
    """Return ``gamma = [p; a]`` (7,) of a unit dual quaternion."""
    return np.concatenate((pose.position(), pose.real))


def gamma_step(p: np.ndarray, a: np.ndarray, target: DualQuaternion) -> np.ndarray:
    """Return ``gamma(target) - [p; a]`` with the target quaternion in a's hemisphere."""
    a_next = target.real if target.real @ a >= 0.0 else -target.real
    return np.concatenate((target.position() - p, a_next - a))


def tip_twist(a: np.ndarray, dgamma: np.ndarray) -> np.ndarray:
    """Return ``X(p)^-1 J2 dgamma = [dp; 2 J1(a) da]``, the step the tip Jacobian must meet."""
    return np.concatenate((dgamma[:3], 2.0 * (j1(a) @ dgamma[3:])))


def pose_error(pose: DualQuaternion, goal: DualQuaternion) -> tuple[float, float]:
    """Return (position error [m], orientation error [rad]) between two poses."""
    return (float(np.linalg.norm(goal.position() - pose.position())),
            quat.angle_between(pose.real, goal.real))
