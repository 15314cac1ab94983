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

With collision-avoidance rows ``A dq <= b`` (velocity dampers) the problem is a general
small QP, solved by DAQP (a dual active-set solver for dense QPs of this size: 31 us per
step through Python on the QPs of the collision benchmark's plans, 1.9x that for quadprog
and 2.9x for proxsuite's dense solver, ``bench/results/collision_qp.md``). ``dq = 0``
satisfies the rows whenever every pair is beyond the distance the dampers keep, so the
problem is always feasible then.
"""

import daqp
# dq_planner.quaternion, imported with the package, says how to build it when it is missing.
from dq_planner.step_kernel import bounded_least_squares
import numpy as np


# DAQP's exit flags that mean a solution was found (optimal, or optimal with soft rows).
_SOLVED = (1, 2)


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
        step = step + _within(null_space_projection(jacobian, posture), step, lower, upper)
    return step


def constrained_step(jacobian: np.ndarray, twist: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, damping: float, rows: np.ndarray, bounds: np.ndarray,
                     posture: np.ndarray | None = None) -> np.ndarray:
    """Return :func:`bounded_step`'s dq subject also to ``rows @ dq <= bounds``.

    ``rows`` (m x dof) and ``bounds`` (m,) are the collision dampers; with m = 0 this is
    :func:`bounded_step`. When the box-bounded step already keeps every row it is the
    optimum (a convex problem's relaxation whose optimum is feasible), and no QP is
    solved; most steps near a body that is not closing in are such. Returns zeros if the
    solver finds no solution (the caller's loop then stalls with its reason rather than
    stepping into a collision).
    """
    if not len(rows):
        return bounded_step(jacobian, twist, lower, upper, damping, posture)
    step = bounded_least_squares(jacobian, twist, lower, upper, damping)
    if np.all(rows @ step <= bounds):  # the box's optimum keeps the dampers: it is the QP's
        if posture is not None:
            step = step + _within(null_space_projection(jacobian, posture), step, lower,
                                  upper, rows, bounds)
        return step
    dof = jacobian.shape[1]
    hessian = jacobian.T @ jacobian + damping * np.eye(dof)
    upper_all = np.concatenate((np.minimum(upper, 1e30), bounds))
    lower_all = np.concatenate((np.maximum(lower, -1e30), np.full(len(bounds), -1e30)))
    step, _, flag, _ = daqp.solve(hessian, -jacobian.T @ twist, np.ascontiguousarray(rows),
                                  upper_all, lower_all, np.zeros(len(upper_all), dtype=np.int32))
    if flag not in _SOLVED:
        return np.zeros(dof)
    step = np.clip(step, lower, upper)
    if posture is not None:
        step = step + _within(null_space_projection(jacobian, posture), step, lower, upper,
                              rows, bounds)
    return step


def _within(motion: np.ndarray, step: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            rows: np.ndarray | None = None, bounds: np.ndarray | None = None) -> np.ndarray:
    """Return ``alpha * motion``, the largest alpha in [0, 1] keeping step + it feasible.

    Feasible: inside the box, and ``rows @ (step + alpha motion) <= bounds`` when given.
    Only the constraints the whole motion would cross are divided by their rate: a rate
    of 1e-300 (a damper row almost orthogonal to the motion) overflowed and warned.
    """
    rates, slacks = [motion, -motion], [upper - step, step - lower]
    if rows is not None:
        rates.append(rows @ motion)
        slacks.append(bounds - rows @ step)
    alpha = 1.0
    for rate, slack in zip(rates, slacks):
        crossed = (rate > 0.0) & (rate > slack)  # slack / rate < 1
        if crossed.any():
            with np.errstate(over='ignore'):  # a negative slack over a tiny rate: -inf, 0
                alpha = min(alpha, float(np.min(slack[crossed] / rate[crossed])))
    return max(0.0, alpha) * motion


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
