# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The joint step's inner loop, compiled: bounded damped least squares and the IK update.

``bounded_least_squares`` solves

    minimise   |J x - t|^2 + damping |x|^2
    subject to lower <= x <= upper

by a primal active-set method (Nocedal and Wright, Numerical Optimization, 2nd ed.,
algorithm 16.3, with bounds as the only constraints). It starts at x = 0 with every
variable free, so its first subproblem is the unbounded damped step
``J^T (J J^T + damping I)^-1 t``; a step that touches no bound ends there. Each subproblem
fixes the variables at their bounds and solves for the free ones with the smaller of the
two normal-equation forms (Cholesky), so a redundant arm's 7 free joints cost a 6x6 solve.

``GoalStep`` is one iteration of the IK loop (:mod:`dq_planner.ik`) to a fixed goal: the
tip pose from Pinocchio's placement, its quaternion, the step ``[dp; 2 vec(a_goal a*)]``
(the seed's ``X^-1 J2 (gamma_goal - gamma)``, :func:`dq_planner.differential.tip_twist`),
the errors, and the bounded step. In Python this took about 40 us per iteration, most of
it interpreter and call overhead on 7-element arrays; here it takes 1.5-4 us.
"""

from libc.math cimport atan2, cos, fabs, isfinite, sin, sqrt
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy

import numpy as np

cdef enum:
    # Active-set iterations allowed per variable before the feasible point reached is kept.
    _ITERATIONS_PER_VARIABLE = 3
    # Damping tries: a Cholesky factorisation that fails is retried with 100x the damping.
    _DAMPING_TRIES = 8
    # State of a variable in the working set.
    _FREE = 0
    _AT_UPPER = 1
    _AT_LOWER = 2


cdef bint _cholesky_solve(double* a, double* b, Py_ssize_t n) noexcept nogil:
    """Solve ``a y = b`` in place (b becomes y) for a symmetric positive definite (n x n).

    a is row-major; its lower triangle is overwritten by the Cholesky factor. Returns
    False when a is not positive definite in floating point.
    """
    cdef Py_ssize_t i, j, k
    cdef double s, d
    for j in range(n):
        s = a[j * n + j]
        for k in range(j):
            s -= a[j * n + k] * a[j * n + k]
        if s <= 0.0:
            return False
        d = sqrt(s)
        a[j * n + j] = d
        for i in range(j + 1, n):
            s = a[i * n + j]
            for k in range(j):
                s -= a[i * n + k] * a[j * n + k]
            a[i * n + j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i * n + k] * b[k]
        b[i] = s / a[i * n + i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= a[k * n + i] * b[k]
        b[i] = s / a[i * n + i]
    return True


cdef bint _free_optimum(const double* jac, Py_ssize_t rows, Py_ssize_t n, const double* t,
                        const double* x, const char* state, double damping, double* target,
                        Py_ssize_t* index, double* rhs, double* normal) noexcept nogil:
    """Write into ``target`` the optimum over the free variables, the others fixed at x.

    ``jac`` is row-major (rows x n). Scratch: index (n), rhs (max(rows, n)), normal
    (max(rows, n)^2). Returns False if the normal equations are not positive definite.
    """
    cdef Py_ssize_t i, j, a, b, m = 0
    cdef double s
    for j in range(n):
        if state[j] == _FREE:
            index[m] = j
            m += 1
    if m == 0:
        return True
    # residual left for the free variables: t - J_fixed x_fixed
    for i in range(rows):
        s = t[i]
        for j in range(n):
            if state[j] != _FREE:
                s -= jac[i * n + j] * x[j]
        rhs[i] = s
    if m > rows:
        # x_F = J_F^T (J_F J_F^T + damping I)^-1 r
        for a in range(rows):
            for b in range(a + 1):
                s = 0.0
                for j in range(m):
                    s += jac[a * n + index[j]] * jac[b * n + index[j]]
                normal[a * rows + b] = s
                normal[b * rows + a] = s
            normal[a * rows + a] += damping
        if not _cholesky_solve(normal, rhs, rows):
            return False
        for j in range(m):
            s = 0.0
            for i in range(rows):
                s += jac[i * n + index[j]] * rhs[i]
            target[index[j]] = s
    else:
        # x_F = (J_F^T J_F + damping I)^-1 J_F^T r; target doubles as the right-hand side
        for a in range(m):
            s = 0.0
            for i in range(rows):
                s += jac[i * n + index[a]] * rhs[i]
            target[index[a]] = s
            for b in range(a + 1):
                s = 0.0
                for i in range(rows):
                    s += jac[i * n + index[a]] * jac[i * n + index[b]]
                normal[a * m + b] = s
                normal[b * m + a] = s
            normal[a * m + a] += damping
        for a in range(m):
            rhs[a] = target[index[a]]
        if not _cholesky_solve(normal, rhs, m):
            return False
        for a in range(m):
            target[index[a]] = rhs[a]
    return True


cdef Py_ssize_t _work_size(Py_ssize_t rows, Py_ssize_t n) noexcept nogil:
    """Return the doubles of scratch :func:`_solve_box` needs."""
    cdef Py_ssize_t big = rows if rows > n else n
    return n + rows + big + big * big


cdef int _solve_box(const double* jac, Py_ssize_t rows, Py_ssize_t n, const double* t,
                    const double* lower, const double* upper, double damping, double* x,
                    double* work, char* state, Py_ssize_t* index) noexcept nogil:
    """Solve the bounded problem into x (n); return the active-set iterations, -1 if cut short.

    x is always within the bounds, also when cut short. Scratch: work
    (:func:`_work_size`), state (n), index (n). Needs lower <= upper.
    """
    cdef double* target = work  # n
    cdef double* residual = target + n  # rows
    cdef double* rhs = residual + rows  # max(rows, n)
    cdef double* normal = rhs + (rows if rows > n else n)  # max(rows, n)^2
    cdef Py_ssize_t i, j, iteration, blocking, release, tries = 0
    cdef double alpha, step, room, gradient, violation, worst, tolerance = 0.0
    cdef char side
    for j in range(n):
        if lower[j] > 0.0:
            x[j], state[j] = lower[j], _AT_LOWER
        elif upper[j] < 0.0:
            x[j], state[j] = upper[j], _AT_UPPER
        else:
            x[j], state[j] = 0.0, _FREE
        gradient = 0.0
        for i in range(rows):
            gradient += jac[i * n + j] * t[i]
        if gradient > tolerance:
            tolerance = gradient
        elif -gradient > tolerance:
            tolerance = -gradient
    # multipliers this small are rounding noise: releasing on them would cycle
    tolerance = 1e-12 * (1.0 + tolerance)
    for iteration in range(_ITERATIONS_PER_VARIABLE * n + 2):
        while not _free_optimum(jac, rows, n, t, x, state, damping, target, index, rhs,
                                normal):
            tries += 1
            if tries >= _DAMPING_TRIES:
                return -1
            damping = damping * 100.0 if damping > 1e-12 else 1e-12
        # walk towards the subproblem's optimum until the first bound
        alpha, blocking, side = 1.0, -1, _FREE
        for j in range(n):
            if state[j] == _FREE:
                step = target[j] - x[j]
                if step > 0.0 and x[j] + step > upper[j]:
                    room = (upper[j] - x[j]) / step
                    if room < alpha:
                        alpha, blocking, side = room, j, _AT_UPPER
                elif step < 0.0 and x[j] + step < lower[j]:
                    room = (lower[j] - x[j]) / step
                    if room < alpha:
                        alpha, blocking, side = room, j, _AT_LOWER
        for j in range(n):
            if state[j] == _FREE:
                x[j] += alpha * (target[j] - x[j])
        if blocking >= 0:
            state[blocking] = side
            x[blocking] = upper[blocking] if side == _AT_UPPER else lower[blocking]
            continue
        # optimal for this working set: release the bound whose multiplier is most wrong
        for i in range(rows):
            residual[i] = -t[i]
            for j in range(n):
                residual[i] += jac[i * n + j] * x[j]
        worst, release = tolerance, -1
        for j in range(n):
            if state[j] == _FREE or lower[j] >= upper[j]:
                continue
            gradient = damping * x[j]
            for i in range(rows):
                gradient += jac[i * n + j] * residual[i]
            # the objective falls by leaving the bound when this is positive
            violation = gradient if state[j] == _AT_UPPER else -gradient
            if violation > worst:
                worst, release = violation, j
        if release < 0:
            return iteration + 1
        state[release] = _FREE
    return -1


cdef class _Scratch:
    """Buffers for one problem size, allocated once."""

    cdef Py_ssize_t rows, n
    cdef double* jac
    cdef double* t
    cdef double* work
    cdef double* x
    cdef double* low
    cdef double* high
    cdef char* state
    cdef Py_ssize_t* index

    def __cinit__(self, Py_ssize_t rows, Py_ssize_t n):
        self.rows, self.n = rows, n
        self.jac = <double*> malloc(sizeof(double) * rows * n)
        self.t = <double*> malloc(sizeof(double) * rows)
        self.work = <double*> malloc(sizeof(double) * _work_size(rows, n))
        self.x = <double*> malloc(sizeof(double) * n)
        self.low = <double*> malloc(sizeof(double) * n)
        self.high = <double*> malloc(sizeof(double) * n)
        self.state = <char*> malloc(n)
        self.index = <Py_ssize_t*> malloc(sizeof(Py_ssize_t) * n)
        if not (self.jac and self.t and self.work and self.x and self.low and self.high and self.state
                and self.index):
            raise MemoryError()

    def __dealloc__(self):
        free(self.jac)
        free(self.t)
        free(self.work)
        free(self.x)
        free(self.low)
        free(self.high)
        free(self.state)
        free(self.index)

    cdef int solve(self, const double* t, double damping) noexcept nogil:
        return _solve_box(self.jac, self.rows, self.n, t, self.low, self.high, damping,
                          self.x, self.work, self.state, self.index)


_SCRATCH = {}


def bounded_least_squares(const double[:, :] jacobian, const double[:] twist,
                          const double[:] lower, const double[:] upper, double damping):
    """Return x (n,) minimising ``|J x - t|^2 + damping |x|^2`` within ``lower <= x <= upper``.

    Args:
        jacobian: J (rows x n), any memory layout.
        twist: t (rows,).
        lower: lower bounds (n,), may be -inf.
        upper: upper bounds (n,), may be inf; ``lower <= upper``.
        damping: > 0.
    """
    cdef Py_ssize_t rows = jacobian.shape[0], n = jacobian.shape[1], i, j
    if twist.shape[0] != rows or lower.shape[0] != n or upper.shape[0] != n:
        raise ValueError('bounded_least_squares: array sizes do not match the Jacobian')
    if not damping > 0.0:
        raise ValueError(f'bounded_least_squares: damping must be > 0, got {damping}')
    key = (rows, n)
    cdef _Scratch scratch = _SCRATCH.get(key)
    if scratch is None:
        scratch = _SCRATCH[key] = _Scratch(rows, n)
    out = np.empty(n)
    cdef double[::1] x = out
    # From here to the copy out, no Python code runs: the GIL guards the shared scratch.
    for i in range(rows):
        scratch.t[i] = twist[i]
    for j in range(n):
        if not lower[j] <= upper[j]:
            raise ValueError(f'bounded_least_squares: lower[{j}] > upper[{j}]')
        scratch.low[j], scratch.high[j] = lower[j], upper[j]
        for i in range(rows):
            scratch.jac[i * n + j] = jacobian[i, j]
    scratch.solve(scratch.t, damping)
    memcpy(&x[0], scratch.x, sizeof(double) * n)
    return out


cdef inline double _rotation_angle(double w, double vector_norm) noexcept nogil:
    """The angle [rad] in [0, pi] of a unit quaternion (w, v) from w and |v|.

    The one rotation-angle formula of dq_planner (:func:`rotation_angle`): 2 atan2(|v|, |w|),
    accurate at every angle and the same for q and -q.
    """
    return 2.0 * atan2(vector_norm, fabs(w))


def rotation_angle(double w, double vector_norm) -> float:
    """Return the angle [rad] in [0, pi] of a unit quaternion (w, v) given w and |v|."""
    return _rotation_angle(w, vector_norm)


cdef void _shepperd(const double* r, double* q) noexcept nogil:
    """Set q (w, x, y, z) to the quaternion of the row-major rotation matrix r (3x3).

    Shepperd's method: divide by the largest of four candidates. The one implementation of
    quaternion-from-matrix in dq_planner (:func:`dq_planner.quaternion.from_matrix` calls it
    through :func:`quaternion_from_rotation`).
    """
    cdef double s, trace = r[0] + r[4] + r[8]
    if trace > 0.0:
        s = 2.0 * sqrt(trace + 1.0)
        q[0], q[1], q[2], q[3] = 0.25 * s, (r[7] - r[5]) / s, (r[2] - r[6]) / s, (r[3] - r[1]) / s
    elif r[0] > r[4] and r[0] > r[8]:
        s = 2.0 * sqrt(1.0 + r[0] - r[4] - r[8])
        q[0], q[1], q[2], q[3] = (r[7] - r[5]) / s, 0.25 * s, (r[1] + r[3]) / s, (r[2] + r[6]) / s
    elif r[4] > r[8]:
        s = 2.0 * sqrt(1.0 + r[4] - r[0] - r[8])
        q[0], q[1], q[2], q[3] = (r[2] - r[6]) / s, (r[1] + r[3]) / s, 0.25 * s, (r[5] + r[7]) / s
    else:
        s = 2.0 * sqrt(1.0 + r[8] - r[0] - r[4])
        q[0], q[1], q[2], q[3] = (r[3] - r[1]) / s, (r[2] + r[6]) / s, (r[5] + r[7]) / s, 0.25 * s



cdef void _base_pose(const double* base_r, const double* base_t, const double[:, :] world_tip,
                     double* p, double* a) noexcept nogil:
    """Set p (3) and a (w, x, y, z) to the tip pose in the base frame from world_tip (4x4)."""
    cdef double r[9]
    cdef double s
    cdef Py_ssize_t i, j, k
    for i in range(3):
        p[i] = base_t[i]
        for j in range(3):
            p[i] += base_r[3 * i + j] * world_tip[j, 3]
            s = 0.0
            for k in range(3):
                s += base_r[3 * i + k] * world_tip[k, j]
            r[3 * i + j] = s
    _shepperd(r, a)


cdef void _base_jacobian(const double* base_r, const double[:, :] world_jacobian, Py_ssize_t n,
                         double* jac) noexcept nogil:
    """Set jac (6 x n, row-major) to the world-axes tip Jacobian rotated into base axes."""
    cdef Py_ssize_t i, j, k
    cdef double s
    for i in range(3):
        for j in range(n):
            s = 0.0
            for k in range(3):
                s += base_r[3 * i + k] * world_jacobian[k, j]
            jac[i * n + j] = s
            s = 0.0
            for k in range(3):
                s += base_r[3 * i + k] * world_jacobian[3 + k, j]
            jac[(3 + i) * n + j] = s


cdef void _twist_towards(const double* p, const double* a, const double* target_p,
                         const double* target_a, double* twist) noexcept nogil:
    """Set twist (6) to ``[p_t - p; 2 vec(a_t a*)]``, the step from pose (p, a) to the target.

    This is :func:`dq_planner.differential.tip_twist` of ``gamma_step``: ``2 J1(a) da`` with
    the target quaternion taken in a's hemisphere equals ``2 vec(a_t a*)`` (J1(a) a = 0).
    """
    cdef double w = a[0], x = a[1], y = a[2], z = a[3]
    cdef double gw = target_a[0], gx = target_a[1], gy = target_a[2], gz = target_a[3]
    cdef Py_ssize_t i
    if gw * w + gx * x + gy * y + gz * z < 0.0:
        gw, gx, gy, gz = -gw, -gx, -gy, -gz
    for i in range(3):
        twist[i] = target_p[i] - p[i]
    twist[3] = 2.0 * (gx * w - gw * x + gz * y - gy * z)
    twist[4] = 2.0 * (gy * w - gw * y + gx * z - gz * x)
    twist[5] = 2.0 * (gz * w - gw * z + gy * x - gx * y)


cdef inline double _twist_angle(const double* twist) noexcept nogil:
    """The rotation angle [rad] of a twist ``[dp; 2 vec(a_t a*)]`` (a_t in a's hemisphere)."""
    cdef double s = 0.5 * sqrt(twist[3] * twist[3] + twist[4] * twist[4] + twist[5] * twist[5])
    s = s if s < 1.0 else 1.0
    return _rotation_angle(sqrt(1.0 - s * s), s)


cdef inline double _norm3(const double* v) noexcept nogil:
    return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def quaternion_from_rotation(const double[:, :] rotation):
    """Return the quaternion (w, x, y, z) (4,) of a 3x3 rotation matrix, not normalised."""
    if rotation.shape[0] != 3 or rotation.shape[1] != 3:
        raise ValueError('quaternion_from_rotation: expected a 3x3 matrix')
    cdef double r[9]
    cdef double q[4]
    cdef Py_ssize_t i, j
    for i in range(3):
        for j in range(3):
            r[3 * i + j] = rotation[i, j]
    _shepperd(r, q)
    return np.array([q[0], q[1], q[2], q[3]])


cdef _read_goal(goal_position, goal_quaternion, base_from_world, double* goal_p,
                double* goal_a, double* base_r, double* base_t):
    """Copy a goal (3,) and (w, x, y, z), and base_from_world's rotation and translation."""
    cdef Py_ssize_t i, j
    position = np.asarray(goal_position, dtype=np.float64)
    quaternion = np.asarray(goal_quaternion, dtype=np.float64)
    base = np.asarray(base_from_world, dtype=np.float64)
    for i in range(3):
        goal_p[i] = position[i]
        base_t[i] = base[i, 3]
        for j in range(3):
            base_r[3 * i + j] = base[i, j]
    for i in range(4):
        goal_a[i] = quaternion[i]


cdef class GoalStep:
    """One IK iteration to a fixed goal: errors, then the bounded damped step.

    The tip pose and Jacobian come in Pinocchio's world frame (the model root) and are
    taken to the chain's base frame with ``base_from_world``.
    """

    cdef double goal_p[3]
    cdef double goal_a[4]
    cdef double base_r[9]
    cdef double base_t[3]
    cdef double twist[6]
    cdef double damping, error_damping, position_tolerance, orientation_tolerance
    cdef Py_ssize_t n
    cdef double[::1] lower, upper
    cdef _Scratch scratch

    def __init__(self, goal_position, goal_quaternion, base_from_world, lower, upper,
                 double damping, double error_damping, double position_tolerance,
                 double orientation_tolerance):
        """Precompute the goal and limits.

        Args:
            goal_position: tip goal position (3,) in the base frame [m].
            goal_quaternion: tip goal orientation (w, x, y, z), unit, in the base frame.
            base_from_world: 4x4 pose of Pinocchio's world in the base frame.
            lower: joint lower limits (dof,) [rad or m], may be -inf.
            upper: joint upper limits (dof,) [rad or m], may be inf.
            damping: constant damping of the least squares [-], > 0.
            error_damping: extra damping per squared error (m + rad) [-], >= 0.
            position_tolerance: converged when the tip is this close [m] ...
            orientation_tolerance: ... and turned this little [rad].
        """
        _read_goal(goal_position, goal_quaternion, base_from_world, self.goal_p, self.goal_a,
                   self.base_r, self.base_t)
        self.lower = np.array(lower, dtype=np.float64)
        self.upper = np.array(upper, dtype=np.float64)
        self.n = self.lower.shape[0]
        self.damping, self.error_damping = damping, error_damping
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance
        self.scratch = _Scratch(6, self.n)

    cdef _check_tip(self, const double[:, :] world_tip):
        if world_tip.shape[0] != 4 or world_tip.shape[1] != 4:
            raise ValueError('GoalStep: the tip placement must be a 4x4 matrix')

    cdef void _tip_twist(self, const double[:, :] world_tip) noexcept nogil:
        """Set self.twist to ``[p_goal - p; 2 vec(a_goal a*)]`` for the tip at world_tip."""
        cdef double p[3]
        cdef double a[4]
        _base_pose(self.base_r, self.base_t, world_tip, p, a)
        _twist_towards(p, a, self.goal_p, self.goal_a, self.twist)

    def tip_twist(self, const double[:, :] world_tip):
        """Return the step ``[dp; 2 vec(a_goal a*)]`` (6,) from the tip at world_tip (4x4)."""
        self._check_tip(world_tip)
        self._tip_twist(world_tip)
        return np.array([self.twist[i] for i in range(6)])

    def distance(self, const double[:, :] world_tip, double rotation_weight):
        """Return |dp| [m] + rotation_weight [m/rad] * |2 vec(a_goal a*)| for the tip."""
        self._check_tip(world_tip)
        self._tip_twist(world_tip)
        cdef double* v = self.twist
        return _norm3(v) + rotation_weight * _norm3(v + 3)

    def update(self, const double[:, :] world_jacobian, const double[:, :] world_tip,
               q):
        """Return (converged, position error [m], orientation error [rad], next q).

        Args:
            world_jacobian: tip Jacobian (6 x dof) in world axes at the tip origin
                (Pinocchio's LOCAL_WORLD_ALIGNED), rows ``[pdot; omega]``.
            world_tip: tip placement (4x4) in the world frame.
            q: the joint coordinates (dof,) both were computed at, within the limits.

        When converged, next q is q itself; otherwise it is q plus the bounded step,
        within the limits.
        """
        cdef Py_ssize_t i, j, k, n = self.n
        cdef const double[::1] current = q
        cdef double s, position_error, orientation_error, error
        cdef double* v = self.twist
        cdef _Scratch scratch = self.scratch
        if world_jacobian.shape[0] != 6 or world_jacobian.shape[1] != n or current.shape[0] != n:
            raise ValueError('GoalStep.update: the Jacobian or q does not match the chain')
        self._check_tip(world_tip)
        with nogil:
            self._tip_twist(world_tip)
            position_error = _norm3(v)
            orientation_error = _twist_angle(v)
        if (position_error <= self.position_tolerance
                and orientation_error <= self.orientation_tolerance):
            return True, position_error, orientation_error, q
        out = np.empty(n)
        cdef double[::1] next_q = out
        with nogil:
            _base_jacobian(self.base_r, world_jacobian, n, scratch.jac)
            for j in range(n):
                scratch.low[j] = self.lower[j] - current[j]
                scratch.high[j] = self.upper[j] - current[j]
            error = position_error + orientation_error
            scratch.solve(v, self.damping + self.error_damping * error * error)
            for j in range(n):
                s = current[j] + scratch.x[j]
                if s < self.lower[j]:
                    s = self.lower[j]
                elif s > self.upper[j]:
                    s = self.upper[j]
                next_q[j] = s
        return False, position_error, orientation_error, out


cdef inline void _multiply(const double* p, const double* q, double* out) noexcept nogil:
    """Set out to the Hamilton product ``p q`` of (w, x, y, z) quaternions (out not p or q)."""
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]


cdef void _screw_exp(const double* twist, double tau, double* real, double* dual) noexcept nogil:
    """Set (real, dual) to ``exp(0.5 tau (omega + eps rho))``, twist = (omega, rho).

    :meth:`dq_planner.dual_quaternion.DualQuaternion.exp`, with its series below
    SERIES_ANGLE (1e-4 rad).
    """
    cdef double omega[3]
    cdef double rho[3]
    cdef double theta, k, w_dot_r, cross
    cdef Py_ssize_t i
    for i in range(3):
        omega[i], rho[i] = tau * twist[i], tau * twist[3 + i]
    theta = _norm3(omega)
    if theta < 1e-4:
        k = 0.5 - theta * theta / 48.0
        cross = -1.0 / 24.0 + theta * theta / 960.0
    else:
        k = sin(0.5 * theta) / theta
        cross = (0.5 * cos(0.5 * theta) - k) / (theta * theta)
    w_dot_r = omega[0] * rho[0] + omega[1] * rho[1] + omega[2] * rho[2]
    real[0], dual[0] = cos(0.5 * theta), -0.5 * w_dot_r * k
    for i in range(3):
        real[1 + i] = k * omega[i]
        dual[1 + i] = k * rho[i] + w_dot_r * cross * omega[i]


cdef class ScrewStep:
    """One iteration of the screw planning loop (:mod:`dq_planner.planner`), compiled.

    Holds the goal, the screw being tracked (its start pose and the log of the relative
    screw), and the tip pose and Jacobian of the last :meth:`measure`, in the chain's base
    frame. The loop's logic (progress along the screw, stalls, re-anchoring, collision
    rows) stays in Python; the arithmetic of an iteration runs here: in Python it took
    about 200 us per iteration, most of it interpreter overhead on 4- to 7-element arrays.
    """

    cdef double goal_p[3]
    cdef double goal_a[4]
    cdef double base_r[9]
    cdef double base_t[3]
    cdef double start_real[4]
    cdef double start_dual[4]
    cdef double screw[6]
    cdef double p[3]
    cdef double a[4]
    cdef double twist_[6]
    cdef double normal[36]
    cdef double rhs[6]
    cdef double beta, damping, posture_gain, max_joint_step, max_linear_step, max_angular_step
    cdef bint measured
    cdef Py_ssize_t n
    cdef double[::1] lower, upper, posture, motion
    cdef _Scratch scratch

    def __init__(self, goal_position, goal_quaternion, base_from_world, lower, upper,
                 double beta, double damping, double posture_gain, double max_joint_step,
                 double max_linear_step, double max_angular_step):
        """Precompute the goal, limits and gains.

        Args:
            goal_position: tip goal position (3,) in the base frame [m].
            goal_quaternion: tip goal orientation (w, x, y, z), unit, in the base frame.
            base_from_world: 4x4 pose of Pinocchio's world in the base frame.
            lower: joint lower limits (dof,) [rad or m], may be -inf.
            upper: joint upper limits (dof,) [rad or m], may be inf.
            beta: the notes' step gain on the twist towards the target [-].
            damping: damping of the least squares [-], > 0.
            posture_gain: gain of the null-space pull towards mid-range [-], >= 0.
            max_joint_step: largest change of a joint per step [rad or m].
            max_linear_step: the tip keeps up while within this distance [m] of its target ...
            max_angular_step: ... and this angle [rad].
        """
        _read_goal(goal_position, goal_quaternion, base_from_world, self.goal_p, self.goal_a,
                   self.base_r, self.base_t)
        self.lower = np.array(lower, dtype=np.float64)
        self.upper = np.array(upper, dtype=np.float64)
        self.n = self.lower.shape[0]
        if self.upper.shape[0] != self.n:
            raise ValueError('ScrewStep: lower and upper limits differ in size')
        self.posture = np.zeros(self.n)
        self.motion = np.zeros(self.n)
        if not damping > 0.0:
            raise ValueError(f'ScrewStep: damping must be > 0, got {damping}')
        self.beta, self.damping, self.posture_gain = beta, damping, posture_gain
        self.max_joint_step = max_joint_step
        self.max_linear_step, self.max_angular_step = max_linear_step, max_angular_step
        self.scratch = _Scratch(6, self.n)
        self.measured = False
        self.anchor(np.array((1.0, 0.0, 0.0, 0.0)), np.zeros(4), np.zeros(6))

    def anchor(self, start_real, start_dual, screw):
        """Track the screw from the pose (start_real, start_dual) with log ``screw``.

        Args:
            start_real: real part (4,) of the unit dual quaternion where the screw starts.
            start_dual: its dual part (4,).
            screw: ``(omega, rho)`` (6,), the log of the relative screw from start to goal.
        """
        cdef const double[:] r = np.asarray(start_real, dtype=np.float64)
        cdef const double[:] d = np.asarray(start_dual, dtype=np.float64)
        cdef const double[:] xi = np.asarray(screw, dtype=np.float64)
        cdef Py_ssize_t i
        if r.shape[0] != 4 or d.shape[0] != 4 or xi.shape[0] != 6:
            raise ValueError('ScrewStep.anchor: expected a (4,) real, (4,) dual and (6,) screw')
        for i in range(4):
            self.start_real[i], self.start_dual[i] = r[i], d[i]
        for i in range(6):
            self.screw[i] = xi[i]

    def measure(self, const double[:, :] world_jacobian, const double[:, :] world_tip):
        """Take in the tip pose and Jacobian; return (position [m], orientation [rad]) errors.

        Args:
            world_jacobian: tip Jacobian (6 x dof) in world axes at the tip origin
                (Pinocchio's LOCAL_WORLD_ALIGNED), rows ``[pdot; omega]``.
            world_tip: tip placement (4x4) in the world frame.

        The errors are the tip's distance from the goal and its rotation angle from it.
        """
        if world_tip.shape[0] != 4 or world_tip.shape[1] != 4:
            raise ValueError('ScrewStep.measure: the tip placement must be a 4x4 matrix')
        if world_jacobian.shape[0] != 6 or world_jacobian.shape[1] != self.n:
            raise ValueError('ScrewStep.measure: the Jacobian does not match the chain')
        cdef double error[6]
        with nogil:
            _base_pose(self.base_r, self.base_t, world_tip, self.p, self.a)
            _base_jacobian(self.base_r, world_jacobian, self.n, self.scratch.jac)
            _twist_towards(self.p, self.a, self.goal_p, self.goal_a, error)
        self.measured = True
        return _norm3(error), _twist_angle(error)

    cdef _check_measured(self):
        if not self.measured:
            raise RuntimeError('ScrewStep: call measure() before using the tip pose')

    def gamma(self):
        """Return the measured tip's ``gamma = [p; a]`` (7,): position [m], quaternion (w >= 0)."""
        self._check_measured()
        return np.array((self.p[0], self.p[1], self.p[2],
                         self.a[0], self.a[1], self.a[2], self.a[3]))

    def jacobian(self):
        """Return the measured tip Jacobian (6 x dof) in base axes, rows ``[pdot; omega]``."""
        self._check_measured()
        out = np.empty((6, self.n))
        cdef double[:, ::1] view = out
        memcpy(&view[0, 0], self.scratch.jac, sizeof(double) * 6 * self.n)
        return out

    cdef void _target(self, double tau, double* tp, double* ta) noexcept nogil:
        """Set (tp, ta) to the pose at tau on the screw, ``A_0 exp(tau log(A_0^-1 A_f))``.

        At tau >= 1 the target is the goal itself (not the screw's rounded end).
        """
        cdef double real[4]
        cdef double dual[4]
        cdef double target_dual[4]
        cdef double product[4]
        cdef double conjugate[4]
        cdef Py_ssize_t i
        if tau >= 1.0:
            for i in range(3):
                tp[i] = self.goal_p[i]
            for i in range(4):
                ta[i] = self.goal_a[i]
            return
        _screw_exp(self.screw, tau, real, dual)
        _multiply(self.start_real, real, ta)
        _multiply(self.start_real, dual, target_dual)
        _multiply(self.start_dual, real, product)
        for i in range(4):
            target_dual[i] += product[i]
        conjugate[0] = ta[0]
        for i in range(1, 4):
            conjugate[i] = -ta[i]
        _multiply(target_dual, conjugate, product)  # the position is 2 vec(d r*)
        for i in range(3):
            tp[i] = 2.0 * product[1 + i]

    cdef void _twist_to(self, double tau) noexcept nogil:
        """Set self.twist_ to the step from the measured tip to the target at tau."""
        cdef double tp[3]
        cdef double ta[4]
        self._target(tau, tp, ta)
        _twist_towards(self.p, self.a, tp, ta, self.twist_)

    def keeps_up(self, double tau):
        """Return whether the tip is within one step of the target at tau on the screw."""
        self._check_measured()
        self._twist_to(tau)
        return (_norm3(self.twist_) <= self.max_linear_step
                and _twist_angle(self.twist_) <= self.max_angular_step)

    def lag(self, double tau):
        """Return (distance [m], rotation angle [rad]) of the tip from the target at tau."""
        self._check_measured()
        self._twist_to(tau)
        return _norm3(self.twist_), _twist_angle(self.twist_)

    def twist(self, double tau):
        """Return ``beta * [dp; 2 vec(a_t a*)]`` (6,) from the tip to the target at tau."""
        self._check_measured()
        self._twist_to(tau)
        return np.array([self.beta * self.twist_[i] for i in range(6)])

    def step(self, q, double tau, double posture_scale=1.0):
        """Return the next joint coordinates (dof,) from q towards the target at tau.

        The bounded damped least-squares step for ``beta`` times the twist to the target,
        each joint moving at most ``max_joint_step`` and staying within its limits, plus
        as much of the posture step's null-space part as those bounds allow
        (:func:`dq_planner.step.bounded_step` with :func:`dq_planner.step.posture_step`),
        its gain scaled by ``posture_scale``. q must be the configuration of the last
        :meth:`measure`, within the limits.
        """
        self._check_measured()
        cdef const double[::1] current = np.ascontiguousarray(q, dtype=np.float64)
        cdef Py_ssize_t n = self.n
        if current.shape[0] != n:
            raise ValueError('ScrewStep.step: q does not match the chain')
        out = np.empty(n)
        cdef double[::1] next_q = out
        with nogil:
            self._step(current, tau, posture_scale * self.posture_gain, next_q)
        return out

    cdef void _step(self, const double[::1] q, double tau, double gain,
                    double[::1] next_q) noexcept nogil:
        cdef Py_ssize_t i, j, k, n = self.n
        cdef double s, trace, middle, half_span, offset, alpha, room
        cdef double* jac = self.scratch.jac
        cdef bint projected
        self._twist_to(tau)
        for i in range(6):
            self.twist_[i] *= self.beta
        for j in range(n):
            s = self.lower[j] - q[j]
            self.scratch.low[j] = s if s > -self.max_joint_step else -self.max_joint_step
            s = self.upper[j] - q[j]
            self.scratch.high[j] = s if s < self.max_joint_step else self.max_joint_step
        self.scratch.solve(self.twist_, self.damping)
        # posture: gain (middle - q) |middle - q| / (span / 2), zero for unbounded joints
        for j in range(n):
            if isfinite(self.lower[j]) and isfinite(self.upper[j]):
                middle = 0.5 * (self.lower[j] + self.upper[j])
                half_span = 0.5 * (self.upper[j] - self.lower[j])
                offset = middle - q[j]
                self.posture[j] = gain * offset * fabs(offset) / half_span
            else:
                self.posture[j] = 0.0
        # its null-space part (I - J^T (J J^T)^-1 J) posture; J J^T gets a rounding-level
        # ridge so that a singular J still factorises
        trace = 0.0
        for i in range(6):
            s = 0.0
            for j in range(n):
                s += jac[i * n + j] * self.posture[j]
            self.rhs[i] = s
            for k in range(i + 1):
                s = 0.0
                for j in range(n):
                    s += jac[i * n + j] * jac[k * n + j]
                self.normal[6 * i + k] = s
                self.normal[6 * k + i] = s
            trace += self.normal[7 * i]
        for i in range(6):
            self.normal[7 * i] += 1e-12 * (1.0 + trace)
        projected = _cholesky_solve(self.normal, self.rhs, 6)
        alpha = 1.0
        for j in range(n):
            s = self.posture[j]
            for i in range(6):
                s -= jac[i * n + j] * self.rhs[i]
            self.motion[j] = s if projected else 0.0
            # as much of it as keeps x + alpha motion within the bounds
            if self.motion[j] > 0.0:
                room = (self.scratch.high[j] - self.scratch.x[j]) / self.motion[j]
            elif self.motion[j] < 0.0:
                room = (self.scratch.low[j] - self.scratch.x[j]) / self.motion[j]
            else:
                continue
            if room < alpha:
                alpha = room
        if alpha < 0.0:
            alpha = 0.0
        for j in range(n):
            s = q[j] + self.scratch.x[j] + alpha * self.motion[j]
            if s < self.lower[j]:
                s = self.lower[j]
            elif s > self.upper[j]:
                s = self.upper[j]
            next_q[j] = s
