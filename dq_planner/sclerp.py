# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Screw linear interpolation (ScLERP) of unit dual quaternions.

``sclerp(a, b, tau) = a (a^-1 b)^tau`` moves along the single screw that takes pose a to
pose b, with a constant twist in tau. ``a^-1 b`` is put on the shortest path (non-negative
real scalar) before the power, since ``D`` and ``-D`` are the same relative pose.
"""

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.polyline_kernel import largest_distance
import numpy as np
import pinocchio as pin


# Below this rotation angle [rad] of the whole screw, screw_origin_path uses its series.
SERIES_ANGLE = 1e-4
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


def screw_origin_path(a: DualQuaternion, b: DualQuaternion, samples: int) -> np.ndarray:
    """Return (samples, 3) positions [m] of the tip origin at evenly spaced tau on a -> b.

    The screw is Pinocchio's ``a exp6(tau log6(a^-1 b))`` (the same as ScLERP's); the
    translation of ``exp6(tau (v, w))`` is written out in closed form and vectorised,
    ``tau v + (1 - cos tau theta) / theta^2 (w x v) + (tau theta - sin tau theta) / theta^3
    (w x (w x v))`` with theta = |w|, and its series below SERIES_ANGLE.
    """
    start = pin.SE3(a.to_matrix())
    twist = pin.log6(start.inverse() * pin.SE3(b.to_matrix()))
    v, w = twist.linear, twist.angular
    theta = float(np.linalg.norm(w))
    tau = np.linspace(0.0, 1.0, samples)
    if theta < SERIES_ANGLE:
        c1 = tau ** 2 / 2.0 - tau ** 4 * theta ** 2 / 24.0
        c2 = tau ** 3 / 6.0 - tau ** 5 * theta ** 2 / 120.0
    else:
        c1 = (1.0 - np.cos(tau * theta)) / theta ** 2
        c2 = (tau * theta - np.sin(tau * theta)) / theta ** 3
    w_v = np.cross(w, v)
    local = tau[:, None] * v + c1[:, None] * w_v + c2[:, None] * np.cross(w, w_v)
    return local @ start.rotation.T + start.translation


def distance_from_screw(positions: np.ndarray, a: DualQuaternion, b: DualQuaternion) -> float:
    """Return the largest distance [m] of the points ``positions`` (k, 3) from the screw a -> b.

    The path of the screw's origin is sampled at DISTANCE_SAMPLES + 1 poses
    (:func:`screw_origin_path`) and each point is measured to the nearest of its chords
    (compiled: this runs after every plan).
    """
    return largest_distance(positions, screw_origin_path(a, b, DISTANCE_SAMPLES + 1))
