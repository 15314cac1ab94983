# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""IK + RRTConnect's planner: OMPL's RRTConnect (PyPI ``ompl``) on dq_planner's collision model.

The benchmarks' baseline, what MoveIt users run: OMPL's RRTConnect in the joint space
within the limits, states checked by the scene's ``is_clear`` at the planning distance
(``Avoidance.keep``) from OMPL's C++ through a Python callback each, motions at OMPL's
resolution, then OMPL's path simplification. dq_planner's own search is compiled
(:func:`dq_planner.joint_space.rrt_connect`).
"""

from __future__ import annotations

import time

from dq_planner.joint_space import CHECK_MOTION, search_bounds, SIMPLIFY_SHARE
from dq_planner.planner import Avoidance
from dq_planner.robot import RobotChain
import numpy as np


def ompl_rrt_connect(chain: RobotChain, q_start: np.ndarray, goals: np.ndarray,
                     avoidance: Avoidance, budget: float) -> np.ndarray | None:
    """Return OMPL RRTConnect's simplified states from q_start to any of ``goals``, or None.

    Motions are checked at OMPL's resolution, a few centimetres of link motion; the
    simplification gets SIMPLIFY_SHARE of what is left of ``budget`` [s].
    """
    from ompl import base as ob, geometric as og, util as ou
    ou.setLogLevel(ou.LOG_NONE)
    dof = chain.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i, (low, high) in enumerate(zip(*search_bounds(chain, q_start))):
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
    # A joint step whose link motion, by the motion rates, is a few centimetres.
    rates = float(np.linalg.norm(scene.motion_rates))
    information.setStateValidityCheckingResolution(
        min(0.01, 4.0 * CHECK_MOTION / (rates * space.getMaximumExtent())))
    setup.setPlanner(og.RRTConnect(information))
    deadline = time.perf_counter() + budget

    def until(end: float) -> ob.PlannerTerminationCondition:
        return ob.PlannerTerminationCondition(lambda: time.perf_counter() > end)

    if not setup.solve(until(deadline)) or not setup.haveExactSolutionPath():
        return None
    # A duration of 0 would mean no limit to OMPL: a condition bounds it.
    now = time.perf_counter()
    setup.simplifySolution(until(now + max(0.0, SIMPLIFY_SHARE * (deadline - now))))
    solution = setup.getSolutionPath()
    return np.array([[solution.getState(k)[i] for i in range(dof)]
                     for k in range(solution.getStateCount())])
