# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Timing that keeps the clearance along the controller's cubic, not only at the points.

The planners keep every pair at least the planning distance apart at their points (the
safety distance and 0.5 mm, ``CollisionConfig.planning_distance``) and the trajectory
clearance (``CollisionConfig.trajectory_clearance``, the safety distance) along the
straight joint-space segments between them. The controller's cubic between two points leaves the
straight segment: near an obstacle it can come closer (by 1.6 mm at 5 mm measured on the
shipped robots). :func:`time_clear_of` times the path
(:func:`~dq_planner.timing.time_parametrize`), finds the segments whose cubic comes closer
than the clearance
(:func:`~dq_planner.trajectory_contract.closer_segments`), and times the path again coming
to rest at both ends of each: a cubic at rest at both ends runs along the straight
segment (every joint is ``p0 + (p1 - p0) s(tau)`` with one s). Only those stops cost time.
"""

from __future__ import annotations

from collections.abc import Callable
import time

from dq_planner.collision import CollisionScene
from dq_planner.config import TimingConfig
from dq_planner.timing import time_parametrize, TimedTrajectory, TimingError
from dq_planner.trajectory_contract import closer_segments, closer_than, UnsafeTrajectoryError
import numpy as np


# Timings tried at most: each finds every segment that comes too close and stops at its
# ends; the next finds those that retiming made too close [-].
MAX_PASSES = 5
# Wall time [s] the passes may take together: a path through an obstacle can have hundreds
# of segments that come too close, and each pass then times hundreds of pieces. Below the
# core's allowance for timing (core_process.TIMING_ALLOWANCE), so the call answers.
MAX_SECONDS = 4.0


def time_clear_of(path: np.ndarray, velocity_limits: np.ndarray,
                  acceleration_limits: np.ndarray, config: TimingConfig,
                  position_limits: tuple[np.ndarray, np.ndarray], scene: CollisionScene,
                  clearance: float, stop_at_corners: bool = False,
                  should_stop: Callable[[], bool] = lambda: False) -> TimedTrajectory:
    """Return the path timed as time_parametrize does, its cubic ``clearance`` [m] clear.

    After the first pass only the segments the new stops changed are checked again (the
    pieces between two stops are timed on their own). Raises UnsafeTrajectoryError, naming
    the pair, when a segment at rest at both ends still comes closer (the straight segment
    itself does), when a timing with stops fails, after MAX_PASSES timings, or when a pass
    would start after MAX_SECONDS or once ``should_stop()`` (a cancelled call).
    """
    deadline = time.monotonic() + MAX_SECONDS
    trajectory = time_parametrize(path, velocity_limits, acceleration_limits, config,
                                  position_limits, stop_at_corners)
    changed = np.ones(len(trajectory.times) - 1, dtype=bool)
    for _ in range(MAX_PASSES):
        times, positions, velocities = (trajectory.times, trajectory.positions,
                                        trajectory.velocities)
        closer = [(a + segment, at, q) for a, b in _runs(changed)
                  for segment, at, q in closer_segments(
                      times[a:b + 1], positions[a:b + 1], velocities[a:b + 1], scene,
                      clearance)]
        if not closer:
            return trajectory
        at_rest = ~np.abs(velocities).any(axis=1)
        for segment, at, q in closer:
            if at_rest[segment] and at_rest[segment + 1]:
                raise UnsafeTrajectoryError(
                    f'in collision at t = {at:.4g} s even along the straight segment between '
                    f'points {segment} and {segment + 1}: '
                    f'{scene.contact_at(q, clearance).describe()} ({closer_than(clearance)})')
        if should_stop() or time.monotonic() > deadline:
            raise UnsafeTrajectoryError(
                f'the cubic comes {closer_than(clearance)} at {len(closer)} segments '
                f'({scene.contact_at(closer[0][2], clearance).describe()} at '
                f't = {closer[0][1]:.4g} s) and the timing that stops there was '
                f'{"cancelled" if should_stop() else f"out of time ({MAX_SECONDS:g} s)"}')
        rests = set(np.flatnonzero(at_rest)) | {i for s, _, _ in closer for i in (s, s + 1)}
        try:
            retimed = time_parametrize(positions, velocity_limits, acceleration_limits, config,
                                       position_limits, rests=tuple(sorted(rests)))
        except TimingError as error:  # a piece between two stops toppra cannot time
            raise UnsafeTrajectoryError(
                f'the cubic comes {closer_than(clearance)} at t = {closer[0][1]:.4g} s '
                f'({closer[0][2].describe()}) and the timing that stops there failed: '
                f'{error}') from None
        changed = ~_kept_segments(trajectory, retimed)
        trajectory = retimed
    raise UnsafeTrajectoryError(f'the cubic still comes {closer_than(clearance)} after '
                                f'{MAX_PASSES} timings (each stops where the last cut too '
                                f'close)')


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Return (first point, last point) of each run of consecutive flagged segments."""
    edges = np.diff(np.concatenate(([0], flags.astype(int), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _kept_segments(old: TimedTrajectory, new: TimedTrajectory) -> np.ndarray:
    """Return per segment of ``new`` whether its cubic is one of ``old``'s.

    The same two points, consecutive in both, with the same end tangents (velocity times
    the segment's duration): the cubic's curve, whatever the time it starts at.
    """
    index = {row.tobytes(): i for i, row in enumerate(old.positions)}
    j = np.array([index.get(row.tobytes(), -1) for row in new.positions])
    same = (j[:-1] >= 0) & (j[1:] == j[:-1] + 1)
    first = np.where(same, j[:-1], 0)
    old_h, new_h = np.diff(old.times)[first, None], np.diff(new.times)[:, None]
    for end in (0, 1):
        same &= np.isclose(new.velocities[end:len(new_h) + end] * new_h,
                           old.velocities[first + end] * old_h, rtol=1e-9,
                           atol=1e-12).all(axis=1)
    return same
