# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Time a joint path within velocity and acceleration limits (TOPP-RA).

The path's configurations are kept as planned (each was checked against the limits and by
forward kinematics; only ones within 0.1 mrad of their neighbour are dropped); TOPP-RA
(toppra's cubic spline through them, its two passes compiled in
:mod:`dq_planner.topp_kernel`) gives the fastest path velocity at each of them, from which
the times and joint velocities follow. The trajectory starts and ends at rest, and then
meets the trajectory contract (:mod:`dq_planner.trajectory_contract`): the cubic
joint_trajectory_controller runs between the points stays within the position, velocity
and acceleration limits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import importlib
import logging
import sys
import types

from dq_planner.config import TimingConfig
from dq_planner.errors import DqPlannerError, InvalidInputError
from dq_planner.topp_kernel import time_optimal_speeds
from dq_planner.trajectory_contract import fit_to_limits, Limits
import numpy as np


# Consecutive grid points closer than this [path length] are one point.
DUPLICATE_DISTANCE = 1e-9
# Waypoints closer than this [rad or m] to the previous one are dropped (the last is kept):
# the loop's final convergence steps are micro-radians and would only add microsecond stages.
MIN_WAYPOINT_SPACING = 1e-4
# Interpolation error bound [rad or m] of toppra's grid: its default, 1e-4, took twice the
# time on the planner's paths for durations within 2 % (bench/results/timing.md); the
# controller's cubic is fitted to the limits afterwards either way.
GRID_ERROR = 1e-3
# A path turning by more than this [rad] in joint space at a point stops there when asked
# (stop_at_corners): the controller's cubic cut a Cartesian square's corner by 1.7 mm.
CORNER_ANGLE = np.radians(10.0)
# toppra needs a few grid points even for a short path.
MIN_GRID_POINTS = 5

logging.getLogger('toppra').setLevel(logging.WARNING)


class _DeferredModule(types.ModuleType):
    """A stand-in for a module, which imports the real one when an attribute is read."""

    def __getattr__(self, attribute: str) -> object:
        if sys.modules.get(self.__name__) is self:
            del sys.modules[self.__name__]
            importlib.import_module(self.__name__)
        return getattr(sys.modules[self.__name__], attribute)


def import_toppra() -> types.ModuleType:
    """Import toppra (its path spline is used here), leaving matplotlib.pyplot out.

    toppra 0.6 imports matplotlib.pyplot at the top of its algorithm module, for plotting
    helpers that are never called here: 0.4 s and 16 MiB in each process that times (the
    core server and the processes it forks share toppra). Until something reads one of
    its attributes, pyplot is a stand-in that then imports it.
    """
    if 'toppra' not in sys.modules and 'matplotlib.pyplot' not in sys.modules:
        sys.modules['matplotlib.pyplot'] = _DeferredModule('matplotlib.pyplot')
    import toppra
    return toppra


class TimingError(DqPlannerError):
    """TOPP-RA found no time parametrization (should not happen for a path at rest ends)."""


