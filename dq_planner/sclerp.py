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
import pinocchio as pin


# Screw samples of :func:`distance_from_screw`: the chords of a screw cut in this many
# pieces stay within 1e-5 of its length's helix for turns up to pi [-].
DISTANCE_SAMPLES = 200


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


def distance_from_screw(positions: np.ndarray, a: DualQuaternion, b: DualQuaternion) -> float:
    """Return the largest distance [m] of the points ``positions`` (k, 3) from the screw a -> b.

    The path of the screw's origin is sampled at DISTANCE_SAMPLES + 1 poses by Pinocchio's
    SE3 exponential (``a exp(tau log(a^-1 b))``, the same screw as ScLERP's) and each point
    is measured to the nearest of its chords. Vectorised: this runs after every plan.
    """
    start = pin.SE3(a.to_matrix())
    twist = pin.log6(start.inverse() * pin.SE3(b.to_matrix()))
    samples = np.array([(start * pin.exp6(tau * twist)).translation
                        for tau in np.linspace(0.0, 1.0, DISTANCE_SAMPLES + 1)])
    heads, chords = samples[:-1], np.diff(samples, axis=0)
    lengths = np.maximum(np.einsum('ij,ij->i', chords, chords), 1e-300)
    offsets = positions[:, None, :] - heads[None, :, :]
    along = np.clip(np.einsum('kij,ij->ki', offsets, chords) / lengths, 0.0, 1.0)
    gaps = offsets - along[:, :, None] * chords[None, :, :]
    return float(np.sqrt(np.einsum('kij,kij->ki', gaps, gaps).min(axis=1)).max())
