# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Lower bounds of every pair's clearance, compiled: forward kinematics and sphere distances.

The robot's bodies (and attached objects) are sets of spheres that contain them
(:mod:`dq_planner.sphere_fit`); the scene's bodies are its primitives (box, sphere,
cylinder), placed in the world. For one configuration, :meth:`SphereKernel.bounds` places
the joints along the chain (a serial tree of revolute and prismatic joints, as Pinocchio's
model), and gives each pair the smallest distance between its spheres
(or between its spheres and the primitive, in closed form), less the pair's padding; a
pair whose spheres are all at least ``cap`` apart gets ``cap`` (no root is taken for
those). Each is never larger than the
bodies' exact distance: a bound of at least c proves the pair clear by c, and only pairs
below need an exact query. A body's spheres come in groups of GROUP, its groups in
clusters of CLUSTER, each with a bounding sphere, and a cluster, a group (or a sphere,
against the other body's group) too far to beat the closest pair found so far is
skipped; a cluster's groups and a group's spheres are placed only once a pair of
spheres needs them, most are not (against a primitive, body a's centres go to the
primitive's frame instead). :meth:`SphereKernel.below` answers only which bounds are below
the cap (the planner's "is it clear" checks), so a pair's loops stop at the first sphere
distance below it. Along a path (:meth:`SphereKernel.below_path`) a pair's groups of its
last smallest distance are searched first (its hint): the nearest groups of one sample
are mostly the nearest of the next, and a small distance from the start skips the rest.
A body may also have a finer set of spheres (its fine twin, about 3x as many): the pairs a
first pass cannot clear are bounded again with the twins (:meth:`SphereKernel.fine_bounds`, or
``fine`` in :meth:`SphereKernel.bounds` and :meth:`SphereKernel.below`) before any exact
query; along a path's check :meth:`SphereKernel.next_exact` does so for every flag and
skips on, and hands back only the pairs left for coal. A pair whose bodies only two
joints move relative to each other may have a table
over those joints (:meth:`SphereKernel.use_tables`, :mod:`dq_planner.pair_tables`) that
clears it before either search. The other way round, points on a body (a mesh's vertices,
:meth:`SphereKernel.use_witnesses`) can prove a pair closer than a margin
(:meth:`SphereKernel.closer_than`) before any exact query: one near a primitive, or one
inside a ball that lies inside the other body (:meth:`SphereKernel.use_inner`,
:mod:`dq_planner.inner_balls`).

Frames: joint placements as Pinocchio's ``oMi`` (world from joint), sphere centres in
their joint's frame, primitives in the world [m].
"""

from cpython.pycapsule cimport PyCapsule_New
from libc.math cimport cos, fabs, INFINITY, sin, sqrt

from dq_planner.kernel_api cimport StateBelow

from collections import OrderedDict
import threading

import numpy as np

cdef enum:
    _SPHERES = 0
    _BOX = 1
    _BALL = 2
    _CYLINDER = 3

# Spheres per group: a pair's sphere loops skip groups whose bounding spheres are too far.
GROUP = 6
# A body's groups come in clusters of at most GROUP * CLUSTER spheres (about CLUSTER
# groups) with a bounding sphere each, skipped whole the same way (a fine twin has dozens
# of groups).
CLUSTER = 6
# Bodies' groupings kept (_grouping), by their spheres, the last used.
GROUPINGS_KEPT = 256
_GROUPINGS = OrderedDict()
_GROUPINGS_LOCK = threading.Lock()
# Along a path, how many samples' closing beyond the cap a near pair's spheres are searched
# for: a pair clear by that margin is not tested for as many samples.
cdef double LOOKAHEAD = 8.0
# Points of a body tried against the balls inside another (closer_than): its vertices
# come shuffled, so these are spread over it.
cdef int SELF_POINTS = 256
# Body kinds, for the builder.
SPHERES, BOX, BALL, CYLINDER = _SPHERES, _BOX, _BALL, _CYLINDER


cdef inline void _apply(const double* m, const double* x, double* out) noexcept nogil:
    """out = R x + t for m = (R row-major, t), 12 doubles."""
    out[0] = m[0] * x[0] + m[1] * x[1] + m[2] * x[2] + m[9]
    out[1] = m[3] * x[0] + m[4] * x[1] + m[5] * x[2] + m[10]
    out[2] = m[6] * x[0] + m[7] * x[1] + m[8] * x[2] + m[11]


cdef inline void _compose(const double* a, const double* b, double* out) noexcept nogil:
    """out = a * b for rigid transforms (R row-major, t)."""
    cdef int i, j
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = (a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j]
                              + a[3 * i + 2] * b[6 + j])
    _apply(a, b + 9, out + 9)


cdef inline void _invert(const double* f, double* out) noexcept nogil:
    """out = the inverse of the rigid placement f (R row-major, t): (R^T, -R^T t)."""
    out[0], out[1], out[2] = f[0], f[3], f[6]
    out[3], out[4], out[5] = f[1], f[4], f[7]
    out[6], out[7], out[8] = f[2], f[5], f[8]
    out[9] = -(f[0] * f[9] + f[3] * f[10] + f[6] * f[11])
    out[10] = -(f[1] * f[9] + f[4] * f[10] + f[7] * f[11])
    out[11] = -(f[2] * f[9] + f[5] * f[10] + f[8] * f[11])


def enclosing_sphere(centres, radii) -> tuple:
    """Return (centre (3,), radius) of a sphere holding the spheres (k, 3), (k,) [m].

    Centred on the middle of the centres' bounding box: not the smallest, but cheap and
    exact in what it holds.
    """
    centres, radii = np.asarray(centres, dtype=float), np.asarray(radii, dtype=float)
    middle = (centres.min(axis=0) + centres.max(axis=0)) / 2
    return middle, float((np.linalg.norm(centres - middle, axis=1) + radii).max())


def compact_groups(centres, size: int = GROUP) -> list:
    """Return index arrays cutting the points (k, 3) into groups of at most ``size``.

    Halved at the median along the widest extent until each part is small enough: nearby
    spheres share a group, so a group's bounding sphere is small (a sphere fit's order is
    its greedy order, which scatters a run of spheres over the whole body). The groups
    come in spatial order.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    parts, done = [np.arange(len(centres))], []
    while parts:
        part = parts.pop()
        if len(part) <= size:
            if len(part):
                done.append(part)
            continue
        points = centres[part]
        axis = int(np.argmax(points.max(axis=0) - points.min(axis=0)))
        order = part[np.argsort(points[:, axis], kind='stable')]
        half = len(order) // 2
        parts += [order[half:], order[:half]]
    return done


def _grouping(centres: np.ndarray, radii: np.ndarray) -> tuple:
    """Return (order, clusters) of one body's spheres (k, 3), (k,) in its joint's frame [m].

    ``order`` (k,) puts the spheres group by group, cluster by cluster; ``clusters`` lists
    per cluster (centre, radius, groups) with per group (spheres, centre, radius) of its
    bounding sphere, in that order. Kept by the spheres' values (GROUPINGS_KEPT sets, the
    last used): a robot's bodies are the same in every scene, so a scene made anew
    groups only what is new in it (its attached objects).
    """
    key = (centres.shape, centres.tobytes(), radii.tobytes())
    with _GROUPINGS_LOCK:
        found = _GROUPINGS.get(key)
        if found is not None:
            _GROUPINGS.move_to_end(key)
            return found
    order, grouped = [np.zeros(0, dtype=int)], []
    for cluster in compact_groups(centres, GROUP * CLUSTER):
        groups = [cluster[group] for group in compact_groups(centres[cluster], GROUP)]
        order += groups
        inside = np.concatenate(groups)
        grouped.append((*enclosing_sphere(centres[inside], radii[inside]),
                        [(len(group), *enclosing_sphere(centres[group], radii[group]))
                         for group in groups]))
    found = np.concatenate(order), grouped
    with _GROUPINGS_LOCK:
        _GROUPINGS[key] = found
        while len(_GROUPINGS) > GROUPINGS_KEPT:
            _GROUPINGS.popitem(last=False)
    return found


cdef inline double _square(const double* x, const double* y) noexcept nogil:
    """Return the squared distance between the points x and y (3,)."""
    cdef double dx = x[0] - y[0], dy = x[1] - y[1], dz = x[2] - y[2]
    return dx * dx + dy * dy + dz * dz


cdef inline bint _apart(const double* x, const double* y, double reach) noexcept nogil:
    """Return whether x and y are at least ``reach`` apart (no root taken)."""
    return reach <= 0.0 or _square(x, y) >= reach * reach


cdef inline double _max(double x, double y) noexcept nogil:
    """Return the larger of x and y (libm's fmax is a call: it orders NaNs)."""
    return x if x > y else y


cdef inline double _min(double x, double y) noexcept nogil:
    """Return the smaller of x and y."""
    return x if x < y else y


cdef inline double _point_box(const double* p, const double* half) noexcept nogil:
    """Signed distance of a point (box frame) to a box of half sides ``half``."""
    cdef double dx = fabs(p[0]) - half[0], dy = fabs(p[1]) - half[1]
    cdef double dz = fabs(p[2]) - half[2]
    cdef double ox = _max(dx, 0.0), oy = _max(dy, 0.0), oz = _max(dz, 0.0)
    return sqrt(ox * ox + oy * oy + oz * oz) + _min(_max(dx, _max(dy, dz)), 0.0)


cdef inline double _point_cylinder(const double* p, const double* dims) noexcept nogil:
    """Signed distance of a point (cylinder frame, axis z) to (radius, half height)."""
    cdef double dr = sqrt(p[0] * p[0] + p[1] * p[1]) - dims[0]
    cdef double dz = fabs(p[2]) - dims[1]
    cdef double orr = _max(dr, 0.0), oz = _max(dz, 0.0)
    return sqrt(orr * orr + oz * oz) + _min(_max(dr, dz), 0.0)


cdef inline int _skipped(double gap, double closing) noexcept nogil:
    """Return the samples a pair clear by ``gap`` more than needed stays so [-].

    Its bodies close in by at most ``closing`` per sample; at most 2**30 (a path's length).
    """
    if gap <= 0.0:
        return 0
    if gap >= closing * 1073741824.0:
        return 1073741824
    return <int>(gap / closing)


cdef int _state_below(object kernel, const double* q, double cap) noexcept:
    """StateBelow (kernel_api.pxd) of a SphereKernel: :meth:`SphereKernel._first_below`."""
    return (<SphereKernel>kernel)._first_below(q, cap)


cdef class SphereKernel:
    """Spheres, primitives and pairs of one collision scene; scratch for one thread."""

    cdef int dof, joints, bodies, coarse, pairs, moving_coarse
    cdef bint twins_placed
    cdef int[::1] fine, parent, prismatic, about_z, body_kind, body_joint, body_first, body_last
    cdef int[::1] first, second, group_first, placed, group_placed, hint_a, hint_b
    cdef int[::1] cluster_first, cluster_placed, group_body
    # The bodies a joint moves (not on joint 0, the world): the coarse ones first.
    cdef int[::1] moving
    cdef double[:, ::1] cluster_centre, cluster_world
    cdef double[::1] cluster_radius
    cdef double[:, ::1] placement, axis, body_frame, body_dims, bound_centre, sphere_centre
    cdef double[:, ::1] group_centre
    cdef double[::1] bound_radius, sphere_radius, pad, group_radius
    cdef double[:, ::1] world, sphere_world, bound_world, group_world
    cdef double[::1] q_one, out_one
    # Scratch of below_path: per sample the first pair due there, per pair the next one,
    # and per pair its closing speed.
    cdef int[::1] bucket, link
    cdef double[::1] closing
    # Joint-space tables (use_tables): per pair its table or -1; per table its two joints,
    # their grids (first cell's start, cell width, cells) and where its cells start.
    cdef int[::1] table_of, table_joint_a, table_joint_b, table_cells_a, table_cells_b
    cdef int[::1] table_start
    cdef double[::1] table_low_a, table_step_a, table_low_b, table_step_b
    cdef unsigned char[::1] table_data
    cdef double table_unit
    # Points on each body (its joint's frame): body b's are rows witness_first[b] to
    # witness_first[b + 1] of witness_point.
    cdef int[::1] witness_first
    cdef double[:, ::1] witness_point
    # Balls inside each body (its joint's frame): body b's are rows inner_first[b] to
    # inner_first[b + 1].
    cdef int[::1] inner_first
    cdef double[:, ::1] inner_centre
    cdef double[::1] inner_radius
    # The pairs closer_than can prove closer (points on one body, and a primitive or balls
    # inside the other), a frozenset kept by use_witnesses and use_inner.
    cdef readonly object provable

    def __init__(self, parent, placement, axis, prismatic, body_kind, body_joint,
                 body_first, body_last, body_frame, body_dims, bound_centre, bound_radius,
                 sphere_centre, sphere_radius, first, second, pad, fine=None):
        """Take the arrays (see the module docstring); joint 0 is the world.

        parent (J,), placement (J, 12) joint placement in its parent as (R row-major, t),
        axis (J, 3) unit joint axis, prismatic (J,) 1 for prismatic; per body: kind,
        joint, sphere range [first, last), frame (12) of a primitive in its joint, dims
        (box half sides; ball radius; cylinder radius and half height), bounding sphere
        (centre in the joint frame, radius); per sphere: centre (joint frame), radius; per
        pair: the bodies (the second may be a primitive) and the padding to subtract.
        ``fine`` (coarse bodies,): each body's fine twin, itself when it has none; the
        twins come after the bodies pairs name (default: no twins, every body its own).
        """
        as_int = lambda a: np.ascontiguousarray(a, dtype=np.intc)
        as_float = lambda a, width: np.ascontiguousarray(a, dtype=float).reshape(-1, width)
        self.parent, self.prismatic = as_int(parent), as_int(prismatic)
        self.placement, self.axis = as_float(placement, 12), as_float(axis, 3)
        self.joints = len(self.parent)
        self.about_z = as_int([not p and np.allclose(a, (0.0, 0.0, 1.0)) for p, a in
                               zip(np.asarray(self.prismatic), np.asarray(self.axis))])
        self.dof = self.joints - 1
        self.body_kind, self.body_joint = as_int(body_kind), as_int(body_joint)
        self.body_first, self.body_last = as_int(body_first), as_int(body_last)
        self.body_frame, self.body_dims = as_float(body_frame, 12), as_float(body_dims, 3)
        self.bound_centre = as_float(bound_centre, 3)
        self.bound_radius = np.ascontiguousarray(bound_radius, dtype=float)
        self.bodies = len(self.body_kind)
        self.fine = as_int(np.arange(self.bodies) if fine is None else fine)
        self.coarse = len(self.fine)
        self.sphere_centre = as_float(sphere_centre, 3).copy()
        self.sphere_radius = np.array(sphere_radius, dtype=float)
        self.first, self.second = as_int(first), as_int(second)
        self.pad = np.ascontiguousarray(pad, dtype=float)
        self._group()
        self.pairs = len(self.first)
        self.world = np.zeros((self.joints, 12))
        self.sphere_world = np.zeros((len(self.sphere_radius), 3))
        self.bound_world = np.array(self.bound_centre)  # the world's bodies: placed for good
        moving = np.flatnonzero(np.asarray(self.body_joint) != 0)
        self.moving = as_int(moving)
        self.moving_coarse = int((moving < self.coarse).sum())
        self.placed = np.zeros(self.bodies, dtype=np.intc)
        self.hint_a = np.full(max(self.pairs, 1), -1, dtype=np.intc)
        self.hint_b = np.full(max(self.pairs, 1), -1, dtype=np.intc)
        self.q_one, self.out_one = np.zeros(max(self.dof, 1)), np.zeros(max(self.pairs, 1))
        self.bucket = np.empty(64, dtype=np.intc)
        self.link = np.empty(max(self.pairs, 1), dtype=np.intc)
        self.closing = np.empty(max(self.pairs, 1))
        self.table_of = np.full(max(self.pairs, 1), -1, dtype=np.intc)
        self.witness_first = np.zeros(self.coarse + 1, dtype=np.intc)
        self.witness_point = np.zeros((1, 3))
        self.inner_first = np.zeros(self.coarse + 1, dtype=np.intc)
        self.inner_centre, self.inner_radius = np.zeros((1, 3)), np.zeros(1)
        self.provable = frozenset()

    def _group(self) -> None:
        """Cut each body's spheres into clusters of groups of at most GROUP spheres.

        Both compact (see :func:`compact_groups`), each with a bounding sphere: a body's
        spheres are reordered group by group, its groups cluster by cluster, and bodies'
        ranges become ranges of clusters (each body's as :func:`_grouping` gives it).
        """
        first, centres, radii, clusters, cluster_centres, cluster_radii = [], [], [], [], [], []
        body_first, body_last = np.asarray(self.body_first), np.asarray(self.body_last)
        centre, radius = np.asarray(self.sphere_centre), np.asarray(self.sphere_radius)
        owner = []
        for body in range(self.bodies):
            start, a, b = len(clusters), body_first[body], body_last[body]
            order, grouped = _grouping(centre[a:b], radius[a:b])
            centre[a:b], radius[a:b] = centre[a:b][order], radius[a:b][order]
            at = a
            for middle, r, groups in grouped:
                clusters.append(len(first))
                cluster_centres.append(middle)
                cluster_radii.append(r)
                for size, middle, r in groups:
                    first.append(at)
                    owner.append(body)
                    centres.append(middle)
                    radii.append(r)
                    at += size
            body_first[body], body_last[body] = start, len(clusters)
        clusters.append(len(first))
        first.append(len(radius))
        self.group_first = np.array(first, dtype=np.intc)
        self.group_body = np.array(owner + [0], dtype=np.intc)
        self.group_centre = np.array(centres, dtype=float).reshape(-1, 3)
        self.group_radius = np.array(radii, dtype=float)
        self.group_world = np.zeros((len(radii), 3))
        self.group_placed = np.zeros(len(radii), dtype=np.intc)
        self.cluster_first = np.array(clusters, dtype=np.intc)
        self.cluster_centre = np.array(cluster_centres, dtype=float).reshape(-1, 3)
        self.cluster_radius = np.array(cluster_radii, dtype=float)
        self.cluster_world = np.zeros((len(cluster_radii), 3))
        self.cluster_placed = np.zeros(len(cluster_radii), dtype=np.intc)
        self.body_first, self.body_last = (np.ascontiguousarray(body_first, dtype=np.intc),
                                           np.ascontiguousarray(body_last, dtype=np.intc))

    @property
    def pair_count(self) -> int:
        """Number of pairs bounded."""
        return self.pairs

    cdef void _place(self, const double* q) noexcept nogil:
        """Place every joint (``world``) and body's bounding sphere at q (spheres on demand).

        The bodies on joint 0 (the world) stay where __init__ placed them, their spheres
        where they were first placed.
        """
        cdef int i, j, s, b
        cdef double local[12]
        cdef double motion[12]
        cdef double a0, a1, a2, c, si, v
        cdef double* m
        cdef double* w = &self.world[0, 0]
        for j in range(12):
            w[j] = 0.0
        w[0] = w[4] = w[8] = 1.0
        for j in range(1, self.joints):
            m = &self.placement[j, 0]
            if self.about_z[j]:  # R = Rz(q): only the placement's first two columns mix
                c, si = cos(q[j - 1]), sin(q[j - 1])
                for s in range(3):
                    local[3 * s] = m[3 * s] * c + m[3 * s + 1] * si
                    local[3 * s + 1] = m[3 * s + 1] * c - m[3 * s] * si
                    local[3 * s + 2] = m[3 * s + 2]
                local[9], local[10], local[11] = m[9], m[10], m[11]
                _compose(&self.world[self.parent[j], 0], local, &self.world[j, 0])
                continue
            a0, a1, a2 = self.axis[j, 0], self.axis[j, 1], self.axis[j, 2]
            for s in range(12):
                motion[s] = 0.0
            if self.prismatic[j]:
                motion[0] = motion[4] = motion[8] = 1.0
                motion[9], motion[10], motion[11] = a0 * q[j - 1], a1 * q[j - 1], a2 * q[j - 1]
            else:  # Rodrigues: R = c I + (1 - c) a a^T + s [a]x
                c, si = cos(q[j - 1]), sin(q[j - 1])
                v = 1.0 - c
                motion[0], motion[1], motion[2] = c + v * a0 * a0, v * a0 * a1 - si * a2, \
                    v * a0 * a2 + si * a1
                motion[3], motion[4], motion[5] = v * a0 * a1 + si * a2, c + v * a1 * a1, \
                    v * a1 * a2 - si * a0
                motion[6], motion[7], motion[8] = v * a0 * a2 - si * a1, \
                    v * a1 * a2 + si * a0, c + v * a2 * a2
            _compose(m, motion, local)
            _compose(&self.world[self.parent[j], 0], local, &self.world[j, 0])
        for i in range(self.moving_coarse):
            b = self.moving[i]
            _apply(&self.world[self.body_joint[b], 0], &self.bound_centre[b, 0],
                   &self.bound_world[b, 0])
            self.placed[b] = 0
        self.twins_placed = 0

    cdef void _place_twins(self) noexcept nogil:
        """Place the fine twins' bounding spheres, once per configuration."""
        cdef int i, b
        if self.twins_placed:
            return
        self.twins_placed = 1
        for i in range(self.moving_coarse, self.moving.shape[0]):
            b = self.moving[i]
            _apply(&self.world[self.body_joint[b], 0], &self.bound_centre[b, 0],
                   &self.bound_world[b, 0])
            self.placed[b] = 0

    cdef inline void _place_spheres(self, int b) noexcept nogil:
        """Place body b's cluster centres, once per configuration (the first pair that its
        bounding sphere cannot clear asks; most pairs never do)."""
        cdef int c, g
        cdef double* m = &self.world[self.body_joint[b], 0]
        if self.placed[b]:
            return
        self.placed[b] = 1
        for c in range(self.body_first[b], self.body_last[b]):
            _apply(m, &self.cluster_centre[c, 0], &self.cluster_world[c, 0])
            self.cluster_placed[c] = 0
            for g in range(self.cluster_first[c], self.cluster_first[c + 1]):
                self.group_placed[g] = 0

    cdef inline void _place_cluster(self, int b, int c) noexcept nogil:
        """Place the group centres of body b's cluster c, once per configuration."""
        cdef int g
        cdef double* m = &self.world[self.body_joint[b], 0]
        if self.cluster_placed[c]:
            return
        self.cluster_placed[c] = 1
        for g in range(self.cluster_first[c], self.cluster_first[c + 1]):
            _apply(m, &self.group_centre[g, 0], &self.group_world[g, 0])

    cdef inline void _place_group(self, int g) noexcept nogil:
        """Place the spheres of group g (of body group_body[g]), once per configuration."""
        cdef int s
        cdef double* m
        if self.group_placed[g]:
            return
        self.group_placed[g] = 1
        m = &self.world[self.body_joint[self.group_body[g]], 0]
        for s in range(self.group_first[g], self.group_first[g + 1]):
            _apply(m, &self.sphere_centre[s, 0], &self.sphere_world[s, 0])

    cdef inline double _group_pair(self, int g, int h, double best,
                                   double stop) noexcept nogil:
        """Return min(best, the smallest distance between the spheres of groups g and h).

        The first distance found below ``stop`` is returned at once (-inf: never). Group
        g's spheres and group h's centre must be placed (a sphere of g too far from it to
        beat ``best`` is skipped); h's spheres are placed once one of g needs them.
        """
        cdef int i, k
        cdef double radii
        for i in range(self.group_first[g], self.group_first[g + 1]):
            if _apart(&self.sphere_world[i, 0], &self.group_world[h, 0],
                      best + self.sphere_radius[i] + self.group_radius[h]):
                continue
            self._place_group(h)
            for k in range(self.group_first[h], self.group_first[h + 1]):
                radii = self.sphere_radius[i] + self.sphere_radius[k]
                if not _apart(&self.sphere_world[i, 0], &self.sphere_world[k, 0], best + radii):
                    best = sqrt(_square(&self.sphere_world[i, 0],
                                        &self.sphere_world[k, 0])) - radii
                    if best < stop:
                        return best
        return best

    cdef double _spheres_to_spheres(self, int pair, int a, int b, double best,
                                    double stop) noexcept nogil:
        """Return min(best, the smallest distance between the spheres of bodies a and b).

        The first distance found below ``stop`` is returned at once (-inf: never). The
        groups of the smallest distance found become the pair's hint (:meth:`_hinted`;
        pair -1: no hint kept).
        """
        cdef int ca, cb, g, h, near_g = -1, near_h = -1
        cdef double found
        self._place_spheres(a)
        self._place_spheres(b)
        for ca in range(self.body_first[a], self.body_last[a]):
            if _apart(&self.cluster_world[ca, 0], &self.bound_world[b, 0],
                      best + self.cluster_radius[ca] + self.bound_radius[b]):
                continue  # the cluster is too far from the whole of body b
            for cb in range(self.body_first[b], self.body_last[b]):
                if _apart(&self.cluster_world[ca, 0], &self.cluster_world[cb, 0],
                          best + self.cluster_radius[ca] + self.cluster_radius[cb]):
                    continue
                self._place_cluster(a, ca)
                self._place_cluster(b, cb)
                for g in range(self.cluster_first[ca], self.cluster_first[ca + 1]):
                    if _apart(&self.group_world[g, 0], &self.cluster_world[cb, 0],
                              best + self.group_radius[g] + self.cluster_radius[cb]):
                        continue
                    for h in range(self.cluster_first[cb], self.cluster_first[cb + 1]):
                        if _apart(&self.group_world[g, 0], &self.group_world[h, 0],
                                  best + self.group_radius[g] + self.group_radius[h]):
                            continue
                        self._place_group(g)
                        found = self._group_pair(g, h, best, stop)
                        if found < best:
                            best, near_g, near_h = found, g, h
                            if best < stop:
                                if pair >= 0:
                                    self.hint_a[pair], self.hint_b[pair] = g, h
                                return best
        if near_g >= 0 and pair >= 0:
            self.hint_a[pair], self.hint_b[pair] = near_g, near_h
        return best

    cdef double _hinted(self, int pair, int a, int b, double best) noexcept nogil:
        """Return min(best, the smallest distance between the spheres of the pair's hint).

        The hint is the group of body a (and of body b, if it is spheres) of the pair's
        last smallest distance. Along a path it is likely the nearest again: searched
        first, it gives the full search a small ``best`` to skip the other groups with.
        """
        cdef int g = self.hint_a[pair], h, i
        cdef double d
        cdef double m[12]
        if g < 0:
            return best
        if self.body_kind[b] != _SPHERES:
            self._to_frame_of(b, a, m)
            for i in range(self.group_first[g], self.group_first[g + 1]):
                d = (self._in_primitive(b, m, &self.sphere_centre[i, 0])
                     - self.sphere_radius[i])
                if d < best:
                    best = d
            return best
        self._place_spheres(a)
        self._place_group(g)
        h = self.hint_b[pair]
        self._place_spheres(b)
        _apply(&self.world[self.body_joint[b], 0], &self.group_centre[h, 0],
               &self.group_world[h, 0])  # its cluster may not be placed yet
        return self._group_pair(g, h, best, -INFINITY)

    cdef inline double _local_primitive(self, int b, const double* p) noexcept nogil:
        """Return the distance of the point p (primitive b's frame) to it (<= 0 inside)."""
        cdef double* dims = &self.body_dims[b, 0]
        if self.body_kind[b] == _BOX:
            return _point_box(p, dims)
        if self.body_kind[b] == _BALL:
            return sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) - dims[0]
        return _point_cylinder(p, dims)

    cdef inline double _to_primitive(self, int b, const double* p) noexcept nogil:
        """Return the distance of the world point p to primitive b (<= 0 inside)."""
        cdef double x, y, z
        cdef double local[3]
        cdef double* f = &self.body_frame[b, 0]
        x, y, z = p[0] - f[9], p[1] - f[10], p[2] - f[11]
        local[0] = f[0] * x + f[3] * y + f[6] * z  # R^T (p - t)
        local[1] = f[1] * x + f[4] * y + f[7] * z
        local[2] = f[2] * x + f[5] * y + f[8] * z
        return self._local_primitive(b, local)

    cdef inline void _to_frame_of(self, int b, int a, double* m) noexcept nogil:
        """m = the placement of body a's joint in primitive b's frame."""
        cdef double inverse[12]
        _invert(&self.body_frame[b, 0], inverse)
        _compose(inverse, &self.world[self.body_joint[a], 0], m)

    cdef inline double _in_primitive(self, int b, const double* m,
                                     const double* x) noexcept nogil:
        """Return the distance of the point x to primitive b, m taking x to its frame."""
        cdef double local[3]
        _apply(m, x, local)
        return self._local_primitive(b, local)

    cdef double _spheres_to_primitive(self, int pair, int a, int b, double best,
                                      double stop) noexcept nogil:
        """Return min(best, the smallest distance of body a's spheres to primitive b).

        The first distance found below ``stop`` is returned at once (-inf: never); the
        group of the smallest distance found becomes the pair's hint (pair -1: none kept).

        A group whose bounding sphere is at least ``best`` from the primitive itself (not
        from its bounding sphere: a shelf's board has a large one) is skipped. Centres
        are taken from body a's joint frame to the primitive's at once (none is placed
        in the world).
        """
        cdef int c, g, i, near = -1
        cdef double d
        cdef double m[12]
        self._to_frame_of(b, a, m)
        for c in range(self.body_first[a], self.body_last[a]):
            if (self._in_primitive(b, m, &self.cluster_centre[c, 0]) - self.cluster_radius[c]
                    >= best):
                continue
            for g in range(self.cluster_first[c], self.cluster_first[c + 1]):
                if (self._in_primitive(b, m, &self.group_centre[g, 0]) - self.group_radius[g]
                        >= best):
                    continue
                for i in range(self.group_first[g], self.group_first[g + 1]):
                    d = (self._in_primitive(b, m, &self.sphere_centre[i, 0])
                         - self.sphere_radius[i])
                    if d < best:
                        best = d
                        near = g
                        if best < stop:
                            if pair >= 0:
                                self.hint_a[pair] = g
                            return best
        if near >= 0 and pair >= 0:
            self.hint_a[pair] = near
        return best

    cdef void _bounds(self, const double* q, double cap, bint below, double* out,
                      bint fine=False) noexcept nogil:
        """out[k] = pair k's bound at q (:meth:`_pair`), for every pair."""
        cdef int k
        self._place(q)
        for k in range(self.pairs):
            out[k] = self._pair(k, q, cap, below, 0, NULL, NULL, fine)

    cdef inline double _pair(self, int k, const double* q, double cap, bint below,
                             int sample, int* due, const double* closing,
                             bint fine) noexcept nogil:
        """Return pair k's bound at q (placed), capped at ``cap``; with ``below``, a bound
        below the cap is the first sphere distance found below it instead. With ``fine``,
        a bound left below the cap that the bodies' fine twins clear by it is the cap.

        Along a path (``due`` given): q is sample ``sample``, and a pair cleared by its
        bounding spheres' distance d (less its padding) is due again d - cap later, at
        its bodies' closing speed of closing[k] [m per sample] (due[k] set to that
        sample; a pair not cleared keeps its due, at most ``sample``).
        """
        cdef int a = self.first[k], b = self.second[k]
        cdef double reach = cap + self.pad[k], gap, search, stop, found, bound
        if _apart(&self.bound_world[a, 0], &self.bound_world[b, 0],
                  reach + self.bound_radius[a] + self.bound_radius[b]):
            if due != NULL:
                gap = (sqrt(_square(&self.bound_world[a, 0], &self.bound_world[b, 0]))
                       - self.bound_radius[a] - self.bound_radius[b] - reach)
                due[k] = sample + 1 + _skipped(gap, closing[k])
            return cap
        if self.table_of[k] >= 0:  # a joint-space table's bound, before any sphere
            gap = self._table(self.table_of[k], q, False) - reach
            if gap >= 0.0:
                if due != NULL:
                    due[k] = sample + 1 + _skipped(gap, closing[k])
                return cap
        if self.body_kind[b] != _SPHERES:
            gap = (self._to_primitive(b, &self.bound_world[a, 0]) - self.bound_radius[a]
                   - reach)
            if gap >= 0.0:
                if due != NULL:
                    due[k] = sample + 1 + _skipped(gap, closing[k])
                return cap
        # Along a path the spheres are searched beyond the reach, for a margin to skip.
        search = reach if due == NULL else reach + LOOKAHEAD * closing[k]
        stop = reach if below else -INFINITY
        if due != NULL:  # consecutive samples: the last nearest groups first
            search = self._hinted(k, a, b, search)
        if search < stop:
            found = search
        elif self.body_kind[b] == _SPHERES:
            found = self._spheres_to_spheres(k, a, b, search, stop)
        else:
            found = self._spheres_to_primitive(k, a, b, search, stop)
        if found >= reach:  # clear: the cap itself (reach less the padding may round)
            if due != NULL:
                due[k] = sample + 1 + _skipped(found - reach, closing[k])
            return cap
        bound = found - self.pad[k]
        if fine and bound < cap and self._fine(k, q, cap, True) >= cap:
            return cap
        return bound

    cdef void _path(self, const double* qs, int n, double cap, unsigned char* flags,
                    int* due, const double* closing, int* head, int* link) noexcept nogil:
        """flags[i * pairs + k] = 1 where pair k's bound may be below the cap at sample i.

        Along a path (see :meth:`below_path`): only the pairs due at a sample are tested
        there, taken from its bucket (head[i], chained by link, scratch of n and pairs
        ints), and a sample with none is not even placed; each tested pair goes to the
        bucket of the sample it is due at next. flags must be zero on entry.
        """
        cdef int i, j, k, after, start
        for i in range(n):
            head[i] = -1
        for j in range(self.pairs):  # in reverse, so that each bucket's pairs ascend
            k = self.pairs - 1 - j
            start = due[k] if due[k] > 0 else 0
            if start < n:
                link[k], head[start] = head[start], k
        for i in range(n):
            k = head[i]
            if k < 0:
                continue
            self._place(qs + i * self.dof)
            while k >= 0:
                after = link[k]
                if self._pair(k, qs + i * self.dof, cap, True, i, due, closing, False) < cap:
                    flags[i * self.pairs + k] = 1
                start = due[k] if due[k] > i else i + 1
                if start < n:
                    link[k], head[start] = head[start], k
                k = after
        for k in range(self.pairs):
            due[k] = due[k] - n if due[k] > n else 0

    cdef inline double _table(self, int t, const double* q, bint fine) noexcept nogil:
        """Return table t's bound at q (before the pair's padding), of the fine twins'
        spheres with ``fine``; -inf off its grid."""
        cdef double x = (q[self.table_joint_a[t] - 1] - self.table_low_a[t]) / self.table_step_a[t]
        cdef double y = (q[self.table_joint_b[t] - 1] - self.table_low_b[t]) / self.table_step_b[t]
        cdef int code, cells = self.table_cells_a[t] * self.table_cells_b[t]
        if not (x >= 0.0 and y >= 0.0 and x < self.table_cells_a[t]
                and y < self.table_cells_b[t]):
            return -INFINITY
        code = self.table_data[self.table_start[t] + fine * cells
                               + <int>x * self.table_cells_b[t] + <int>y]
        return code * self.table_unit if code else -INFINITY

    cdef double _fine(self, int k, const double* q, double cap, bint below) noexcept nogil:
        """Return pair k's bound by its bodies' fine twins at q (placed), capped at ``cap``;
        with ``below``, the first sphere distance found below the cap instead (less the
        padding).
        """
        cdef int a = self.fine[self.first[k]], b = self.second[k]
        cdef double reach = cap + self.pad[k], found
        cdef double stop = reach if below else -INFINITY
        if self.table_of[k] >= 0 and self._table(self.table_of[k], q, True) >= reach:
            return cap
        if self.body_kind[b] == _SPHERES:
            b = self.fine[b]
        self._place_twins()
        if _apart(&self.bound_world[a, 0], &self.bound_world[b, 0],
                  reach + self.bound_radius[a] + self.bound_radius[b]):
            return cap
        if self.body_kind[b] == _SPHERES:
            found = self._spheres_to_spheres(-1, a, b, reach, stop)
        elif self._to_primitive(b, &self.bound_world[a, 0]) - self.bound_radius[a] >= reach:
            return cap
        else:
            found = self._spheres_to_primitive(-1, a, b, reach, stop)
        return cap if found >= reach else found - self.pad[k]

    def pair_distances(self, int k, int joint_a, int joint_b, values, q, double cap,
                       bint fine=False, rates=None) -> np.ndarray:
        """Return (n,) pair k's sphere distance [m] with joints ``joint_a`` and ``joint_b``
        (1-based, as the model's) at each row of values (n, 2), the others at q (dof,).

        Between the bodies' spheres (``fine``: their fine twins'), before the padding,
        capped at ``cap``: what :meth:`use_tables` tabulates. ``rates`` (2,), if given: how
        far any of the spheres moves relative to the other body's per unit of each joint,
        at most [m/rad or m/m]; a row's search then starts from the last row's distance
        and how far the spheres moved since (neighbours in order are searched fastest).
        """
        cdef double[:, ::1] v = np.ascontiguousarray(values, dtype=float).reshape(-1, 2)
        cdef double[::1] qv = np.array(q, dtype=float)
        cdef bint chained = rates is not None
        cdef double rate_a = rates[0] if chained else 0.0
        cdef double rate_b = rates[1] if chained else 0.0
        cdef double start
        cdef int a, b, i
        if not 0 <= k < self.pairs or self.body_kind[self.second[k]] != _SPHERES:
            raise IndexError(f'no pair of spheres {k} of {self.pairs}')
        if not (1 <= joint_a <= self.dof and 1 <= joint_b <= self.dof):
            raise IndexError(f'joints {joint_a} and {joint_b}: the model has 1 to {self.dof}')
        if qv.shape[0] != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {qv.shape[0]}')
        if not (rate_a >= 0.0 and rate_b >= 0.0 and rate_a < INFINITY and rate_b < INFINITY):
            raise ValueError(f'rates must be finite and not negative, got {rates}')
        out = np.empty(v.shape[0])
        cdef double[::1] ov = out
        a, b = self.first[k], self.second[k]
        if fine:
            a, b = self.fine[a], self.fine[b]
        with nogil:
            for i in range(v.shape[0]):
                qv[joint_a - 1], qv[joint_b - 1] = v[i, 0], v[i, 1]
                self._place(&qv[0])
                self._place_twins()
                start = cap
                if chained and i > 0:  # the last row's distance and the motion since
                    start = _min(cap, ov[i - 1] + 1e-9 + (1.0 + 1e-9) * (
                        rate_a * fabs(v[i, 0] - v[i - 1, 0])
                        + rate_b * fabs(v[i, 1] - v[i - 1, 1])))
                if _apart(&self.bound_world[a, 0], &self.bound_world[b, 0],
                          start + self.bound_radius[a] + self.bound_radius[b]):
                    ov[i] = start
                else:
                    ov[i] = self._spheres_to_spheres(-1, a, b, start, -INFINITY)
        return out

    def use_tables(self, pairs, joints_a, low_a, step_a, joints_b, low_b, step_b, tables,
                   fine_tables, double unit):
        """Bound the pairs by joint-space tables before their spheres are searched.

        Table t belongs to pair pairs[t], whose bodies' relative placement depends on
        joints joints_a[t] and joints_b[t] (1-based) alone; tables[t] (cells a, cells b),
        bytes, holds for the cell of joint a from low_a + i step_a and joint b from
        low_b + j step_b a lower bound of the smallest distance between the bodies'
        spheres (before the padding) anywhere in it, as a multiple of ``unit`` [m] (0: no
        bound); fine_tables[t] of their fine twins'. A pair a table clears by the cap is
        cleared as its search would have: the bounds and flags are the same, found
        sooner. Off every cell the pair is searched as before.
        """
        count = len(tables)
        for name, values in (('pairs', pairs), ('joints_a', joints_a), ('low_a', low_a),
                             ('step_a', step_a), ('joints_b', joints_b), ('low_b', low_b),
                             ('step_b', step_b), ('fine_tables', fine_tables)):
            if len(values) != count:
                raise ValueError(f'{name}: {len(values)} values for {count} tables')
        if not unit > 0.0:
            raise ValueError(f'unit must be positive, got {unit}')
        codes = [np.asarray(t) for pair in zip(tables, fine_tables) for t in pair]
        for t in range(count):
            if not 0 <= pairs[t] < self.pairs or self.body_kind[self.second[pairs[t]]] != _SPHERES:
                raise ValueError(f'table {t}: no pair of spheres {pairs[t]}')
            coarse, fine = codes[2 * t], codes[2 * t + 1]
            if (coarse.dtype != np.uint8 or coarse.ndim != 2 or fine.dtype != np.uint8
                    or fine.shape != coarse.shape):
                raise ValueError(f'table {t}: not two 2-d byte tables of one shape')
            if not (1 <= joints_a[t] <= self.dof and 1 <= joints_b[t] <= self.dof):
                raise ValueError(f'table {t}: joints {joints_a[t]}, {joints_b[t]} not 1 to '
                                 f'{self.dof}')
            if not (step_a[t] > 0.0 and step_b[t] > 0.0):
                raise ValueError(f'table {t}: cells must have a positive width')
        as_int = lambda a: np.ascontiguousarray(a, dtype=np.intc).reshape(-1)
        self.table_unit = unit
        self.table_joint_a, self.table_joint_b = as_int(joints_a), as_int(joints_b)
        self.table_cells_a = as_int([codes[2 * t].shape[0] for t in range(count)])
        self.table_cells_b = as_int([codes[2 * t].shape[1] for t in range(count)])
        self.table_start = as_int(np.cumsum([0] + [2 * codes[2 * t].size
                                                   for t in range(count)])[:count])
        self.table_low_a = np.array(low_a, dtype=float).reshape(-1)
        self.table_step_a = np.array(step_a, dtype=float).reshape(-1)
        self.table_low_b = np.array(low_b, dtype=float).reshape(-1)
        self.table_step_b = np.array(step_b, dtype=float).reshape(-1)
        self.table_data = np.concatenate([c.ravel() for c in codes] or
                                         [np.zeros(1, dtype=np.uint8)])
        self.table_of[:] = -1
        for t in range(count):
            self.table_of[pairs[t]] = t

    def use_witnesses(self, first, points) -> None:
        """Give the bodies points that lie on them, for :meth:`closer_than`.

        Body b's points are rows first[b] to first[b + 1] of points (n, 3), in its joint's
        frame [m]; first (bodies + 1,) ascending from 0 to n, one entry per body pairs
        name and one more (a body with none has two equal entries). Each point must lie
        on its body (a mesh's vertex): a point close to another body then proves the
        bodies at least that close.
        """
        offsets = np.ascontiguousarray(first, dtype=np.intc).reshape(-1)
        rows = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        if (len(offsets) != self.coarse + 1 or offsets[0] != 0
                or offsets[self.coarse] != len(rows) or (np.diff(offsets) < 0).any()):
            raise ValueError(f'first: expected {self.coarse + 1} ascending offsets from 0 to '
                             f'{len(rows)}')
        self.witness_first = offsets
        self.witness_point = rows if len(rows) else np.zeros((1, 3))
        self._find_provable()

    def use_inner(self, first, centres, radii) -> None:
        """Give the bodies balls that lie inside them, for :meth:`closer_than`.

        Body b's balls are rows first[b] to first[b + 1] of centres (n, 3) (its joint's
        frame) and radii (n,) [m]; first as for :meth:`use_witnesses`. Each ball must lie
        inside its body: a point of another body in it is then inside this one.
        """
        offsets = np.ascontiguousarray(first, dtype=np.intc).reshape(-1)
        rows = np.ascontiguousarray(centres, dtype=float).reshape(-1, 3)
        reach = np.ascontiguousarray(radii, dtype=float).reshape(-1)
        if (len(offsets) != self.coarse + 1 or offsets[0] != 0 or len(reach) != len(rows)
                or offsets[self.coarse] != len(rows) or (np.diff(offsets) < 0).any()):
            raise ValueError(f'first: expected {self.coarse + 1} ascending offsets from 0 to '
                             f'{len(rows)}, one radius per centre')
        self.inner_first = offsets
        self.inner_centre = rows if len(rows) else np.zeros((1, 3))
        self.inner_radius = reach if len(reach) else np.zeros(1)
        self._find_provable()

    def _find_provable(self) -> None:
        """Keep the pairs closer_than can prove closer (``provable``)."""
        self.provable = frozenset(k for k in range(self.pairs) if self._can_prove(k))

    cdef bint _can_prove(self, int k) noexcept:
        """Return whether pair k has the points (and balls) for closer_than to prove it."""
        cdef int a = self.first[k], b = self.second[k]
        if self.body_kind[b] == _SPHERES:
            return self._has_points_and_balls(a, b) or self._has_points_and_balls(b, a)
        return self.witness_first[a] < self.witness_first[a + 1]

    def closer_than(self, int k, q, double margin) -> bool:
        """Return whether pair k's bodies are proven closer than ``margin`` [m] at q (dof,).

        Before the pair's padding; ``margin`` positive. True when one of its first body's
        points (:meth:`use_witnesses`) is closer than the margin to the second, a
        primitive (or inside it), or when, the second a body of spheres, a point of one
        body lies in a ball inside the other (:meth:`use_inner`: the first SELF_POINTS
        points of each): the bodies are then that close at least (overlapping, for a
        ball), whatever the rest of them. False proves nothing.
        """
        cdef double[::1] qv = np.ascontiguousarray(q, dtype=float)
        cdef int a, b, i
        cdef bint found = False
        cdef double m[12]
        if qv.shape[0] != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {qv.shape[0]}')
        if not 0 <= k < self.pairs:
            raise IndexError(f'no pair {k} of {self.pairs}')
        if not margin > 0.0:
            return False
        if not self._can_prove(k):
            return False
        a, b = self.first[k], self.second[k]
        if self.body_kind[b] == _SPHERES:
            with nogil:
                self._place(&qv[0])
                found = self._point_in_balls(a, b) or self._point_in_balls(b, a)
            return found
        with nogil:
            self._place(&qv[0])
            self._to_frame_of(b, a, m)
            for i in range(self.witness_first[a], self.witness_first[a + 1]):
                if self._in_primitive(b, m, &self.witness_point[i, 0]) < margin:
                    found = True
                    break
        return found

    cdef inline bint _has_points_and_balls(self, int x, int y) noexcept nogil:
        """Return whether body x has points and body y balls (coarse bodies only)."""
        return (x < self.coarse and y < self.coarse
                and self.witness_first[x] < self.witness_first[x + 1]
                and self.inner_first[y] < self.inner_first[y + 1])

    cdef bint _point_in_balls(self, int x, int y) noexcept nogil:
        """Return whether one of body x's first SELF_POINTS points lies in a ball of body
        y (placed: world)."""
        cdef int i, j, last
        cdef double inverse[12]
        cdef double m[12]
        cdef double p[3]
        cdef double* c
        if not self._has_points_and_balls(x, y):
            return False
        _invert(&self.world[self.body_joint[y], 0], inverse)
        _compose(inverse, &self.world[self.body_joint[x], 0], m)  # x's joint in y's
        last = self.witness_first[x] + SELF_POINTS
        if last > self.witness_first[x + 1]:
            last = self.witness_first[x + 1]
        c = &self.bound_centre[y, 0]
        for i in range(self.witness_first[x], last):
            _apply(m, &self.witness_point[i, 0], p)
            if _apart(p, c, self.bound_radius[y]):
                continue  # outside the whole of body y
            for j in range(self.inner_first[y], self.inner_first[y + 1]):
                if not _apart(p, &self.inner_centre[j, 0], self.inner_radius[j]):
                    return True
        return False

    def table_bounds(self, q, bint fine=False) -> np.ndarray:
        """Return (pairs,) each pair's table bound at q (dof,) before its padding [m].

        -inf for a pair without a table or off its grid (see :meth:`use_tables`).
        """
        cdef double[::1] qv = np.ascontiguousarray(q, dtype=float)
        cdef int k
        if qv.shape[0] != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {qv.shape[0]}')
        out = np.full(self.pairs, -np.inf)
        for k in range(self.pairs):
            if self.table_of[k] >= 0:
                out[k] = self._table(self.table_of[k], &qv[0], fine)
        return out

    def fine_bounds(self, q, pairs, caps) -> np.ndarray:
        """Return (len(pairs),) the pairs' bounds at q by their bodies' fine twins [m].

        Each capped at its cap (``caps``: one per pair, or one for all). The twins contain
        the bodies too, so each is a lower bound of the pair's clearance as :meth:`bounds`'
        is, and the larger of the two holds; only the pairs listed are searched.
        """
        cdef int i
        pairs = list(pairs)
        if len(q) != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {len(q)}')
        for i in pairs:
            if not 0 <= i < self.pairs:
                raise IndexError(f'no pair {i} of {self.pairs}')
        for i in range(self.dof):
            self.q_one[i] = q[i]
        cdef double[::1] cap = np.broadcast_to(np.asarray(caps, dtype=float),
                                               (len(pairs),)).copy()
        out = np.empty(len(pairs))
        cdef double[::1] ov = out
        if pairs:
            self._place(&self.q_one[0])
            for i in range(len(pairs)):
                ov[i] = self._fine(pairs[i], &self.q_one[0], cap[i], False)
        return out

    def next_exact(self, flags, samples, int row, int pair, double clearance,
                   double within, double clear, closing, due, int total,
                   double lookahead, double hope_cap):
        """Go on along a piece of a path's check; return the next pair that needs coal.

        ``flags`` (n, pairs) are :meth:`below_path`'s for ``samples`` (n, dof), read and
        cleared here; ``closing`` and ``due`` as given to it (``due`` updated), ``total``
        the whole path's sample count. From (row, pair), every flagged pair, rows in
        order, is bounded by its bodies' fine twins at its sample, capped at
        max(hope, clear) with hope = within + min(lookahead * closing, hope_cap); one
        these clear by ``clear`` skips floor((bound - within) / closing) samples
        (conservative advancement: its flags there are cleared, its due moved on), and the
        next is looked at. Returns (row, pair, hope) of the first that is not
        cleared so, or None at the piece's end. ``pair`` >= 0 resumes after that pair of
        ``row``, whose clearance [m] the caller found to be at least ``clearance`` (at
        least ``within``): it is skipped on by that first.
        """
        cdef unsigned char[:, ::1] fv = flags.view(np.uint8)
        cdef double[:, ::1] qv = self._rows(samples)
        cdef double[::1] cv = np.ascontiguousarray(closing, dtype=float)
        cdef int[::1] dv = due
        cdef int n = fv.shape[0], k, placed = -1
        cdef double hope = 0.0, bound
        cdef bint found = False
        if (fv.shape[1] != self.pairs or qv.shape[0] != n or cv.shape[0] != self.pairs
                or dv.shape[0] != self.pairs):
            raise ValueError('flags, samples, closing and due do not match the pairs')
        if not 0 <= row <= n or not -1 <= pair < self.pairs:
            raise IndexError(f'no row {row} of {n} or pair {pair} of {self.pairs}')
        with nogil:
            if pair >= 0:
                self._skip_on(fv, row, pair, clearance, within, cv[pair], dv, total)
            k = pair + 1
            while row < n and not found:
                while k < self.pairs:
                    if fv[row, k]:
                        if placed != row:
                            self._place(&qv[row, 0])
                            placed = row
                        hope = within + _min(lookahead * cv[k], hope_cap)
                        bound = self._fine(k, &qv[row, 0], _max(hope, clear), False)
                        if bound < clear:
                            found = True
                            break
                        self._skip_on(fv, row, k, bound, within, cv[k], dv, total)
                    k += 1
                if not found:
                    row += 1
                    k = 0
        if not found:
            return None
        return row, k, hope

    cdef inline void _skip_on(self, unsigned char[:, ::1] flags, int row, int k,
                              double clearance, double within, double closing, int[::1] due,
                              int total) noexcept nogil:
        """Clear pair k's flags for the samples after ``row`` that ``clearance`` proves
        clear of ``within`` at its closing speed, and move its due count past them."""
        cdef double skipped = (clearance - within) / closing
        cdef int ahead, r, n = flags.shape[0]
        if skipped > total:
            skipped = total
        ahead = <int>skipped
        for r in range(row + 1, row + 1 + ahead):
            if r >= n:
                break
            flags[r, k] = 0
        if row + 1 + ahead - n > due[k]:
            due[k] = row + 1 + ahead - n

    def bounds(self, q, double cap=INFINITY, bint fine=False):
        """Return (pairs,) lower bounds of the pairs' clearances at q (dof,) [m].

        ``fine``: the pairs below the cap are bounded again by the fine twins, and those
        these clear by it get the cap.
        """
        cdef double[::1] qv = np.ascontiguousarray(q, dtype=float)
        out = np.empty(self.pairs)
        cdef double[::1] ov = out
        if qv.shape[0] != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {qv.shape[0]}')
        if self.pairs:
            self._bounds(&qv[0], cap, False, &ov[0], fine)
        return out

    cdef int _first_below(self, const double* q, double cap) noexcept nogil:
        """Return the first pair whose bound at q (dof,), fine twins too, is below ``cap``.

        -1 when there is none: every pair is then clear by ``cap`` [m] (as when
        ``below(q, cap, fine=True)`` is empty); the pairs after the first found are not
        bounded.
        """
        cdef int k
        if self.pairs:
            self._place(q)
        for k in range(self.pairs):
            if self._pair(k, q, cap, True, 0, NULL, NULL, True) < cap:
                return k
        return -1

    def state_below(self):
        """Return the capsule of :meth:`_first_below` for compiled planners (kernel_api.pxd)."""
        return PyCapsule_New(<void*>_state_below, b'dq_planner.collision_kernel.StateBelow', NULL)

    def below(self, q, double cap, bint fine=False) -> list:
        """Return the pairs (ascending) whose bound at q (dof,) is below ``cap`` [m].

        As ``np.flatnonzero(bounds(q, cap) < cap)``, sooner: a pair's sphere loop stops at
        the first distance below the cap, and q may be any sequence of floats (a sampling
        planner's state, read once) with no array made. Only the pairs listed can be
        closer than the cap. ``fine``: as for :meth:`bounds`.
        """
        cdef int i, k
        if len(q) != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {len(q)}')
        for i in range(self.dof):
            self.q_one[i] = q[i]
        if not self.pairs:
            return []
        with nogil:
            self._bounds(&self.q_one[0], cap, True, &self.out_one[0], fine)
        return [k for k in range(self.pairs) if self.out_one[k] < cap]

    def below_batch(self, qs, double cap):
        """Return (n, pairs) whether each pair's bound is below ``cap`` at each of qs (n, dof)."""
        cdef double[:, ::1] qv = self._rows(qs)
        flags = np.zeros((qv.shape[0], self.pairs), dtype=bool)
        cdef unsigned char[:, ::1] fv = flags.view(np.uint8)
        cdef int i, k
        if self.pairs:
            with nogil:
                for i in range(qv.shape[0]):
                    self._bounds(&qv[i, 0], cap, True, &self.out_one[0])
                    for k in range(self.pairs):
                        fv[i, k] = self.out_one[k] < cap
        return flags

    def bounds_batch(self, qs, double cap=INFINITY):
        """Return (n, pairs) lower bounds at each of the n configurations qs (n, dof)."""
        cdef double[:, ::1] qv = self._rows(qs)
        out = np.empty((qv.shape[0], self.pairs))
        cdef double[:, ::1] ov = out
        cdef int i
        if self.pairs:
            with nogil:
                for i in range(qv.shape[0]):
                    self._bounds(&qv[i, 0], cap, False, &ov[i, 0])
        return out

    def below_path(self, samples, closing, double cap, due):
        """Return (n, pairs) whether each pair's bound may be below ``cap`` at each sample.

        As ``below_batch(samples, cap)``, for consecutive samples (n, dof) of a path
        along which the bodies of pair k close in by at most closing[k] (pairs,) [m] from
        one sample to the next: a pair whose bounding spheres are d apart (less its
        padding) is skipped for the next floor((d - cap) / closing[k]) samples
        (conservative advancement), so a flag may be missing only where the bound is at
        least the cap. Only the pairs marked at a sample can be closer than the cap there.
        ``due`` (pairs,) int32, read and updated: how many samples from the first one
        given each pair is known clear for already; on return, from the sample after the
        last (a path checked a piece at a time carries it on).
        """
        cdef double[:, ::1] qv = self._rows(samples)
        cdef double[::1] given = np.ascontiguousarray(closing, dtype=float)
        cdef int[::1] skip = due
        cdef int k, n = qv.shape[0]
        if given.shape[0] != self.pairs or skip.shape[0] != self.pairs:
            raise ValueError(f'expected {self.pairs} closing speeds and due counts, got '
                             f'{given.shape[0]} and {skip.shape[0]}')
        flags = np.zeros((n, self.pairs), dtype=bool)
        cdef unsigned char[:, ::1] fv = flags.view(np.uint8)
        if self.bucket.shape[0] < n:
            self.bucket = np.empty(n, dtype=np.intc)
        if self.pairs:
            with nogil:
                for k in range(self.pairs):  # a pair that cannot close in still may
                    self.closing[k] = _max(given[k], 1e-12)
                self._path(&qv[0, 0] if n else NULL, n, cap, &fv[0, 0] if n else NULL,
                           &skip[0], &self.closing[0], &self.bucket[0], &self.link[0])
        return flags

    def _rows(self, qs) -> np.ndarray:
        """Return qs (n, dof) as a C-contiguous array of floats, checking its width."""
        rows = np.ascontiguousarray(qs, dtype=float)
        width = rows.shape[rows.ndim - 1]  # no negative indices here (wraparound)
        if width != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {width}')
        return rows.reshape(-1, self.dof)

    def joint_placements(self, q):
        """Return (joints, 3, 4) world placements [R | t] of every joint at q."""
        cdef double[::1] qv = np.ascontiguousarray(q, dtype=float)
        if qv.shape[0] != self.dof:
            raise ValueError(f'expected {self.dof} joint values, got {qv.shape[0]}')
        self._place(&qv[0])
        w = np.asarray(self.world)
        return np.concatenate([w[:, :9].reshape(-1, 3, 3), w[:, 9:, None]], axis=2)
