# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The last check before a trajectory reaches a controller.

The node runs :func:`check_trajectory` on the arrays read back from the very message it is
about to publish; a trajectory that fails is not published, and the reason is logged.
"""

from __future__ import annotations

from dq_planner.errors import DqPlannerError
import numpy as np


# Slack on velocity limits for round-off [-] (relative).
VELOCITY_SLACK = 1e-9
# Largest final velocity that counts as at rest [rad/s or m/s].
REST_VELOCITY = 1e-12
# Samples per segment at which the controller's cubic interpolation is checked [-].
INTERPOLATION_SAMPLES = np.linspace(0.0, 1.0, 9)[1:-1]
# Slack on the interpolated positions for round-off [rad or m].
INTERPOLATION_SLACK = 1e-9


class UnsafeTrajectoryError(DqPlannerError):
    """A trajectory failed the pre-publication check; ``reason`` says which rule."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f'unsafe trajectory, not published: {reason}')


def check_trajectory(joint_names: tuple[str, ...], times: np.ndarray, positions: np.ndarray,
                     velocities: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                     velocity_limits: np.ndarray, max_joint_jump: float) -> None:
    """Raise UnsafeTrajectoryError unless the trajectory is safe to execute.

    Rules: matching shapes; finite numbers; every position within [lower, upper], and so
    the cubic Hermite interpolation between points that joint_trajectory_controller
    executes; every velocity within its limit; no joint moving more than
    ``max_joint_jump`` (rad or m) between consecutive points; times strictly increasing
    from >= 0; at rest at the end.
    """
    dof = len(joint_names)
    k = len(times)
    if k == 0:
        raise UnsafeTrajectoryError('the trajectory has no points')
    if positions.shape != (k, dof) or velocities.shape != (k, dof):
        raise UnsafeTrajectoryError(f'expected {k} points of {dof} positions and velocities, got '
                                    f'{positions.shape} and {velocities.shape}')
    for name, values in (('time', times), ('position', positions), ('velocity', velocities)):
        if not np.all(np.isfinite(values)):
            raise UnsafeTrajectoryError(f'a {name} is not a finite number')
    outside = (positions < lower) | (positions > upper)
    if outside.any():
        point, joint = np.argwhere(outside)[0]
        raise UnsafeTrajectoryError(
            f'point {point}: {joint_names[joint]} = {positions[point, joint]:.6g} is outside '
            f'[{lower[joint]:.6g}, {upper[joint]:.6g}]')
    too_fast = np.abs(velocities) > velocity_limits * (1.0 + VELOCITY_SLACK)
    if too_fast.any():
        point, joint = np.argwhere(too_fast)[0]
        raise UnsafeTrajectoryError(
            f'point {point}: {joint_names[joint]} velocity {velocities[point, joint]:.6g} exceeds '
            f'its limit {velocity_limits[joint]:.6g}')
    if k > 1:
        jumps = np.abs(np.diff(positions, axis=0))
        if jumps.max() > max_joint_jump:
            point, joint = np.unravel_index(int(np.argmax(jumps)), jumps.shape)
            raise UnsafeTrajectoryError(
                f'{joint_names[joint]} jumps {jumps[point, joint]:.6g} between points {point} and '
                f'{point + 1} (bound {max_joint_jump:.6g})')
        if times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
            raise UnsafeTrajectoryError('time_from_start is not strictly increasing from 0')
        _check_interpolation(joint_names, times, positions, velocities, lower, upper)
    if np.abs(velocities[-1]).max() > REST_VELOCITY:
        raise UnsafeTrajectoryError('the final point is not at rest (non-zero velocity)')


def _check_interpolation(joint_names: tuple[str, ...], times: np.ndarray, positions: np.ndarray,
                         velocities: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    """Raise unless the cubic Hermite segments between the points stay within the limits."""
    dt = np.diff(times)[:, None]
    p0, p1, v0, v1 = positions[:-1], positions[1:], velocities[:-1] * dt, velocities[1:] * dt
    for s in INTERPOLATION_SAMPLES:
        s2, s3 = s * s, s * s * s
        q = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (3 * s2 - 2 * s3) * p1
             + (s3 - s2) * v1)
        outside = (q < lower - INTERPOLATION_SLACK) | (q > upper + INTERPOLATION_SLACK)
        if outside.any():
            segment, joint = np.argwhere(outside)[0]
            raise UnsafeTrajectoryError(
                f'between points {segment} and {segment + 1} the interpolated '
                f'{joint_names[joint]} reaches {q[segment, joint]:.6g}, outside '
                f'[{lower[joint]:.6g}, {upper[joint]:.6g}]')
