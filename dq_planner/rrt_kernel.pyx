# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""RRTConnect and its path shortcutting in joint space, compiled, on the collision kernel.

The algorithm is OMPL's RRTConnect (Kuffner and LaValle 2000, as ompl::geometric::
RRTConnect): two trees, one from the start and one from the goals, each step growing
one towards a uniform sample by at most ``reach`` (L2 in joint space) and the other
towards the new state until it is blocked or the trees meet. A state is checked by the
kernel's bounds from C (:meth:`SphereKernel.state_below`); only a state the bounds cannot
clear (a few per cent in cluttered scenes) goes to the exact check given (coal, in
Python). A motion a -> b is checked at n + 1 states a + (k / n)(b - a), n the smallest
count for which no link point moves more than ``step`` [m] between two of them by the
joints' motion rates [m per rad or m] (as :func:`dq_planner.joint_space.path_is_clear`
samples it when ``step`` is its CHECK_MOTION), b first and then the rest in bisection
order (a contact in the middle is found early). The path found is then shortened as
OMPL's simplifier does it: random vertex shortcuts, then random partial shortcuts between
points inside segments, at most ROUNDS rounds of each, until one saves less than MIN_GAIN
of the length or the time is up. A shortcut is taken where it is clear every
``final_step`` too; its states the bounds cannot clear get the exact check only while the
search's SHORTCUT_EXACT last (then they count as not clear): at 0.2 ms a state on meshes,
the tries along an obstacle would otherwise ask it hundreds of times.
"""

from cpython.pycapsule cimport PyCapsule_GetPointer
from libc.math cimport ceil, fabs, sqrt
from libc.stdint cimport uint64_t
from libc.stdlib cimport free, realloc

from dq_planner.kernel_api cimport StateBelow

import time

import numpy as np

cdef enum:
    _TRAPPED = 0
    _ADVANCED = 1
    _REACHED = 2

cdef enum:  # what a state the bounds cannot clear gets
    _NOT_CLEAR = 0  # counted as not clear
    _EXACT = 1  # the exact check
    _SPARE = 2  # the exact check while the shortcuts' share of them lasts

# Rounds of shortcuts at most (OMPL's simplify: 5), and the share of the path's length a
# round must save for another to follow [-].
cdef int ROUNDS = 5
cdef double MIN_GAIN = 0.01
# Exact checks the shortcuts of one search may ask for, at most [-]: on meshes each costs
# about 0.2 ms, and the tries along an obstacle met hundreds.
SHORTCUT_EXACT = 128


cdef struct Tree:
    double* q  # (size, dof) states
    int* parent  # the state each one was grown from; -1 for a root
    int size, capacity


cdef int _add(Tree* tree, const double* q, int parent, int dof) except -1:
    """Append state q grown from ``parent``; return its index."""
    cdef int i
    cdef void* grown
    if tree.size == tree.capacity:
        tree.capacity = 2 * tree.capacity if tree.capacity else 256
        grown = realloc(tree.q, tree.capacity * dof * sizeof(double))
        if grown == NULL:
            raise MemoryError()
        tree.q = <double*>grown
        grown = realloc(tree.parent, tree.capacity * sizeof(int))
        if grown == NULL:
            raise MemoryError()
        tree.parent = <int*>grown
    for i in range(dof):
        tree.q[tree.size * dof + i] = q[i]
    tree.parent[tree.size] = parent
    tree.size += 1
    return tree.size - 1


cdef int _nearest(const Tree* tree, const double* q, int dof) noexcept nogil:
    """Return the index of the tree's state nearest q (L2), by a scan."""
    cdef int i, j, best = 0
    cdef double d, e, least = 1e300
    cdef const double* x
    for i in range(tree.size):
        x = tree.q + i * dof
        d = 0.0
        for j in range(dof):
            e = x[j] - q[j]
            d += e * e
        if d < least:
            least, best = d, i
    return best


cdef inline double _distance(const double* a, const double* b, int dof) noexcept nogil:
    """Return |a - b| (L2) in joint space."""
    cdef int i
    cdef double d = 0.0, e
    for i in range(dof):
        e = a[i] - b[i]
        d += e * e
    return sqrt(d)


