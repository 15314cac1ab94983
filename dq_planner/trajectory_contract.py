# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The trajectory contract: the fields sent, the controller's interpolant, and the check.

**Fields.** Every point of a published ``trajectory_msgs/JointTrajectory`` carries
``positions`` and ``velocities`` for every chain joint and **no** ``accelerations``;
``time_from_start`` is strictly increasing from 0, ``header.stamp`` is zero ("start now"),
and the last point is at rest.

**Interpolant.** joint_trajectory_controller chooses its interpolation between two points
by the fields they carry: positions only, linear; positions and velocities, the cubic
Hermite; positions, velocities and accelerations, the quintic. With the fields above it
runs, per joint and segment of duration ``h`` (local time ``tau`` in [0, h])::

    q(tau) = p0 + v0 tau + c2 tau^2 + c3 tau^3
    c2 = (3 (p1 - p0) / h - 2 v0 - v1) / h,   c3 = (2 (p0 - p1) / h + v0 + v1) / h^2

**Limits.** Positions, velocities and accelerations of that cubic stay within their limits
everywhere on every segment, not only at the points. For a cubic these extrema have closed
forms (the acceleration is linear, the velocity quadratic), so :func:`check_trajectory`
is exact rather than sampled. :func:`fit_to_limits` is how the timing meets the contract.

**Collisions.** With a collision scene, the same cubic is sampled so densely that no point
of any link moves more than ``COLLISION_SAMPLE_MOTION`` between samples (a bound from the
segment's largest joint speeds and each joint's reach), and at every sample every pair
must keep the given clearance (the node's: ``CollisionConfig.trajectory_clearance``, the
safety distance; the planners keep a tolerance more at their points):
:func:`closer_segments` finds the segments that do not (:mod:`dq_planner.clear_timing`
makes them come to rest at both ends).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from dq_planner.errors import DqPlannerError
import numpy as np

if TYPE_CHECKING:
    from dq_planner.collision import CollisionScene, Contact


# Relative slack on velocity and acceleration limits for round-off [-].
LIMIT_SLACK = 1e-6
# The resolution of builtin_interfaces/Duration, in which the times are published [s].
NANOSECOND = 1e-9
# Passes of fit_to_limits's uniform slowing on the rounded times, its margin growing from
# 1e-9 fourfold each pass (to above 1 by the last) [-].
FIT_PASSES = 16
# Slack on positions for round-off [rad or m].
POSITION_SLACK = 1e-9
# Largest final velocity that counts as at rest [rad/s or m/s].
REST_VELOCITY = 1e-12
# Farthest any link point moves between two samples of the collision check [m].
COLLISION_SAMPLE_MOTION = 0.01


class UnsafeTrajectoryError(DqPlannerError):
    """A trajectory failed the pre-publication check; ``reason`` says which rule."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f'unsafe trajectory, not published: {reason}')


@dataclass(frozen=True)
class Limits:
    """What a trajectory must stay within, per joint (rad or m, and per second).

    ``velocity`` and ``acceleration`` are the limits the trajectory was timed for (the
    robot's limits times the request's scaling); ``max_joint_jump`` bounds the change of
    any joint between consecutive points.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    max_joint_jump: float = np.inf


@dataclass(frozen=True)
class Segments:
    """The controller's cubic on every segment: (k-1, dof) coefficient arrays, h (k-1, 1)."""

    h: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    c2: np.ndarray
    c3: np.ndarray


def cubic_segments(times: np.ndarray, positions: np.ndarray,
                   velocities: np.ndarray) -> Segments:
    """Return the cubic Hermite coefficients of every segment (see the module docstring)."""
    h = np.diff(times)[:, None]
    p0, p1, v0, v1 = positions[:-1], positions[1:], velocities[:-1], velocities[1:]
    slope = (p1 - p0) / h
    return Segments(h, p0, v0, (3.0 * slope - 2.0 * v0 - v1) / h, (v0 + v1 - 2.0 * slope) / h**2)


