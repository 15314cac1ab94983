# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""How far a path strays from a polyline, compiled: every plan's screw deviation.

:func:`largest_distance` is the largest distance of any of a path's points from the
nearest segment of a polyline (the screw's chords in
:func:`dq_planner.sclerp.distance_from_screw`). Each point searches the segments outwards
from the one nearest the point before it (a path runs along its polyline), and stops as
soon as a segment is no farther than the largest distance found so far: such a point
cannot raise it. A point that finds none nearer has searched every segment, so the answer
is that of every point to every segment.
"""

from libc.math cimport INFINITY, sqrt

import numpy as np


cdef inline double _to_segment(const double* p, const double* a, const double* b) noexcept nogil:
    """Return the squared distance of the point p to the segment a b (3,)."""
    cdef double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2]
    cdef double wx = p[0] - a[0], wy = p[1] - a[1], wz = p[2] - a[2]
    cdef double length = ux * ux + uy * uy + uz * uz
    cdef double t = 0.0
    if length > 0.0:
        t = (wx * ux + wy * uy + wz * uz) / length
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    wx, wy, wz = wx - t * ux, wy - t * uy, wz - t * uz
    return wx * wx + wy * wy + wz * wz


def largest_distance(points, vertices) -> float:
    """Return max over ``points`` (k, 3) of the distance [m] to the polyline ``vertices`` (n, 3).

    The polyline's segments join consecutive vertices (n >= 1; one vertex is a point).
    """
    cdef double[:, ::1] p = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    cdef double[:, ::1] v = np.ascontiguousarray(vertices, dtype=float).reshape(-1, 3)
    cdef Py_ssize_t k = p.shape[0], n = v.shape[0] - 1, i, step, s, nearest = 0, hint = 0
    cdef double largest = 0.0, best, d
    if v.shape[0] == 0:
        raise ValueError('the polyline has no vertices')
    if n == 0:  # a single vertex: one segment of length zero
        n = 1
        v = np.vstack([v, v])
    with nogil:
        for i in range(k):
            best = INFINITY
            for step in range(2 * n):  # hint, hint + 1, hint - 1, hint + 2, ...
                s = hint + (step + 1) // 2 if step % 2 else hint - step // 2
                if s < 0 or s >= n:
                    continue
                d = _to_segment(&p[i, 0], &v[s, 0], &v[s + 1, 0])
                if d < best:
                    best, nearest = d, s
                    if best <= largest:
                        break  # this point cannot raise the largest distance
            if best > largest:
                largest = best
            hint = nearest
    return sqrt(largest)
