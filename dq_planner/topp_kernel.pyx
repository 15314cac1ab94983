# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""TOPP-RA's two passes, compiled, for joint velocity and acceleration bounds.

Pham and Pham, "A New Approach to Time-Optimal Path Parameterization Based on Reachability
Analysis", IEEE T-RO 2018, as toppra 0.6 runs it (``TOPPRA`` with its seidel solver, from
rest to rest), without its Python loop over stages (about 15 us a stage). On the grid
s_0 < ... < s_N, with x = sd^2 at each point and the path acceleration u constant on each
stage (x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i), stage i must keep

    |q'_j(s_i)| sqrt(x_i) <= v_j,  |q'_j(s_i) u_i + q''_j(s_i) x_i| <= a_j  (every j),

and, toppra's default for acceleration bounds ("interpolation"), the acceleration bound of
s_{i+1} at the x_{i+1} that u_i leads to.

Backward, the controllable sets K_i = [0, k_i]: the x from which some admissible u reaches
K_{i+1}. Rest (x = u = 0) is always admissible, so each is an interval from 0, and its top
is a two-variable linear programme, solved by eliminating u (each pair of a lower and an
upper bound on u bounds x). Forward, from rest, each stage takes the largest admissible u
that lands in K_{i+1}, and, as toppra does against round-off, lands slightly below it
(1e-8, or 0.01 % where that is less).
"""

from libc.math cimport fabs, INFINITY

import numpy as np


# toppra's margins: a landing below the optimum (TINY, 0.9999), a retried stage's speed cut
# (TINY, 0.999) and the retries allowed (MAX_TRIES). An acceleration bound whose u
# coefficient is below FLAT bounds x alone.
cdef double TINY = 1e-8
cdef int MAX_TRIES = 10
cdef double FLAT = 1e-12


cdef int _bounds_on_u(const double* first, const double* second, const double* after,
                      const double* after_second, const double* accel, int dof, double step,
                      double next_top, double* low_p, double* low_r, double* up_p,
                      double* up_r, double* x_top) noexcept nogil:
    """Write stage i's bounds on u as p + r x (lower and upper); return how many of each.

    ``first``, ``second``: the path's derivatives at s_i; ``after``, ``after_second``: at
    s_{i+1}. ``x_top`` is lowered by the bounds on x alone (joints that do not move).
    """
    cdef int j, n = 0
    cdef double a, b, limit
    for j in range(2 * dof):
        if j < dof:  # |q' u + q'' x| <= limit at s_i
            a, b, limit = first[j], second[j], accel[j]
        else:  # at s_{i+1}, x_{i+1} = x + 2 h u: |(q' + 2 h q'') u + q'' x| <= limit
            a = after[j - dof] + 2.0 * step * after_second[j - dof]
            b, limit = after_second[j - dof], accel[j - dof]
        if fabs(a) <= FLAT:  # |b x| <= limit, x >= 0
            if fabs(b) > 0.0 and limit / fabs(b) < x_top[0]:
                x_top[0] = limit / fabs(b)
            continue
        if a > 0.0:  # (-limit - b x) / a <= u <= (limit - b x) / a
            low_p[n], low_r[n], up_p[n], up_r[n] = -limit / a, -b / a, limit / a, -b / a
        else:
            low_p[n], low_r[n], up_p[n], up_r[n] = limit / a, -b / a, -limit / a, -b / a
        n += 1
    # Landing in K_{i+1} = [0, next_top]: -x / 2h <= u <= (next_top - x) / 2h.
    low_p[n], low_r[n] = 0.0, -1.0 / (2.0 * step)
    up_p[n], up_r[n] = next_top / (2.0 * step), -1.0 / (2.0 * step)
    return n + 1


def time_optimal_speeds(grid, first, second, velocity, acceleration):
    """Return the path speeds sd (N + 1,) at the grid points, from rest to rest, or None.

    ``grid`` (N + 1,) increasing path parameters; ``first`` and ``second`` (N + 1, dof)
    the path's first and second derivatives there; ``velocity`` and ``acceleration``
    (dof,) the joints' bounds (positive). None where toppra would fail (its forward pass
    out of retries).
    """
    cdef double[::1] s = np.ascontiguousarray(grid, dtype=float)
    cdef double[:, ::1] d1 = np.ascontiguousarray(first, dtype=float)
    cdef double[:, ::1] d2 = np.ascontiguousarray(second, dtype=float)
    cdef double[::1] vel = np.ascontiguousarray(velocity, dtype=float)
    cdef double[::1] acc = np.ascontiguousarray(acceleration, dtype=float)
    cdef int points = s.shape[0], dof = d1.shape[1], i, j, m, n, tries = 0
    if d1.shape[0] != points or d2.shape[0] != points or d2.shape[1] != dof:
        raise ValueError(f'expected derivatives ({points}, {dof}), got {np.shape(first)} '
                         f'and {np.shape(second)}')
    if vel.shape[0] != dof or acc.shape[0] != dof:
        raise ValueError(f'expected {dof} velocity and acceleration bounds')
    top = np.zeros(points)
    xs = np.zeros(points)
    scratch = np.zeros((4, 2 * dof + 1))
    cdef double[::1] k = top, x = xs
    cdef double[:, ::1] w = scratch
    cdef double h, x_top, slope, gap, u, lowest, landing
    cdef bint failed = False
    with nogil:
        for i in range(points - 2, -1, -1):  # backward: K_i = [0, k_i]
            h = s[i + 1] - s[i]
            x_top = INFINITY
            for j in range(dof):  # the speed bound
                if fabs(d1[i, j]) > 0.0 and vel[j] * vel[j] / (d1[i, j] * d1[i, j]) < x_top:
                    x_top = vel[j] * vel[j] / (d1[i, j] * d1[i, j])
            n = _bounds_on_u(&d1[i, 0], &d2[i, 0], &d1[i + 1, 0], &d2[i + 1, 0], &acc[0], dof,
                             h, k[i + 1], &w[0, 0], &w[1, 0], &w[2, 0], &w[3, 0], &x_top)
            for j in range(n):  # lower bound j against upper bound m: (r_j - r_m) x <= p_m - p_j
                for m in range(n):
                    slope = w[1, j] - w[3, m]
                    gap = w[2, m] - w[0, j]
                    if slope > 0.0 and gap / slope < x_top:
                        x_top = gap / slope
            k[i] = x_top if x_top > 0.0 else 0.0
        i = 0
        while i < points - 1:  # forward: the largest admissible u at each stage
            h = s[i + 1] - s[i]
            x_top = INFINITY
            n = _bounds_on_u(&d1[i, 0], &d2[i, 0], &d1[i + 1, 0], &d2[i + 1, 0], &acc[0], dof,
                             h, k[i + 1], &w[0, 0], &w[1, 0], &w[2, 0], &w[3, 0], &x_top)
            u, lowest = INFINITY, -INFINITY
            for j in range(n):
                if w[2, j] + w[3, j] * x[i] < u:
                    u = w[2, j] + w[3, j] * x[i]
                if w[0, j] + w[1, j] * x[i] > lowest:
                    lowest = w[0, j] + w[1, j] * x[i]
            if u < lowest or x[i] > x_top:  # round-off: retry a little slower
                if tries == MAX_TRIES:
                    failed = True
                    break
                x[i] = x[i] - TINY if x[i] - TINY > 0.999 * x[i] else 0.999 * x[i]
                tries += 1
                continue
            tries = 0
            landing = x[i] + 2.0 * h * u
            landing = landing - TINY if landing - TINY > 0.9999 * landing else 0.9999 * landing
            x[i + 1] = k[i + 1] if landing > k[i + 1] else (0.0 if landing < 0.0 else landing)
            i += 1
    if failed:
        return None
    return np.sqrt(xs)
