# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A collision-free joint-space motion between two configurations.

Straight interpolation when it is clear; otherwise OMPL's RRTConnect (PyPI ``ompl``) in the
joint space within the limits, with states checked by the same coal model as everything
else (a state is valid when every pair is beyond the planning distance, ``Avoidance.keep``)
and motions checked at OMPL's resolution, then OMPL's path simplification. The simplified
path is checked so that no link point moves more than ``CHECK_MOTION`` between checks;
when OMPL's coarser checks missed a near contact, the search runs again with every motion
it tries checked that way (several times slower, so only then). The path handed back is
interpolated so that no joint moves more than ``MAX_JOINT_STEP`` between points.
"""

from __future__ import annotations

from collections.abc import Callable
import functools
import time

from dq_planner.planner import Avoidance
from dq_planner.robot import RobotChain
import numpy as np


# Largest joint change between consecutive points of a joint-space path [rad or m].
MAX_JOINT_STEP = 0.05
# Farthest any link point moves between two collision checks of a straight segment [m].
CHECK_MOTION = 0.01
# Share of the remaining budget OMPL's simplification may take [-].
SIMPLIFY_SHARE = 0.3
# Goal configurations tried with a straight motion before the sampling planner.
STRAIGHT_TRIES = 2


def densify(states: np.ndarray, max_step: float = MAX_JOINT_STEP) -> np.ndarray:
    """Return the polyline through ``states`` (k, dof) with joint steps of at most max_step."""
    out = [states[0]]
    for a, b in zip(states[:-1], states[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.array(out)


def segment_is_clear(avoidance: Avoidance, a: np.ndarray, b: np.ndarray) -> bool:
    """Return whether the straight segment a -> b keeps every pair beyond Avoidance.keep.

    Checked at points so close that no link point moves more than CHECK_MOTION between them
    (by conservative advancement: :meth:`CollisionScene.first_closer`).
    """
    return path_is_clear(avoidance, np.array([a, b]))


def path_is_clear(avoidance: Avoidance, path: np.ndarray, within: float | None = None) -> bool:
    """Return whether every straight segment of ``path`` keeps every pair ``within`` apart.

    ``within`` [m] defaults to the planning distance, ``Avoidance.keep``; each segment is
    checked as :func:`segment_is_clear` checks one, all of them in one pass.
    """
    safety = avoidance.keep if within is None else within
    if len(path) < 2:
        return avoidance.scene.first_closer(path, np.zeros(path.shape[1]), safety) is None
    steps = np.diff(path, axis=0)
    counts = np.maximum(1, np.ceil(np.abs(steps) @ avoidance.scene.motion_rates
                                   / CHECK_MOTION)).astype(int)
    index = np.repeat(np.arange(len(counts)), counts)
    fraction = np.concatenate([np.arange(n) for n in counts]) / counts[index]
    samples = np.vstack((path[index] + fraction[:, None] * steps[index], path[-1:]))
    joint_steps = (np.abs(steps) / counts[:, None]).max(axis=0)
    return avoidance.scene.first_closer(samples, joint_steps, safety) is None


def shortcut(avoidance: Avoidance, path: np.ndarray,
             should_stop: Callable[[], bool] | None = None) -> np.ndarray:
    """Return the indices of ``path``'s points (k, dof) that straight segments join clear.

    Greedy from the start: each point kept is joined to the farthest later point whose
    straight joint segment keeps every pair beyond the planning distance, found by bisection
    over the points (the segment to the next point is the path's own, assumed clear), each
    candidate checked as :func:`segment_is_clear` checks one. ``should_stop`` returning
    True keeps the rest of the path as it is. Every joined segment is one of the checked
    ones; the path's own points in between are dropped.
    """
    kept = [0]
    last = len(path) - 1
    while kept[-1] < last:
        if should_stop is not None and should_stop():
            return np.concatenate((kept, np.arange(kept[-1] + 1, last + 1)))
        if segment_is_clear(avoidance, path[kept[-1]], path[last]):
            kept.append(last)
            break
        low, high = kept[-1] + 1, last - 1
        while low < high:
            middle = (low + high + 1) // 2
            if segment_is_clear(avoidance, path[kept[-1]], path[middle]):
                low = middle
            else:
                high = middle - 1
        kept.append(low)
    return np.array(kept)


def joint_motion(chain: RobotChain, q_start: np.ndarray, goals: np.ndarray,
                 avoidance: Avoidance | None, budget: float,
                 should_stop: Callable[[], bool] | None = None
                 ) -> tuple[np.ndarray | None, str]:
    """Return (path (k, dof) from q_start to one of ``goals`` or None, how or why not).

    ``goals`` (n, dof), nearest first: configurations of the same tip pose (the turns of
    :meth:`RobotChain.equivalent_configurations`). The first STRAIGHT_TRIES are tried
    straight; then RRTConnect grows towards all of them. ``budget`` [s] bounds the
    sampling planner; ``should_stop`` returning True stops it.
    """
    goals = np.atleast_2d(goals)
    for goal in goals[:STRAIGHT_TRIES]:
        if avoidance is None or segment_is_clear(avoidance, q_start, goal):
            return densify(np.array([q_start, goal])), 'straight in joint space'
    started = time.perf_counter()
    states = rrt_connect(chain, q_start, goals, avoidance, budget, should_stop)
    strict = states is not None and not path_is_clear(avoidance, states)
    if strict:
        remaining = budget - (time.perf_counter() - started)
        states = (rrt_connect(chain, q_start, goals, avoidance, remaining, should_stop,
                              strict=True) if remaining > 0 else None)
        if states is not None and not path_is_clear(avoidance, states):
            return None, 'the joint path failed its collision check after simplification'
    if states is None:
        return None, (f'RRTConnect found no collision-free joint path within '
                      f'{budget:.3g} s' + ('; its first path came closer than the safety '
                                           'distance between its checks' if strict else ''))
    how = ' with every motion checked, its first path too close' if strict else ''
    return densify(states), (f'RRTConnect in joint space{how}, simplified to {len(states)} '
                             f'states in {time.perf_counter() - started:.3g} s')


def rrt_connect(chain: RobotChain, q_start: np.ndarray, goals: np.ndarray,
                avoidance: Avoidance, budget: float,
                should_stop: Callable[[], bool] | None, strict: bool = False
                ) -> np.ndarray | None:
    """Return RRTConnect's simplified states from q_start to any of ``goals``, or None.

    Motions are checked at OMPL's resolution, a few centimetres of link motion; ``strict``
    checks each as :func:`segment_is_clear` does instead, search and simplification alike.
    """
    from ompl import base as ob, geometric as og, util as ou
    ou.setLogLevel(ou.LOG_NONE)  # its Info/Debug lines would mix into the node's log
    dof = chain.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i in range(dof):
        low, high = chain.lower[i], chain.upper[i]
        if not np.isfinite(low):  # a continuous joint: one turn either way of the start
            low, high = q_start[i] - np.pi, q_start[i] + np.pi
        bounds.setLow(i, float(low))
        bounds.setHigh(i, float(high))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    scene, within = avoidance.scene, avoidance.keep
    setup.setStateValidityChecker(lambda s: scene.is_clear([s[i] for i in range(dof)],
                                                           within))
    information = setup.getSpaceInformation()
    start = space.allocState()
    for i in range(dof):
        start[i] = float(q_start[i])
    setup.setStartState(start)
    targets = ob.GoalStates(information)
    for q_goal in np.atleast_2d(goals):
        goal = space.allocState()
        for i in range(dof):
            goal[i] = float(q_goal[i])
        targets.addState(goal)
    setup.setGoal(targets)
    if strict:
        validator = _segment_validator_type(ob)(information, avoidance, dof)
        information.setMotionValidator(validator)
    else:  # a joint step whose link motion, by the motion rates, is a few centimetres
        rates = float(np.linalg.norm(scene.motion_rates))
        information.setStateValidityCheckingResolution(
            min(0.01, 4.0 * CHECK_MOTION / (rates * space.getMaximumExtent())))
    setup.setPlanner(og.RRTConnect(information))
    deadline = time.perf_counter() + budget

    def until(end: float) -> ob.PlannerTerminationCondition:
        return ob.PlannerTerminationCondition(
            lambda: time.perf_counter() > end or (should_stop is not None and should_stop()))

    if not setup.solve(until(deadline)) or not setup.haveExactSolutionPath():
        return None
    # A duration of 0 would mean no limit to OMPL: a condition bounds it (and cancels it).
    now = time.perf_counter()
    setup.simplifySolution(until(now + max(0.0, SIMPLIFY_SHARE * (deadline - now))))
    solution = setup.getSolutionPath()
    return np.array([[solution.getState(k)[i] for i in range(dof)]
                     for k in range(solution.getStateCount())])


@functools.cache
def _segment_validator_type(ob):
    """Return the OMPL motion validator class that checks a motion by segment_is_clear."""

    class SegmentValidator(ob.MotionValidator):
        """Accepts a motion when :func:`segment_is_clear` does.

        OMPL's own validator checks states at a fraction of the space's extent, which
        misses contacts the final check finds.
        """

        def __init__(self, information, avoidance: Avoidance, dof: int) -> None:
            super().__init__(information)
            self._avoidance, self._dof = avoidance, dof

        def checkMotion(self, a, b) -> bool:  # noqa: N802 (OMPL's name)
            dof = self._dof
            return segment_is_clear(self._avoidance, np.array([a[i] for i in range(dof)]),
                                    np.array([b[i] for i in range(dof)]))

    return SegmentValidator