cdef inline uint64_t _next(uint64_t* state) noexcept nogil:
    """Return the next number of a xorshift64* generator."""
    state[0] ^= state[0] >> 12
    state[0] ^= state[0] << 25
    state[0] ^= state[0] >> 27
    return state[0] * <uint64_t>2685821657736338717


cdef inline double _uniform(uint64_t* state) noexcept nogil:
    """Return a uniform number in [0, 1)."""
    return (_next(state) >> 11) * (1.0 / 9007199254740992.0)


cdef class _Search:
    """One search's checks, trees' scratch and counters."""

    cdef int dof
    cdef StateBelow below
    cdef object kernel, exact
    cdef double within, step, final_step
    cdef double[::1] rates, low, high, scratch
    cdef public long states, exact_states, spare

    def __init__(self, kernel, exact, double within, rates, low, high, double step,
                 double final_step):
        """Take the kernel, the exact check (a configuration -> bool) and the limits."""
        self.kernel, self.exact, self.within = kernel, exact, within
        self.step, self.final_step = step, final_step
        self.below = <StateBelow>PyCapsule_GetPointer(kernel.state_below(),
                                                      b'dq_planner.collision_kernel.StateBelow')
        self.rates = np.ascontiguousarray(rates, dtype=float)
        self.low = np.ascontiguousarray(low, dtype=float)
        self.high = np.ascontiguousarray(high, dtype=float)
        self.dof = self.low.shape[0]
        self.scratch = np.empty(self.dof)
        self.states = self.exact_states = 0
        self.spare = SHORTCUT_EXACT

    cdef int valid(self, const double* q, int exact) except -1:
        """Return 1 when every pair at q is beyond ``within``, else 0.

        A state the bounds cannot clear gets what ``exact`` says (NOT_CLEAR, EXACT, SPARE).
        """
        self.states += 1
        if self.below(self.kernel, q, self.within) < 0:
            return 1
        if exact == _NOT_CLEAR or exact == _SPARE and self.spare <= 0:
            return 0
        if exact == _SPARE:
            self.spare -= 1
        self.exact_states += 1
        return 1 if self.exact(_as_list(q, self.dof)) else 0

    cdef int motion(self, const double* a, const double* b, double step,
                    int exact) except -1:
        """Return 1 when the motion a -> b is clear at its states ``step`` apart (a excepted).

        ``exact`` as for :meth:`valid`.
        """
        cdef int i, k, n, level
        cdef double link = 0.0
        for i in range(self.dof):
            link += fabs(b[i] - a[i]) * self.rates[i]
        n = max(1, <int>ceil(link / step))
        if not self.valid(b, exact):
            return 0
        level = 1
        while level < n:
            level <<= 1
        while level >= 1:  # the odd multiples of each power of two, coarsest first
            k = level
            while k < n:
                for i in range(self.dof):
                    self.scratch[i] = a[i] + (b[i] - a[i]) * k / n
                if not self.valid(&self.scratch[0], exact):
                    return 0
                k += 2 * level
            level >>= 1
        return 1

    cdef int grow(self, Tree* tree, const double* toward, double reach,
                  double* added) except -1:
        """Grow ``tree`` towards ``toward`` by at most ``reach``: TRAPPED, ADVANCED or REACHED.

        The state added is copied to ``added``. A motion's checked states are the same
        either way along it, so the goal tree's run from the tree too.
        """
        cdef int i, near = _nearest(tree, toward, self.dof)
        cdef const double* x = tree.q + near * self.dof
        cdef double d = _distance(x, toward, self.dof)
        cdef bint reached = d <= reach
        for i in range(self.dof):
            added[i] = toward[i] if reached else x[i] + (toward[i] - x[i]) * reach / d
        if not self.motion(x, added, self.step, _EXACT):
            return _TRAPPED
        _add(tree, added, near, self.dof)
        return _REACHED if reached else _ADVANCED

    cdef int shortcut(self, const double* a, const double* b) except -1:
        """Return whether a shortcut a -> b is clear: at ``step``, then at ``final_step``.

        A state the bounds cannot clear gets the exact check while the search's
        SHORTCUT_EXACT last, then counts as not clear.
        """
        return self.motion(a, b, self.step, _SPARE) and (
            self.final_step >= self.step or self.motion(a, b, self.final_step, _SPARE))