def segment_extremes(segments: Segments) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray]:
    """Return (lowest position, highest position, largest |v|, largest |a|), (k-1, dof).

    Exact for the cubic: |a| peaks at a segment end, |v| at an end or at the vertex of the
    quadratic velocity, and q at an end or where the velocity vanishes.
    """
    h, p0, v0, c2, c3 = segments.h, segments.p0, segments.v0, segments.c2, segments.c3
    a_start, a_end = 2.0 * c2, 2.0 * c2 + 6.0 * c3 * h
    v_end = v0 + h * (2.0 * c2 + 3.0 * h * c3)
    p_end = p0 + h * (v0 + h * (c2 + h * c3))
    with np.errstate(divide='ignore', invalid='ignore'):
        vertex = np.where(c3 != 0.0, -c2 / (3.0 * c3), -1.0)
        inside = (vertex > 0.0) & (vertex < h)
        v_vertex = np.where(inside, v0 + vertex * (2.0 * c2 + 3.0 * vertex * c3), 0.0)
    # Where q' = 3 c3 tau^2 + 2 c2 tau + v0 vanishes inside the segment.
    lowest, highest = np.minimum(p0, p_end), np.maximum(p0, p_end)
    for tau in _velocity_roots(v0, c2, c3):
        inside = (tau > 0.0) & (tau < h)
        with np.errstate(invalid='ignore'):  # NaN where there is no root: not inside
            q = np.where(inside, p0 + tau * (v0 + tau * (c2 + tau * c3)), p0)
        lowest, highest = np.minimum(lowest, q), np.maximum(highest, q)
    speed = np.maximum(np.maximum(np.abs(v0), np.abs(v_end)), np.abs(v_vertex))
    return lowest, highest, speed, np.maximum(np.abs(a_start), np.abs(a_end))


