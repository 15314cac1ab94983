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

from libc.math cimport atan2, fabs, sqrt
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
        cdef Py_ssize_t i, j
        position = np.asarray(goal_position, dtype=np.float64)
        quaternion = np.asarray(goal_quaternion, dtype=np.float64)
        base = np.asarray(base_from_world, dtype=np.float64)
        for i in range(3):
            self.goal_p[i] = position[i]
            self.base_t[i] = base[i, 3]
            for j in range(3):
                self.base_r[3 * i + j] = base[i, j]
        for i in range(4):
            self.goal_a[i] = quaternion[i]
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
        cdef double r[9]
        cdef double p[3]
        cdef double a[4]
        cdef double w, x, y, z, s, gw, gx, gy, gz
        cdef Py_ssize_t i, j, k
        for i in range(3):
            p[i] = self.base_t[i]
            for j in range(3):
                p[i] += self.base_r[3 * i + j] * world_tip[j, 3]
                s = 0.0
                for k in range(3):
                    s += self.base_r[3 * i + k] * world_tip[k, j]
                r[3 * i + j] = s
        _shepperd(r, a)
        w, x, y, z = a[0], a[1], a[2], a[3]
        gw, gx, gy, gz = self.goal_a[0], self.goal_a[1], self.goal_a[2], self.goal_a[3]
        if gw * w + gx * x + gy * y + gz * z < 0.0:  # the goal in a's hemisphere
            gw, gx, gy, gz = -gw, -gx, -gy, -gz
        for i in range(3):
            self.twist[i] = self.goal_p[i] - p[i]
        self.twist[3] = 2.0 * (gx * w - gw * x + gz * y - gy * z)
        self.twist[4] = 2.0 * (gy * w - gw * y + gx * z - gz * x)
        self.twist[5] = 2.0 * (gz * w - gw * z + gy * x - gx * y)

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
        return (sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                + rotation_weight * sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]))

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
            position_error = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            s = 0.5 * sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5])
            s = s if s < 1.0 else 1.0
            orientation_error = _rotation_angle(sqrt(1.0 - s * s), s)
        if (position_error <= self.position_tolerance
                and orientation_error <= self.orientation_tolerance):
            return True, position_error, orientation_error, q
        out = np.empty(n)
        cdef double[::1] next_q = out
        with nogil:
            for i in range(3):
                for j in range(n):
                    s = 0.0
                    for k in range(3):
                        s += self.base_r[3 * i + k] * world_jacobian[k, j]
                    scratch.jac[i * n + j] = s
                    s = 0.0
                    for k in range(3):
                        s += self.base_r[3 * i + k] * world_jacobian[3 + k, j]
                    scratch.jac[(3 + i) * n + j] = s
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