cdef list _as_list(const double* q, int dof):
    """Return q (dof,) as a list of floats."""
    cdef int i
    out = []
    for i in range(dof):
        out.append(q[i])
    return out


cdef object _branch(const Tree* tree, int index, int dof):
    """Return the states from the tree's root to ``index`` (k, dof)."""
    rows = []
    while index >= 0:
        rows.append(_as_list(tree.q + index * dof, dof))
        index = tree.parent[index]
    return rows[::-1]


def rrt_connect(kernel, exact, double within, q_start, goals, low, high, rates,
                double step, double final_step, double reach, double deadline,
                double simplify_share, should_stop=None, unsigned long long seed=1):
    """Return (states (k, dof) from q_start to one of ``goals`` or None, states checked).

    ``kernel`` a SphereKernel, ``exact`` its scene's ``is_clear`` at ``within`` [m] (a
    configuration -> bool, asked where the kernel's bounds cannot clear a state);
    ``goals`` (n, dof), those outside [low, high] left out; ``rates`` (dof,) each joint's
    largest link motion per unit [m per rad or m]; ``step`` [m] the link motion between
    the checked states of a motion, a shortcut's checked again every ``final_step`` [m]
    (the path's own check) when that is finer; ``reach`` [rad or m] how far a tree grows
    at once; ``deadline`` a ``time.perf_counter()`` by which the search ends;
    ``simplify_share`` of what is then left, the shortcuts; ``should_stop`` returning
    True stops both. The states checked: the kernel's and, of them, the exact ones.
    """
    search = _Search(kernel, exact, within, rates, low, high, step, final_step)
    cdef int dof = search.dof, i, j, side, status, joint_a = -1, joint_b = -1
    cdef bint inside
    cdef Tree trees[2]
    cdef double[::1] start = np.ascontiguousarray(q_start, dtype=float)
    cdef double[:, ::1] targets = np.ascontiguousarray(np.atleast_2d(goals), dtype=float)
    cdef double[::1] sample = np.empty(dof), added = np.empty(dof)
    cdef uint64_t state = (seed * <uint64_t>0x9E3779B97F4A7C15) | 1  # 0 is xorshift's fixed point
    cdef Tree* tree
    cdef Tree* other
    for i in range(2):
        trees[i].q, trees[i].parent, trees[i].size, trees[i].capacity = NULL, NULL, 0, 0
    try:
        if not search.valid(&start[0], _EXACT):
            return None, (search.states, search.exact_states)
        _add(&trees[0], &start[0], -1, dof)
        for i in range(targets.shape[0]):
            inside = True
            for j in range(dof):
                inside = inside and search.low[j] <= targets[i, j] <= search.high[j]
            if inside and search.valid(&targets[i, 0], _EXACT):
                _add(&trees[1], &targets[i, 0], -1, dof)
        if not trees[1].size:
            return None, (search.states, search.exact_states)
        side = 0
        while joint_a < 0:
            # Every iteration, and every step of a connect: one growth checks tens of
            # states, and a clock costs less than one.
            if _late(deadline, should_stop):
                return None, (search.states, search.exact_states)
            for i in range(dof):
                sample[i] = search.low[i] + _uniform(&state) * (search.high[i] - search.low[i])
            tree, other = &trees[side], &trees[1 - side]
            if search.grow(tree, &sample[0], reach, &added[0]) != _TRAPPED:
                sample[:] = added
                status = _ADVANCED
                while status == _ADVANCED and not _late(deadline, should_stop):
                    status = search.grow(other, &sample[0], reach, &added[0])
                if status == _REACHED:  # both trees end at the sample: join them there
                    joint_a = tree.size - 1 if side == 0 else other.size - 1
                    joint_b = other.size - 1 if side == 0 else tree.size - 1
            side = 1 - side
        path = np.array(_branch(&trees[0], joint_a, dof)
                        + _branch(&trees[1], trees[1].parent[joint_b], dof)[::-1])
    finally:
        for i in range(2):
            free(trees[i].q)
            free(trees[i].parent)
    now = time.perf_counter()
    path = _shortcut(search, path, now + simplify_share * max(0.0, deadline - now),
                     should_stop, &state)
    return path, (search.states, search.exact_states)


