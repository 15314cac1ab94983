# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One joint step as a small box-constrained least-squares problem.

    minimise   |J dq - twist|^2 + damping |dq|^2
    subject to lower <= dq <= upper

Without bounds and damping this is the seed's ``dq = J^T (J J^T)^-1 twist``; the damping
keeps it bounded near singularities; the bounds keep every joint inside its limits (and
each step short) without the stall that clipping an unconstrained step causes. The
problem is solved by a compiled active-set method (:mod:`dq_planner.step_kernel`) whose
first iterate is that unbounded damped step. A posture step, projected onto the null space
of J so that it leaves the tip still, is then added as far as the bounds allow; on a
redundant arm it moves joints towards mid-range.
"""

# dq_planner.quaternion, imported with the package, says how to build it when it is missing.
from dq_planner.step_kernel import bounded_least_squares
import numpy as np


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
    step = bounded_least_squares(jacobian, twist, lower, upper, damping)
    if posture is not None:
        step = step + _within_box(null_space_projection(jacobian, posture), step, lower, upper)
    return step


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
    low, high = np.where(finite, lower, 0.0), np.where(finite, upper, 0.0)  # no inf - inf
    middle = np.where(finite, 0.5 * (low + high), q)
    half_span = np.where(finite, 0.5 * (high - low), 1.0)
    offset = middle - q
    return gain * offset * np.abs(offset) / half_span
