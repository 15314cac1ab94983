# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""joint_trajectory_controller's interpolation between points, written for the tests alone.

An independent model of the controller (ros2_controllers, ``Trajectory::sample`` and
``interpolate_between_points``): the fields on both ends of a segment select the curve -
positions only, linear; with velocities, the cubic Hermite; with velocities and
accelerations, the quintic. The cubic is scipy's CubicHermiteSpline, the quintic solved
here from its six end conditions; nothing of dq_planner's contract module is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline


@dataclass
class Replay:
    """What the controller commands at dense times: (n,) times, (n, dof) q, qd, qdd."""

    interpolant: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def _seconds(duration) -> float:
    return duration.sec + duration.nanosec * 1e-9


def replay(msg, samples_per_segment: int = 200) -> Replay:
    """Return the controller's commands through a JointTrajectory message, densely sampled."""
    times = np.array([_seconds(p.time_from_start) for p in msg.points])
    q = np.array([p.positions for p in msg.points], dtype=float)
    has_v = all(len(p.velocities) for p in msg.points)
    has_a = all(len(p.accelerations) for p in msg.points)
    v = np.array([p.velocities for p in msg.points], dtype=float) if has_v else None
    a = np.array([p.accelerations for p in msg.points], dtype=float) if has_a else None
    return replay_arrays(times, q, v, a, samples_per_segment)


def replay_arrays(times, q, v=None, a=None, samples_per_segment: int = 200) -> Replay:
    """Return the controller's commands through (k,) times and (k, dof) points."""
    s = np.linspace(0.0, 1.0, samples_per_segment + 1)
    t = np.concatenate([t0 + s[:-1] * (t1 - t0) for t0, t1 in zip(times, times[1:])]
                       + [times[-1:]])
    if v is None:
        spline_q = np.column_stack([np.interp(t, times, q[:, j]) for j in range(q.shape[1])])
        zeros = np.zeros_like(spline_q)
        return Replay('linear', t, spline_q, zeros, zeros)
    if a is None:
        spline = CubicHermiteSpline(times, q, v, axis=0)
        return Replay('cubic', t, spline(t), spline(t, 1), spline(t, 2))
    return _quintic(times, q, v, a, t)


def _quintic(times, q, v, a, t) -> Replay:
    """The quintic matching position, velocity and acceleration at both ends of a segment."""
    segment = np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(times) - 2)
    out = [np.zeros((len(t), q.shape[1])) for _ in range(3)]
    for i in range(len(times) - 1):
        h = times[i + 1] - times[i]
        rows = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                         [1, h, h**2, h**3, h**4, h**5],
                         [0, 1, 2 * h, 3 * h**2, 4 * h**3, 5 * h**4],
                         [0, 0, 2, 6 * h, 12 * h**2, 20 * h**3]])
        coefficients = np.linalg.solve(rows, np.vstack((q[i], v[i], a[i], q[i + 1], v[i + 1],
                                                        a[i + 1])))
        mine = segment == i
        tau = (t[mine] - times[i])[:, None]
        powers = tau ** np.arange(6)
        out[0][mine] = powers @ coefficients
        out[1][mine] = (powers[:, :5] * np.arange(1, 6)) @ coefficients[1:]
        out[2][mine] = (powers[:, :4] * np.array([2, 6, 12, 20])) @ coefficients[2:]
    return Replay('quintic', t, *out)


def violations(run: Replay, lower, upper, velocity, acceleration, slack: float = 1e-6) -> dict:
    """Return {quantity: worst excess} of a replay beyond the limits (empty when within)."""
    found = {}
    below, above = (lower - run.q).max(), (run.q - upper).max()
    if max(below, above) > 1e-9:
        found['position'] = float(max(below, above))
    for name, values, limit in (('velocity', run.qd, velocity),
                                ('acceleration', run.qdd, acceleration)):
        ratio = (np.abs(values) / limit).max()
        if ratio > 1.0 + slack:
            found[name] = float(ratio)
    return found