@dataclass
class TimedTrajectory:
    """Joint trajectory sampled at the path's configurations (the contract's fields).

    Attributes:
        times: (k,) time from start [s], 0 first, strictly increasing.
        positions: (k, dof) joint coordinates [rad or m].
        velocities: (k, dof) [rad/s or m/s]; zero at both ends.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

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
                     acceleration_limits: np.ndarray, config: TimingConfig | None = None,
                     position_limits: tuple[np.ndarray, np.ndarray] | None = None,
                     stop_at_corners: bool = False,
                     rests: tuple[int, ...] = ()) -> TimedTrajectory:
    """Return a trajectory through ``path`` (k, dof) within the scaled limits.

    :func:`toppra_timing`, then slowed as far as the controller's cubic between the points
    needs to stay within every limit (:func:`~dq_planner.trajectory_contract.fit_to_limits`).
    ``position_limits`` (lower, upper) are the joint limits the cubic must stay within; by
    default the path's own range per joint, which lies within any limits the path does.
    ``stop_at_corners``: come to rest at every :func:`corners` point, so that the cubic
    follows the path there instead of cutting the corner. ``rests``: inner points (indices
    into ``path``, which must then be spaced as :func:`toppra_timing` spaces it) to come to
    rest at as well.
    """
    config = config or TimingConfig()
    path = np.asarray(path, dtype=float)
    if stop_at_corners:
        path = _spaced(path)  # a repeated point has no direction to turn from
    rests = np.union1d(rests, corners(path) if stop_at_corners else ()).astype(int)
    rests = rests[(rests > 0) & (rests < len(path) - 1)]
    if len(rests):
        if position_limits is None:
            position_limits = (path.min(axis=0), path.max(axis=0))
        bounds = [0, *rests, len(path) - 1]
        pieces = [time_parametrize(path[a:b + 1], velocity_limits, acceleration_limits,
                                   config, position_limits)
                  for a, b in zip(bounds[:-1], bounds[1:])]
        offsets = np.cumsum([0.0] + [piece.duration for piece in pieces[:-1]])
        first = [slice(None)] + [slice(1, None)] * (len(pieces) - 1)  # shared rest points
        return TimedTrajectory(
            np.concatenate([p.times[k] + t for p, k, t in zip(pieces, first, offsets)]),
            np.vstack([p.positions[k] for p, k in zip(pieces, first)]),
            np.vstack([p.velocities[k] for p, k in zip(pieces, first)]))
    timed = toppra_timing(path, velocity_limits, acceleration_limits, config)
    if len(timed.times) == 1:
        return timed
    lower, upper = position_limits or (timed.positions.min(axis=0),
                                       timed.positions.max(axis=0))
    limits = Limits(lower, upper, velocity_limits * config.velocity_scaling,
                    acceleration_limits * config.acceleration_scaling)
    times, velocities = fit_to_limits(timed.times, timed.positions, timed.velocities, limits)
    return TimedTrajectory(times, timed.positions, velocities)


def corners(path: np.ndarray) -> np.ndarray:
    """Return the indices of the inner points where ``path`` turns by more than CORNER_ANGLE.

    The turn is the angle between the joint-space steps into and out of the point.
    """
    steps = np.diff(np.asarray(path, dtype=float), axis=0)
    if len(steps) < 2:
        return np.zeros(0, dtype=int)
    norms = np.linalg.norm(steps, axis=1)
    cosine = np.einsum('ij,ij->i', steps[:-1], steps[1:]) / np.maximum(
        norms[:-1] * norms[1:], np.finfo(float).tiny)
    turning = (cosine < np.cos(CORNER_ANGLE)) & (norms[:-1] > 0) & (norms[1:] > 0)
    return 1 + np.flatnonzero(turning)


def toppra_timing(path: np.ndarray, velocity_limits: np.ndarray,
                  acceleration_limits: np.ndarray, config: TimingConfig) -> TimedTrajectory:
    """Return TOPP-RA's times and joint velocities at the path's (spaced) configurations.

    Time-optimal for toppra's cubic spline through the points in path length, within the
    scaled limits; not yet fitted to the controller's cubic between points in time.
    """
    path = _spaced(np.asarray(path, dtype=float))
    dof = path.shape[1]
    if len(path) == 1:
        return TimedTrajectory(np.zeros(1), path, np.zeros((1, dof)))
    # Imported on first use: toppra imports scipy (about 1 s), which the node never needs.
    toppra = import_toppra()
    path = _dense_enough(path)
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    geometric = toppra.SplineInterpolator(arc, path)
    # toppra's own grid refines where the path bends; the waypoints are added to it so that
    # the solution can be read off at exactly the planned configurations. They are dense
    # already: toppra's 100-point minimum on top of them took a third of the time for the
    # same durations (median, 89 cluttered-scene plans).
    grid = np.union1d(arc, gridpoints(geometric, arc[-1], max_error=GRID_ERROR,
                                      min_points=MIN_GRID_POINTS))
    grid = grid[np.concatenate(([True], np.diff(grid) > DUPLICATE_DISTANCE))]
    at_waypoints = np.searchsorted(grid, arc - 0.5 * DUPLICATE_DISTANCE)
    velocity = velocity_limits * config.velocity_scaling
    acceleration = acceleration_limits * config.acceleration_scaling
    # toppra's TOPPRA (seidel solver) compiled: the same speeds, without ~15 us a stage.
    sd = time_optimal_speeds(grid, geometric(grid, 1), geometric(grid, 2), velocity,
                             acceleration)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TimingError('TOPP-RA found no time parametrization of the path')
    sd = np.maximum(sd, 0.0)
    # Constant path acceleration on each stage: dt = 2 ds / (sd_i + sd_i+1).
    durations = 2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], np.finfo(float).tiny)
    times = np.concatenate(([0.0], np.cumsum(durations)))[at_waypoints]
    velocities = geometric(arc, 1) * sd[at_waypoints, None]
    # toppra meets the limits up to its solver tolerance; never hand out more than the limit.
    velocities = np.clip(velocities, -velocity, velocity)
    velocities[0] = velocities[-1] = 0.0
    return TimedTrajectory(times, path, velocities)


def gridpoints(path: Callable[[np.ndarray, int], np.ndarray], length: float,
               max_error: float = 1e-4, max_segment: float = 0.05,
               min_points: int = 100, max_passes: int = 100) -> np.ndarray:
    """Return toppra's ``propose_gridpoints`` grid on [0, length], computed vectorised.

    The same passes as toppra 0.6's (which evaluates the spline once per segment in Python,
    about 50 ms for a 100-point plan): each pass halves every segment longer than
    ``max_segment`` or whose estimated interpolation error
    ``0.5 max|path''(middle)| length^2`` exceeds ``max_error``; then the grid is halved
    until it has ``min_points``. ``path(s, 2)`` is the second derivative at s.
    """
    grid = np.array([0.0, length])
    for _ in range(max_passes):
        segments = np.diff(grid)
        middles = grid[:-1] + 0.5 * segments
        error = 0.5 * np.abs(path(middles, 2)).max(axis=1) * segments ** 2
        split = (segments > max_segment) | (error > max_error)
        if not split.any():
            break
        grid = np.sort(np.concatenate((grid, middles[split])))
    else:
        raise TimingError('no toppra grid meets the interpolation error bound')
    while len(grid) < min_points:
        grid = np.sort(np.concatenate((grid, grid[:-1] + 0.5 * np.diff(grid))))
    return grid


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