cdef object _shortcut(_Search search, path, double end, should_stop, uint64_t* state):
    """Return ``path`` (k, dof) shortened by random vertex and partial shortcuts by ``end``.

    As OMPL's PathSimplifier (reduceVertices, shortcutPath): a shortcut replaces what lies
    between two points by the straight motion between them when that motion is clear, by
    :meth:`_Search.shortcut`. Rounds of each alternate, at most ROUNDS (as OMPL's
    simplify), until one shortens the path by less than MIN_GAIN of its length.
    """
    cdef double[:, ::1] p
    cdef double[::1] a = np.empty(search.dof), b = np.empty(search.dof)
    cdef int n, i, j, k, tries, empty, dof = search.dof, rounds = 0
    cdef double sa, sb, t, before, length = _total(path)
    cdef bint better = True
    path = np.ascontiguousarray(path, dtype=float)
    while (better and rounds < ROUNDS and len(path) > 2
           and not _late(end, should_stop)):
        rounds += 1
        # Vertex shortcuts: join two vertices, drop those between.
        n, empty, tries = len(path), 0, 0
        while empty < n // 2 + 1 and tries < n and len(path) > 2:
            p = path
            n = len(path)
            tries += 1
            i = <int>(_uniform(state) * n)
            j = <int>(_uniform(state) * n)
            if abs(i - j) < 2:
                empty += 1
                continue
            i, j = min(i, j), max(i, j)
            if search.shortcut(&p[i, 0], &p[j, 0]):
                path = np.concatenate((path[:i + 1], path[j:]))
                empty = 0
            else:
                empty += 1
            if _late(end, should_stop):
                return path
        # Partial shortcuts: join points inside two segments, drop what lies between.
        n, empty, tries = len(path), 0, 0
        while empty < n // 2 + 1 and tries < 2 * n and len(path) > 2:
            p = path
            n = len(path)
            tries += 1
            sa, sb = _uniform(state) * (n - 1), _uniform(state) * (n - 1)
            sa, sb = min(sa, sb), max(sa, sb)
            i, j = <int>sa, <int>sb
            if j == i:  # one segment: straight already
                empty += 1
                continue
            for k in range(dof):
                t = sa - i
                a[k] = p[i, k] + (p[i + 1, k] - p[i, k]) * t
                t = sb - j
                b[k] = p[j, k] + (p[j + 1, k] - p[j, k]) * t
            if _length(p, i, sa, j, sb) - _distance(&a[0], &b[0], dof) < 1e-9:
                empty += 1
                continue
            if search.shortcut(&a[0], &b[0]):
                path = np.concatenate((path[:i + 1], np.asarray(a)[None], np.asarray(b)[None],
                                       path[j + 1:]))
                empty = 0
            else:
                empty += 1
            if _late(end, should_stop):
                return path
        before, length = length, _total(path)
        better = length < (1.0 - MIN_GAIN) * before
    return path


cdef double _total(path) except -1:
    """Return the length (L2 in joint space) of ``path`` (k, dof)."""
    cdef double[:, ::1] p = np.ascontiguousarray(path, dtype=float)
    return _length(p, 0, 0.0, p.shape[0] - 2, p.shape[0] - 1.0) if p.shape[0] > 1 else 0.0


cdef bint _late(double end, should_stop) except -1:
    """Return whether ``end`` (``time.perf_counter()``) has passed or should_stop says so."""
    return time.perf_counter() > end or (should_stop is not None and bool(should_stop()))


cdef double _length(double[:, ::1] p, int i, double sa, int j, double sb) noexcept:
    """Return the path's length from position sa (on segment i) to sb (on segment j)."""
    cdef int dof = p.shape[1], k
    cdef double total = 0.0
    for k in range(i + 1, j + 1):
        total += _distance(&p[k - 1, 0], &p[k, 0], dof)
    total -= (sa - i) * _distance(&p[i, 0], &p[i + 1, 0], dof)
    total += (sb - j) * _distance(&p[j, 0], &p[j + 1, 0], dof)
    return total
