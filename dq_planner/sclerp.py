# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Screw linear interpolation (ScLERP) of unit dual quaternions.

``sclerp(a, b, tau) = a (a^-1 b)^tau`` moves along the single screw that takes pose a to
pose b, with a constant twist in tau. ``a^-1 b`` is put on the shortest path (non-negative
real scalar) before the power, since ``D`` and ``-D`` are the same relative pose.
"""

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion
import numpy as np


def relative_screw(a: DualQuaternion, b: DualQuaternion) -> DualQuaternion:
    """Return ``a^-1 b`` on the shortest path (real scalar >= 0); a, b unit."""
    d = a.conjugate() * b
    return -d if d.real[0] < 0.0 else d


def sclerp(a: DualQuaternion, b: DualQuaternion, tau: float) -> DualQuaternion:
    """Return the pose a fraction ``tau`` in [0, 1] along the screw from a to b."""
    return a * relative_screw(a, b).power(tau)


def screw_path(a: DualQuaternion, b: DualQuaternion, samples: int) -> list[DualQuaternion]:
    """Return ``samples`` (>= 2) poses evenly spaced in tau along the screw from a to b."""
    if samples < 2:
        raise ValueError(f'screw_path needs at least 2 samples, got {samples}')
    twist = relative_screw(a, b).log()
    return [a * DualQuaternion.exp(tau * twist) for tau in np.linspace(0.0, 1.0, samples)]


def screw_deviation(poses: list[DualQuaternion], a: DualQuaternion, b: DualQuaternion,
                    resolution: float = 5e-4) -> tuple[np.ndarray, np.ndarray]:
    """Return each pose's distance [m] and rotation angle [rad] from the screw a -> b.

    The screw is sampled so that neighbouring samples are at most ``resolution`` metres
    and radians apart; a pose is compared with its nearest sample by position, and the
    rotation is measured against that sample.
    """
    twist = relative_screw(a, b).log()
    extent = max(float(np.linalg.norm(twist[3:])), float(np.linalg.norm(twist[:3])))
    samples = screw_path(a, b, max(2, int(np.ceil(extent / resolution)) + 1))
    ideal = np.array([s.position() for s in samples])
    rotations = np.array([s.real for s in samples])
    distances = np.empty(len(poses))
    angles = np.empty(len(poses))
    for i, pose in enumerate(poses):
        gaps = np.linalg.norm(ideal - pose.position(), axis=1)
        nearest = int(np.argmin(gaps))
        distances[i] = gaps[nearest]
        angles[i] = quat.angle_between(rotations[nearest], pose.real)
    return distances, angles