def _velocity_roots(v0: np.ndarray, c2: np.ndarray, c3: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return the real roots of 3 c3 tau^2 + 2 c2 tau + v0 (NaN where there is none)."""
    a, b = 3.0 * c3, 2.0 * c2
    with np.errstate(divide='ignore', invalid='ignore'):
        root = np.sqrt(b * b - 4.0 * a * v0)
        quadratic = a != 0.0
        first = np.where(quadratic, (-b - root) / (2.0 * a), -v0 / b)
        second = np.where(quadratic, (-b + root) / (2.0 * a), np.nan)
    return first, second


def limit_ratios(segments: Segments, velocity: np.ndarray,
                 acceleration: np.ndarray) -> np.ndarray:
    """Return per segment how many times too fast it is: max(|v| / v_max, sqrt(|a| / a_max)).

    Slowing a segment's time by this factor (and its end velocities by its inverse) brings
    it within both limits: velocities scale by 1/c, accelerations by 1/c^2.
    """
    _, _, speed, accel = segment_extremes(segments)
    return np.maximum(speed / velocity, np.sqrt(accel / acceleration)).max(axis=1)


def fit_to_limits(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                  limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    """Return (times, velocities) whose controller cubic meets the contract's limits.

    Positions are kept. Where a segment's cubic would leave the position limits, the
    velocities at its ends are made monotone (:func:`monotone_velocities`), so that it stays
    between its end points, which are inside. Then the whole trajectory is slowed
    uniformly as far as the cubic's largest velocity and acceleration need: stretching
    every duration by c scales every velocity by 1/c and every acceleration by 1/c^2 and
    keeps the positions' curve. (Slowing only the offending segments was tried and gave
    longer trajectories: reducing the velocity at a point raises its neighbours'
    accelerations.)

    The times come back on whole nanoseconds, as a ``builtin_interfaces/Duration`` carries
    them and the controller runs them. The cubic's accelerations are differences of
    near-equal terms, so rounding moves them by far more than 1 ns / h (1.4 % on a path
    with points 10 um apart): the scale is found on the rounded times.
    """
    v = _inside_position_limits(times, positions, velocities, limits)
    scale, margin = 1.0, 1e-9
    for _ in range(FIT_PASSES):
        rounded = on_nanoseconds(times * scale)
        ratio = limit_ratios(cubic_segments(rounded, positions, v / scale), limits.velocity,
                             limits.acceleration).max()
        if ratio <= 1.0:
            break
        # Each rounding moves the ratios anew, by more on shorter segments: the margin
        # grows until it covers that.
        scale *= ratio * (1.0 + margin)
        margin *= 4.0
    return rounded, v / scale


def on_nanoseconds(times: np.ndarray) -> np.ndarray:
    """Return times [s] rounded to whole nanoseconds, each at least 1 ns after the last."""
    ticks = np.round(np.asarray(times) / NANOSECOND)
    steps = np.arange(len(ticks))
    ticks = np.maximum.accumulate(ticks - steps) + steps
    return ticks * NANOSECOND


def _inside_position_limits(times: np.ndarray, positions: np.ndarray,
                            velocities: np.ndarray, limits: Limits) -> np.ndarray:
    """Return velocities with which no segment's cubic leaves the position limits.

    Each pass makes the velocities monotone at both ends of every segment (and joint) that
    still leaves them; a segment monotone at both ends stays between its end points. The
    set of such points only grows, so at most one pass per point ends it.
    """
    h = np.diff(times)
    v = velocities
    for _ in range(len(times) + 1):
        lowest, highest, _, _ = segment_extremes(cubic_segments(times, positions, v))
        outside = (lowest < limits.lower) | (highest > limits.upper)
        if not outside.any():
            return v
        at_ends = np.zeros(v.shape, dtype=bool)
        at_ends[:-1] |= outside
        at_ends[1:] |= outside
        v = np.where(at_ends, monotone_velocities(h, positions, v), v)
    return monotone_velocities(h, positions, v)


def monotone_velocities(h: np.ndarray, positions: np.ndarray,
                        velocities: np.ndarray) -> np.ndarray:
    """Return velocities for which each segment's cubic stays between its end points.

    Fritsch and Carlson's conditions: zero velocity where a joint reverses, the segments'
    sign, at most three times the smaller neighbouring slope. Speeds only shrink.
    ``h`` (k-1,) are the segment durations [s].
    """
    out = velocities.copy()
    slopes = np.diff(positions, axis=0) / h[:, None]
    before, after = slopes[:-1], slopes[1:]
    interior = out[1:-1]
    same_way = (before * after > 0) & (interior * before > 0)
    bound = 3.0 * np.minimum(np.abs(before), np.abs(after))
    out[1:-1] = np.where(same_way, np.clip(interior, -bound, bound), 0.0)
    return out


def check_trajectory(joint_names: tuple[str, ...], times: np.ndarray, positions: np.ndarray,
                     velocities: np.ndarray, accelerations: np.ndarray,
                     limits: Limits, scene: CollisionScene | None = None,
                     clearance: float = 0.0) -> None:
    """Raise UnsafeTrajectoryError unless the trajectory meets the contract.

    Args:
        joint_names: the chain joints, in the columns' order.
        times: (k,) time_from_start [s].
        positions: (k, dof) as read back from the message [rad or m].
        velocities: (k, dof) as read back [rad/s or m/s].
        accelerations: (k, n) as read back; must be empty (n = 0), or the controller
            would run another interpolant than the one checked here.
        limits: what positions, velocities and accelerations must stay within.
        scene: the collision scene the trajectory was planned in; None skips the check.
        clearance: what every pair of the scene must keep at every sample [m].
    """
    dof = len(joint_names)
    k = len(times)
    if k == 0:
        raise UnsafeTrajectoryError('the trajectory has no points')
    if positions.shape != (k, dof) or velocities.shape != (k, dof):
        raise UnsafeTrajectoryError(f'expected {k} points of {dof} positions and velocities, got '
                                    f'{positions.shape} and {velocities.shape}')
    if accelerations.size:
        raise UnsafeTrajectoryError('points carry accelerations: the controller would run its '
                                    'quintic, not the checked cubic')
    for name, values in (('time', times), ('position', positions), ('velocity', velocities)):
        if not np.all(np.isfinite(values)):
            raise UnsafeTrajectoryError(f'a {name} is not a finite number')
    _check_points(joint_names, positions, velocities, limits)
    if k > 1:
        jumps = np.abs(np.diff(positions, axis=0))
        if jumps.max() > limits.max_joint_jump:
            point, joint = np.unravel_index(int(np.argmax(jumps)), jumps.shape)
            raise UnsafeTrajectoryError(
                f'{joint_names[joint]} jumps {jumps[point, joint]:.6g} between points {point} and '
                f'{point + 1} (bound {limits.max_joint_jump:.6g})')
        if times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
            raise UnsafeTrajectoryError('time_from_start is not strictly increasing from 0')
        _check_segments(joint_names, cubic_segments(times, positions, velocities), limits)
    if np.abs(velocities[-1]).max() > REST_VELOCITY:
        raise UnsafeTrajectoryError('the final point is not at rest (non-zero velocity)')
    if scene is not None:
        _check_collisions(times, positions, velocities, scene, clearance)


def collision_samples(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                      motion_rates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (times, configurations, joint steps) of the controller's cubic for collisions.

    On each segment, samples are at most ``COLLISION_SAMPLE_MOTION / sum_j(r_j |v_j|max)``
    apart, with ``|v_j|max`` the joint's largest speed on the segment (exact) and ``r_j``
    (``motion_rates``) the farthest any link point moves per unit of joint j: so no point
    moves more than COLLISION_SAMPLE_MOTION between samples. The points themselves are
    samples. The joint steps (dof,) bound how far each joint moves between two samples.
    """
    if len(times) < 2:
        return times.copy(), positions.copy(), np.zeros(positions.shape[1])
    segments = cubic_segments(times, positions, velocities)
    _, _, speed, _ = segment_extremes(segments)
    counts = np.maximum(1, np.ceil(segments.h[:, 0] * (speed @ motion_rates)
                                   / COLLISION_SAMPLE_MOTION)).astype(int)
    index = np.repeat(np.arange(len(counts)), counts)
    fraction = (np.concatenate([np.arange(n) for n in counts]) / counts[index])[:, None]
    tau = fraction * segments.h[index]
    q = segments.p0[index] + tau * (segments.v0[index]
                                    + tau * (segments.c2[index] + tau * segments.c3[index]))
    steps = (speed * (segments.h / counts[:, None])).max(axis=0)
    return (np.append(times[index] + tau[:, 0], times[-1]),
            np.vstack((q, positions[-1])), steps)


