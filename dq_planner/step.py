# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One joint step as a small box-constrained least-squares problem.

    minimise   |J dq - twist|^2 + damping |dq|^2
    subject to lower <= dq <= upper

Without bounds and damping this is the seed's ``dq = J^T (J J^T)^-1 twist``; the damping
keeps it bounded near singularities; the bounds keep every joint inside its limits (and
each step short) without the stall that clipping an unconstrained step causes. Most steps
touch no bound and take the unconstrained solution (LAPACK, ~6 us); the others go to daqp
(a dual active-set QP solver, ~15 us for 6-8 variables). A posture
step, projected onto the null space of J so that it leaves the tip still, is then added
as far as the bounds allow; on a redundant arm it moves joints towards mid-range.
"""

import daqp
import numpy as np
from scipy.linalg.lapack import dposv


# daqp exit flags of 1 and above mean a solution was found.
_DAQP_SOLVED = 1
_NO_CONSTRAINT_ROWS = {}
_IDENTITIES = {}


def bounded_step(jacobian: np.ndarray, twist: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, damping: float,
                 posture: np.ndarray | None = None) -> np.ndarray:
    """Return the joint step dq (dof,) solving the problem in the module docstring.

    Args:
        jacobian: tip Jacobian (6 x dof) mapping joint rates to ``[pdot; omega]``.
        twist: wanted tip motion ``[dp; domega]`` (m, rad).
        lower: lower bounds on dq (rad or m), <= 0, may be -inf.
        upper: upper bounds on dq (rad or m), >= 0, may be inf.
        damping: l^2 > 0 of the damped least squares (J^T J alone is singular when
            dof > 6).
        posture: optional preferred joint step (dof,); its null-space part is added.
    """
    step = _unconstrained_step(jacobian, twist, damping)
    if step is None or ((step < lower) | (step > upper)).any():
        step = _box_step(jacobian, twist, lower, upper, damping)
    if posture is not None:
        step = step + _within_box(null_space_projection(jacobian, posture), step, lower, upper)
    return step


def _unconstrained_step(jacobian: np.ndarray, twist: np.ndarray,
                        damping: float) -> np.ndarray | None:
    """Return ``J^T (J J^T + damping I)^-1 twist``, or None if LAPACK's Cholesky fails.

    When it lies inside the box it is the optimum of the bounded problem too (convex), so
    most steps need no QP; LAPACK's dposv is three times faster than numpy's solve here
    (and ``ndarray.dot`` faster than ``@`` on these small matrices).
    """
    gram = jacobian.dot(jacobian.T)
    gram += damping * _identity(gram.shape[0])
    _, solution, info = dposv(gram, twist)
    return jacobian.T.dot(solution) if info == 0 else None


def _box_step(jacobian: np.ndarray, twist: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              damping: float) -> np.ndarray:
    """Return the damped least-squares step within ``lower <= dq <= upper`` (daqp)."""
    n = jacobian.shape[1]
    hessian = jacobian.T.dot(jacobian)
    hessian += damping * _identity(n)
    gradient = -jacobian.T.dot(twist)
    rows = _NO_CONSTRAINT_ROWS.get(n)
    if rows is None:
        rows = _NO_CONSTRAINT_ROWS[n] = np.zeros((0, n))
    step, _, flag, _ = daqp.solve(hessian, gradient, rows, upper, lower)
    if flag < _DAQP_SOLVED:
        # Not seen in practice (the box is never empty); fall back to the clipped step.
        step = np.clip(np.linalg.lstsq(hessian, -gradient, rcond=None)[0], lower, upper)
    return np.asarray(step)


def _identity(n: int) -> np.ndarray:
    """Return a shared n x n identity matrix (read only)."""
    identity = _IDENTITIES.get(n)
    if identity is None:
        identity = _IDENTITIES[n] = np.eye(n)
        identity.flags.writeable = False
    return identity


def _within_box(motion: np.ndarray, step: np.ndarray, lower: np.ndarray,
                upper: np.ndarray) -> np.ndarray:
    """Return ``alpha * motion`` with the largest alpha in [0, 1] keeping step inside the box."""
    with np.errstate(divide='ignore', invalid='ignore'):
        room = np.where(motion > 0, (upper - step) / motion,
                        np.where(motion < 0, (lower - step) / motion, np.inf))
    return max(0.0, min(1.0, float(np.min(room)))) * motion


def null_space_projection(jacobian: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Return ``(I - J^+ J) step``: the part of a joint step that leaves the tip still.

    Only a posture step in the null space keeps the loop's fixed point on the task; any
    other part would bias where the tip converges.
    """
    return step - jacobian.T @ np.linalg.lstsq(jacobian @ jacobian.T, jacobian @ step,
                                               rcond=None)[0]


def posture_step(q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 gain: float = 0.1) -> np.ndarray:
    """Return a step (dof,) towards the middle of the limits, zero for unbounded joints.

    The pull grows with the fraction of the half-range used, so joints near a limit are
    pulled hardest: ``gain * (middle - q) * |middle - q| / (span / 2)``.
    """
    finite = np.isfinite(lower) & np.isfinite(upper)
    middle = np.where(finite, 0.5 * (lower + upper), q)
    half_span = np.where(finite, 0.5 * (upper - lower), 1.0)
    offset = middle - q
    return gain * offset * np.abs(offset) / half_span
