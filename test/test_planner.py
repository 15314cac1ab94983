# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The planning loop: paths within limits, along the screw, checked by forward kinematics."""

import warnings

from conftest import ARMS, random_targets
from dq_planner import (DualQuaternion, JointLimitError, load_chain, plan_to_pose, PlannerConfig,
                        PlanStatus)
from dq_planner.differential import pose_error
from dq_planner.planner import MAX_JOINT_STEP
import numpy as np
import pinocchio as pin
import pytest
from test_robot import yourdfpy_pose


def local_goal(chain, q, rng, spread=0.4):
    """A reachable goal: the tip pose of a configuration up to ``spread`` rad from q."""
    return chain.tip_pose(chain.clip(q + rng.uniform(-spread, spread, chain.dof)))


# Start poses away from singularities: the Panda's mid-limits, a usual UR home pose (the
# UR's mid-limits, all zeros, is the stretched, wrist-singular pose).
HOMES = {'panda': None, 'ur5e': np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])}


@pytest.mark.parametrize('arm', ['panda', 'ur5e'])
def test_plans_reach_the_goal_along_the_screw(chains, arm):
    chain = chains[arm]
    path_file, base, tip = ARMS[arm]
    home = chain.center if HOMES[arm] is None else HOMES[arm]
    rng = np.random.default_rng(41)
    converged = 0
    for _ in range(10):
        q0 = chain.clip(home + rng.uniform(-0.4, 0.4, chain.dof))
        goal = local_goal(chain, q0, rng)
        result = plan_to_pose(chain, q0, goal)
        path = result.path
        assert np.all(path >= chain.lower) and np.all(path <= chain.upper)
        assert np.all(np.abs(np.diff(path, axis=0)) <= MAX_JOINT_STEP + 1e-12)
        assert len(result.poses) == len(path)
        assert np.allclose(path[0], q0)
        if not result.success:
            continue
        converged += 1
        end = yourdfpy_pose(path_file, chain.joint_names, path[-1], base, tip)
        error = pose_error(DualQuaternion.from_matrix(end), goal)
        assert error[0] <= 1e-4 + 1e-9 and error[1] <= 1e-3 + 1e-9
        # Every pose stays near the ideal screw from the start to the goal (pinocchio's).
        m0, mf = result.poses[0].to_se3(), goal.to_se3()
        screw = pin.log6(m0.inverse() * mf)
        ideal = np.array([(m0 * pin.exp6(tau * screw)).translation
                          for tau in np.linspace(0, 1, 2000)])
        deviation = max(np.min(np.linalg.norm(ideal - p.position(), axis=1))
                        for p in result.poses)
        assert deviation < 1e-3
    assert converged >= 9


def test_unreachable_goal_stops_with_a_reason_inside_the_limits(panda):
    goal = np.eye(4)
    goal[:3, 3] = [1.5, 0.0, 0.4]
    result = plan_to_pose(panda, panda.center, goal)
    assert not result.success
    assert result.status in (PlanStatus.JOINT_LIMIT_STALL, PlanStatus.SINGULAR,
                             PlanStatus.STALLED)
    assert result.position_error > 0.5
    assert np.all(result.path >= panda.lower) and np.all(result.path <= panda.upper)
    assert 'mm' in result.message


def test_goal_at_the_start_converges_at_once(panda):
    result = plan_to_pose(panda, panda.center, panda.forward_kinematics(panda.center))
    assert result.success and result.iterations == 0 and len(result.path) == 1


def test_cancel_and_iteration_cap(panda):
    _, targets = random_targets(panda, 1, seed=42)
    calls = []
    result = plan_to_pose(panda, panda.center, targets[0],
                          should_stop=lambda: calls.append(1) or len(calls) > 3)
    assert result.status is PlanStatus.CANCELLED and not result.success
    capped = plan_to_pose(panda, panda.center, targets[0], PlannerConfig(max_iterations=5))
    assert capped.status is PlanStatus.ITERATION_CAP and len(capped.path) == 6


def test_start_outside_the_limits_is_refused(panda):
    with pytest.raises(JointLimitError):
        plan_to_pose(panda, np.zeros(7), np.eye(4))


def test_continuous_joints_plan_without_numeric_warnings():
    from test_robot import MIXED
    chain = load_chain(MIXED, 'base', 'tip')
    q = np.array([0.3, 0.05, 0.2])
    goal = chain.forward_kinematics(q + [2.0, 0.02, 0.1])
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # inf - inf in the posture step warned here
        plan = plan_to_pose(chain, q, goal, PlannerConfig(orientation_tolerance=1e-2))
    assert np.all(np.isfinite(plan.path))