def closer_than(clearance: float) -> str:
    """Return the words for a clearance not kept, e.g. ``closer than 4.5 mm``."""
    return f'closer than {clearance * 1e3:.3g} mm'


def _check_collisions(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                      scene: CollisionScene, clearance: float) -> None:
    """Raise unless every sample of the interpolated trajectory keeps ``clearance`` [m]."""
    found = _first_contact(times, positions, velocities, scene, clearance)
    if found is not None:
        at, contact = found
        raise UnsafeTrajectoryError(f'in collision at t = {at:.4g} s: {contact.describe()}'
                                    + (f' ({closer_than(clearance)})'
                                       if clearance > 0.0 else ''))


def _first_contact(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                   scene: CollisionScene, clearance: float) -> tuple[float, Contact] | None:
    """Return (time [s], pair) of the first sample closer than ``clearance``, or None."""
    sample_times, samples, steps = collision_samples(times, positions, velocities,
                                                     scene.motion_rates)
    found = scene.first_contact(samples, steps, clearance)
    return None if found is None else (float(sample_times[found[0]]), found[1])


def closer_segments(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                    scene: CollisionScene, clearance: float
                    ) -> list[tuple[int, float, np.ndarray]]:
    """Return (segment, time [s], configuration) of each segment closer than ``clearance`` [m].

    A segment is closer when its cubic is at one of its samples; the first such sample of
    each segment is given (its pair: ``scene.contact_at(configuration, clearance)``). One
    pass over the samples of :func:`collision_samples`: after a segment's first contact
    the search goes on from the next segment.
    """
    sample_times, samples, steps = collision_samples(times, positions, velocities,
                                                     scene.motion_rates)
    found, start = [], 0
    while start < len(samples):
        closer = scene.first_closer(samples[start:], steps, clearance)
        if closer is None:
            break
        at = float(sample_times[start + closer])
        segment = min(int(np.searchsorted(times, at, side='right')) - 1, len(times) - 2)
        found.append((segment, at, samples[start + closer]))
        if segment == len(times) - 2:
            break
        start = int(np.searchsorted(sample_times, times[segment + 1], side='left'))
    return found


def _check_points(joint_names: tuple[str, ...], positions: np.ndarray, velocities: np.ndarray,
                  limits: Limits) -> None:
    outside = (positions < limits.lower) | (positions > limits.upper)
    if outside.any():
        point, joint = np.argwhere(outside)[0]
        raise UnsafeTrajectoryError(
            f'point {point}: {joint_names[joint]} = {positions[point, joint]:.6g} is outside '
            f'[{limits.lower[joint]:.6g}, {limits.upper[joint]:.6g}]')
    too_fast = np.abs(velocities) > limits.velocity * (1.0 + LIMIT_SLACK)
    if too_fast.any():
        point, joint = np.argwhere(too_fast)[0]
        raise UnsafeTrajectoryError(
            f'point {point}: {joint_names[joint]} velocity {velocities[point, joint]:.6g} exceeds '
            f'its limit {limits.velocity[joint]:.6g}')


def _check_segments(joint_names: tuple[str, ...], segments: Segments, limits: Limits) -> None:
    """Raise unless every segment's cubic stays within the limits."""
    lowest, highest, speed, accel = segment_extremes(segments)
    rules = (
        ('position', lowest < limits.lower - POSITION_SLACK, lowest, 'below', limits.lower),
        ('position', highest > limits.upper + POSITION_SLACK, highest, 'above', limits.upper),
        ('speed', speed > limits.velocity * (1.0 + LIMIT_SLACK), speed, 'above',
         limits.velocity),
        ('acceleration', accel > limits.acceleration * (1.0 + LIMIT_SLACK), accel, 'above',
         limits.acceleration),
    )
    for quantity, broken, value, side, bound in rules:
        if broken.any():
            segment, joint = np.argwhere(broken)[0]
            raise UnsafeTrajectoryError(
                f"between points {segment} and {segment + 1} the controller's interpolated "
                f'{joint_names[joint]} {quantity} reaches {value[segment, joint]:.6g}, {side} '
                f'its limit {bound[joint]:.6g}')
