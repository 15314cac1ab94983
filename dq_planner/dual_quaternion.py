# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Unit dual quaternions for rigid-body poses.

Conventions (shared by every docstring of this module):

- A dual quaternion is ``A = r + eps d`` with ``eps**2 = 0``; ``real`` (r) and ``dual`` (d)
  are (w, x, y, z) arrays of shape (4,).
- A pose ``aMb`` (b's coordinates mapped into a, rotation quaternion ``r``, position
  ``p`` in metres) is ``r + (eps/2) p r`` with p a pure quaternion; back, ``p = 2 d r*``.
- ``conjugate()`` is the quaternion conjugate of both parts, ``r* + eps d*``; for a unit
  dual quaternion it is the inverse. (The seed notes' page 6 ``r* - eps d*`` is a
  different conjugate, :meth:`DualQuaternion.combined_conjugate`, and not the inverse.)
- ``log`` returns ``0.5 * (omega + eps rho)`` as the 6-vector ``(omega, rho)``: omega is
  the rotation vector [rad] and rho the translation-like part [m], so that for a screw of
  angle theta, pitch distance d, unit axis l and moment m: ``omega = theta l``,
  ``rho = d l + theta m``. A pure translation t has ``omega = 0``, ``rho = t``.
"""

from __future__ import annotations

from collections.abc import Sequence

from dq_planner import quaternion as quat
import numpy as np
import pinocchio as pin


# Tolerance on |r| - 1 and r . d for a dual quaternion to count as unit [-].
UNIT_TOLERANCE = 1e-9
# Below this rotation angle [rad] the series forms of exp/log are used.
SERIES_ANGLE = 1e-4


def _half_sinc(theta: float) -> float:
    """Return sin(theta/2)/theta, exact at 0."""
    return 0.5 * float(np.sinc(theta / (2.0 * np.pi)))


def _cross_coefficient(theta: float) -> float:
    """Return (cos(theta/2)/2 - sin(theta/2)/theta) / theta**2, with its series near 0."""
    if theta < SERIES_ANGLE:
        return -1.0 / 24.0 + theta * theta / 960.0
    return (0.5 * np.cos(0.5 * theta) - _half_sinc(theta)) / (theta * theta)


class DualQuaternion:
    """A dual quaternion ``real + eps dual``; see the module docstring for conventions."""

    __slots__ = ('real', 'dual')

    def __init__(self, real: np.ndarray, dual: np.ndarray) -> None:
        self.real = np.asarray(real, dtype=float).reshape(4)
        self.dual = np.asarray(dual, dtype=float).reshape(4)

    # -- construction and conversion -------------------------------------------------
    @classmethod
    def identity(cls) -> DualQuaternion:
        """Return the identity pose."""
        return cls(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(4))

    @classmethod
    def from_pose(cls, position: np.ndarray, rotation: np.ndarray) -> DualQuaternion:
        """Return the pose of ``position`` [m] and unit quaternion ``rotation`` (w, x, y, z)."""
        r = np.asarray(rotation, dtype=float)
        t = np.concatenate(([0.0], np.asarray(position, dtype=float)))
        return cls(r, 0.5 * quat.multiply(t, r))

    @classmethod
    def from_matrix(cls, pose: np.ndarray) -> DualQuaternion:
        """Return the pose of a 4x4 homogeneous matrix (metres)."""
        return cls.from_pose(pose[:3, 3], quat.from_matrix(pose[:3, :3]))

    @classmethod
    def from_se3(cls, placement: pin.SE3) -> DualQuaternion:
        """Return the pose of a Pinocchio ``SE3``."""
        return cls.from_pose(placement.translation, quat.from_matrix(placement.rotation))

    @classmethod
    def exp(cls, twist: np.ndarray) -> DualQuaternion:
        """Return the exponential of ``0.5 * (omega + eps rho)``, twist = (omega, rho) (6,)."""
        omega = np.asarray(twist[:3], dtype=float)
        rho = np.asarray(twist[3:], dtype=float)
        theta = float(np.linalg.norm(omega))
        k = _half_sinc(theta)
        w_dot_r = float(omega @ rho)
        real = np.concatenate(([np.cos(0.5 * theta)], k * omega))
        dual = np.concatenate(([-0.5 * w_dot_r * k],
                               k * rho + (w_dot_r * _cross_coefficient(theta)) * omega))
        return cls(real, dual)

    def position(self) -> np.ndarray:
        """Return the translation [m] of a unit dual quaternion, ``2 d r*``."""
        return 2.0 * quat.multiply(self.dual, quat.conjugate(self.real))[1:]

    def to_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (position [m], rotation (w, x, y, z)) of a unit dual quaternion."""
        return self.position(), self.real.copy()

    def to_matrix(self) -> np.ndarray:
        """Return the 4x4 homogeneous matrix of a unit dual quaternion."""
        m = np.eye(4)
        m[:3, :3] = quat.to_matrix(self.real)
        m[:3, 3] = self.position()
        return m

    def to_se3(self) -> pin.SE3:
        """Return the Pinocchio ``SE3`` of a unit dual quaternion."""
        return pin.SE3(quat.to_matrix(self.real), self.position())

    # -- algebra ---------------------------------------------------------------------
    def __mul__(self, other: DualQuaternion) -> DualQuaternion:
        """Return the product ``(r1 + eps d1)(r2 + eps d2) = r1 r2 + eps (r1 d2 + d1 r2)``."""
        return DualQuaternion(
            quat.multiply(self.real, other.real),
            quat.multiply(self.real, other.dual) + quat.multiply(self.dual, other.real))

    def __neg__(self) -> DualQuaternion:
        """Return ``-A``, the same pose as A."""
        return DualQuaternion(-self.real, -self.dual)

    def __repr__(self) -> str:
        """Return the components, real part first."""
        return f'DualQuaternion(real={self.real.tolist()}, dual={self.dual.tolist()})'

    def conjugate(self) -> DualQuaternion:
        """Return ``r* + eps d*``, the inverse of a unit dual quaternion."""
        return DualQuaternion(quat.conjugate(self.real), quat.conjugate(self.dual))

    def combined_conjugate(self) -> DualQuaternion:
        """Return ``r* - eps d*``, the conjugate used to transform points (not the inverse)."""
        return DualQuaternion(quat.conjugate(self.real), -quat.conjugate(self.dual))

    def norm_squared(self) -> tuple[float, float]:
        """Return the dual number ``A A* = a + eps b`` as (a, b) = (|r|^2, 2 r . d)."""
        return float(self.real @ self.real), 2.0 * float(self.real @ self.dual)

    def inverse(self) -> DualQuaternion:
        """Return ``A^-1 = A* / (A A*)``; raises ZeroDivisionError for a zero real part."""
        a, b = self.norm_squared()
        if a == 0.0:
            raise ZeroDivisionError('a dual quaternion with a zero real part has no inverse')
        conj = self.conjugate()
        return DualQuaternion(conj.real / a, conj.dual / a - conj.real * (b / (a * a)))

    def is_unit(self, tolerance: float = UNIT_TOLERANCE) -> bool:
        """Return whether |r| = 1 and r . d = 0 within ``tolerance``."""
        a, b = self.norm_squared()
        return abs(a - 1.0) <= tolerance and abs(b) <= tolerance

    def log(self) -> np.ndarray:
        """Return the 6-vector ``(omega, rho)`` with ``A = exp(0.5 (omega + eps rho))``.

        A must be a unit dual quaternion; the rotation angle lies in [0, 2 pi) and is
        ill-defined only at a real part of exactly -1.
        """
        omega = quat.to_rotation_vector(self.real)
        theta = float(np.linalg.norm(omega))
        k = _half_sinc(theta)
        w_dot_r = -2.0 * self.dual[0] / k
        rho = (self.dual[1:] - (w_dot_r * _cross_coefficient(theta)) * omega) / k
        return np.concatenate((omega, rho))

    def power(self, t: float) -> DualQuaternion:
        """Return ``A^t = exp(t log A)``: the screw of A scaled to ``t`` of its angle and pitch."""
        return DualQuaternion.exp(t * self.log())


