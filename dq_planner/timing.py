# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Time a joint path within velocity and acceleration limits (TOPP-RA, by toppra).

The path's configurations are kept as planned (each was checked against the limits and by
forward kinematics; only ones within 0.1 mrad of their neighbour are dropped); toppra gives
the fastest path velocity at each of them, from which the times and joint velocities
follow. The trajectory starts and ends at rest.
"""

from __future__ import annotations

from dataclasses import dataclass
import logging

from dq_planner.config import TimingConfig
from dq_planner.errors import DqPlannerError, InvalidInputError
import numpy as np


# Consecutive grid points closer than this [path length] are one point.
DUPLICATE_DISTANCE = 1e-9
# Waypoints closer than this [rad or m] to the previous one are dropped (the last is kept):
# the loop's final convergence steps are micro-radians and would only add microsecond stages.
MIN_WAYPOINT_SPACING = 1e-4
# toppra needs a few grid points even for a short path.
MIN_GRID_POINTS = 5

logging.getLogger('toppra').setLevel(logging.WARNING)


class TimingError(DqPlannerError):
    """toppra found no time parametrization (should not happen for a path at rest ends)."""


@dataclass
class TimedTrajectory:
    """Joint trajectory sampled at the path's configurations.

    Attributes:
        times: (k,) time from start [s], 0 first, strictly increasing.
        positions: (k, dof) joint coordinates [rad or m].
        velocities: (k, dof) [rad/s or m/s]; zero at both ends.
        accelerations: (k, dof) [rad/s^2 or m/s^2].
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last point [s]."""
        return float(self.times[-1])


def acceleration_limits(dof: int, given: list[float] | np.ndarray, default: float) -> np.ndarray:
    """Return per-joint acceleration limits: ``given`` (one per joint), or ``default`` if empty."""
    given = np.asarray(given, dtype=float)
    if given.size == 0:
        return np.full(dof, default)
    if given.shape != (dof,) or not np.all(np.isfinite(given)) or np.any(given <= 0):
        raise InvalidInputError('acceleration_limits',
                                f'expected {dof} positive numbers, got {given.tolist()}')
    return given


def time_parametrize(path: np.ndarray, velocity_limits: np.ndarray,
                     acceleration_limits: np.ndarray,
                     config: TimingConfig | None = None) -> TimedTrajectory:
    """Return the fastest trajectory through ``path`` (k, dof) within the scaled limits."""
    config = config or TimingConfig()
    path = _spaced(np.asarray(path, dtype=float))
    dof = path.shape[1]
    if len(path) == 1:
        zeros = np.zeros((1, dof))
        return TimedTrajectory(np.zeros(1), path, zeros, zeros.copy())
    # Imported on first use: toppra imports matplotlib.pyplot and scipy (about 1 s), which
    # the node process and the IK process never need.
    import toppra
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator
    path = _dense_enough(path)
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    geometric = toppra.SplineInterpolator(arc, path)
    # toppra's own grid refines where the path bends; the waypoints are added to it so that
    # the solution can be read off at exactly the planned configurations.
    grid = np.union1d(arc, toppra.interpolator.propose_gridpoints(geometric))
    grid = grid[np.concatenate(([True], np.diff(grid) > DUPLICATE_DISTANCE))]
    at_waypoints = np.searchsorted(grid, arc - 0.5 * DUPLICATE_DISTANCE)
    velocity = velocity_limits * config.velocity_scaling
    acceleration = acceleration_limits * config.acceleration_scaling
    instance = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(np.column_stack((-velocity, velocity))),
         toppra.constraint.JointAccelerationConstraint(
             np.column_stack((-acceleration, acceleration)))],
        geometric, gridpoints=grid)
    sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)) or not np.all(np.isfinite(sdd)):
        raise TimingError('toppra found no time parametrization of the path')
    sd = np.maximum(sd, 0.0)
    # Constant path acceleration on each stage: dt = 2 ds / (sd_i + sd_i+1).
    durations = 2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], np.finfo(float).tiny)
    times = np.concatenate(([0.0], np.cumsum(durations)))[at_waypoints]
    sd = sd[at_waypoints]
    sdd = np.concatenate((sdd, [sdd[-1]]))[at_waypoints]
    tangent = geometric(arc, 1)
    velocities = tangent * sd[:, None]
    accelerations = geometric(arc, 2) * (sd * sd)[:, None] + tangent * sdd[:, None]
    # toppra meets the limits up to its solver tolerance; never hand out more than the limit.
    velocities = np.clip(velocities, -velocity, velocity)
    velocities[0] = velocities[-1] = 0.0
    return TimedTrajectory(times, path, monotone_velocities(times, path, velocities),
                           accelerations)


def monotone_velocities(times: np.ndarray, positions: np.ndarray,
                        velocities: np.ndarray) -> np.ndarray:
    """Return velocities for which the cubic Hermite between points stays between them.

    joint_trajectory_controller interpolates position and velocity with cubic Hermite
    segments; with spline velocities those can swing past a point and out of the joint
    limits. Fritsch-Carlson's conditions prevent it: zero velocity where a joint reverses,
    the segment's sign, and at most three times the segment's slope. Speeds only shrink.
    """
    out = velocities.copy()
    slopes = np.diff(positions, axis=0) / np.diff(times)[:, None]  # (k-1, dof)
    before, after = slopes[:-1], slopes[1:]
    interior = out[1:-1]
    same_way = (before * after > 0) & (interior * before > 0)
    bound = 3.0 * np.minimum(np.abs(before), np.abs(after))
    out[1:-1] = np.where(same_way, np.clip(interior, -bound, bound), 0.0)
    return out


def _spaced(path: np.ndarray) -> np.ndarray:
    """Return the waypoints at least MIN_WAYPOINT_SPACING apart, first and last kept."""
    kept = [path[0]]
    for q in path[1:-1]:
        if np.linalg.norm(q - kept[-1]) >= MIN_WAYPOINT_SPACING:
            kept.append(q)
    if len(path) > 1:
        if len(kept) > 1 and np.linalg.norm(path[-1] - kept[-1]) < MIN_WAYPOINT_SPACING:
            kept[-1] = path[-1]
        elif np.linalg.norm(path[-1] - kept[-1]) > DUPLICATE_DISTANCE:
            kept.append(path[-1])
    return np.array(kept)


def _dense_enough(path: np.ndarray) -> np.ndarray:
    """Insert straight-line points (inside the limits: the box is convex) into a short path."""
    if len(path) >= MIN_GRID_POINTS:
        return path
    pieces = [np.linspace(a, b, MIN_GRID_POINTS, endpoint=False) for a, b in zip(path, path[1:])]
    return np.vstack(pieces + [path[-1:]])