class StackedPoses(Sequence[DualQuaternion]):
    """Unit dual quaternions kept as stacked poses ``gamma = [p; a]`` (k, 7), read one by one.

    p is the position [m], a the unit quaternion (w, x, y, z). Indexing makes the
    DualQuaternion of a row; ``gammas`` is the array itself. A plan's tip poses travel
    between processes this way: one array, not k objects.
    """

    __slots__ = ('gammas',)

    def __init__(self, gammas: np.ndarray) -> None:
        self.gammas = np.asarray(gammas, dtype=float).reshape(-1, 7)

    def __len__(self) -> int:
        """Return the number of poses."""
        return len(self.gammas)

    def __getitem__(self, index: int | slice) -> DualQuaternion | StackedPoses:
        """Return the pose at ``index`` (a StackedPoses of a slice)."""
        if isinstance(index, slice):
            return StackedPoses(self.gammas[index])
        gamma = self.gammas[index]
        return DualQuaternion.from_pose(gamma[:3], gamma[3:])


def poses_from_gammas(gammas: np.ndarray) -> StackedPoses:
    """Return the unit dual quaternions of stacked poses ``gamma = [p; a]`` (k, 7)."""
    return StackedPoses(gammas)


def gammas_from_poses(poses: Sequence[DualQuaternion]) -> np.ndarray:
    """Return the stacked poses ``gamma = [p; a]`` (k, 7) of unit dual quaternions.

    The inverse of :func:`poses_from_gammas`: p = vec(2 d a*) [m], a the real part
    (w, x, y, z); vectorised over the poses (this runs after every plan).
    """
    if isinstance(poses, StackedPoses):
        return poses.gammas
    reals = np.array([pose.real for pose in poses], dtype=float).reshape(-1, 4)
    duals = np.array([pose.dual for pose in poses], dtype=float).reshape(-1, 4)
    w, v, dw, dv = reals[:, :1], reals[:, 1:], duals[:, :1], duals[:, 1:]
    return np.hstack((2.0 * (w * dv - dw * v + np.cross(v, dv)), reals))
