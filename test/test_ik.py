# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One-shot IK: solutions verified by an independent forward kinematics (yourdfpy)."""

import time

from conftest import ARMS, random_targets, URDF_DIR
from dq_planner import ConfigError, InvalidInputError, JointLimitError, solve_ik
from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
import numpy as np
import pytest
from test_robot import yourdfpy_pose


# Generous budget: these tests check answers, not speed (speed is in bench/).
TIMEOUT = 0.05


@pytest.mark.parametrize('arm', list(ARMS))
def test_random_reachable_targets_are_solved_and_verified(chains, arm):
    chain = chains[arm]
    path, base, tip = ARMS[arm]
    _, targets = random_targets(chain, 30, seed=31)
    solved = 0
    for target in targets:
        result = solve_ik(chain, target, timeout=TIMEOUT)
        assert np.all(result.q >= chain.lower) and np.all(result.q <= chain.upper)
        if result.success:
            solved += 1
            reached = yourdfpy_pose(path, chain.joint_names, result.q, base, tip)
            assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-5 + 1e-12
            cos = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2
            assert np.arccos(np.clip(cos, -1, 1)) <= 1e-5 + 1e-7
            assert result.position_error <= 1e-5 and result.orientation_error <= 1e-5
            assert 'solved' in result.message
    assert solved >= 29


def test_distance_mode_finds_a_solution_no_farther_from_the_seed(panda):
    qs, targets = random_targets(panda, 10, seed=32)
    rng = np.random.default_rng(33)
    for q_true, target in zip(qs, targets):
        seed = panda.clip(q_true + rng.uniform(-0.6, 0.6, panda.dof))
        fast = solve_ik(panda, target, seed=seed, timeout=TIMEOUT)
        near = solve_ik(panda, target, seed=seed, timeout=TIMEOUT, mode='distance')
        assert fast.success and near.success
        assert np.linalg.norm(near.q - seed) <= np.linalg.norm(fast.q - seed) + 1e-9
        assert near.attempts > fast.attempts


def test_distance_mode_lists_the_distinct_solutions_nearest_first(chains):
    chain = chains['ur5e']
    urdf, base, tip = ARMS['ur5e']
    _, targets = random_targets(chain, 5, seed=23)
    for target in targets:
        result = solve_ik(chain, target, chain.center, timeout=0.05, mode='distance')
        assert result.success and len(result.solutions) >= 2  # a 6R arm has several branches
        assert np.array_equal(result.solutions[0], result.q)
        distances = np.linalg.norm(result.solutions - chain.center, axis=1)
        assert np.all(np.diff(distances) >= 0.0)
        for q in result.solutions:  # each one a solution, by yourdfpy's FK, within the limits
            pose = yourdfpy_pose(urdf, chain.joint_names, q, base, tip)
            assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) < 1e-4
            assert np.all(q >= chain.lower) and np.all(q <= chain.upper)


def test_distance_mode_ends_once_it_has_enough_distinct_solutions(panda):
    # The joint-space fallback asks for its FALLBACK_BRANCHES solutions, not for the whole
    # budget's. Bug tried: max_solutions ignored (every solve ran its 1 s: 3 solutions
    # asked, 1096 found).
    qs, targets = random_targets(panda, 5, seed=34)
    for target in targets:
        result = solve_ik(panda, target, panda.center, timeout=1.0, mode='distance',
                          max_solutions=3)
        assert result.success and len(result.solutions) == 3
        assert result.attempts < 100, result.attempts
        for q in result.solutions:
            pose = yourdfpy_pose(*ARMS['panda'][:1], panda.joint_names, q, *ARMS['panda'][1:])
            assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) < 1e-4


def test_an_arm_with_fewer_branches_than_asked_ends_once_no_new_one_comes(chains):
    # A 6-joint arm has at most 8 IK branches, fewer clear of itself (the UR5e here, self-
    # collision on: 2 or 3 for some targets); the fallback asks for 8, so the search also
    # ends SATURATION_ATTEMPTS attempts after the last new one, with the branches a whole
    # second finds. Bug tried: no such end (every such solve ran its 1 s: thousands of
    # attempts).
    chain = chains['ur5e']
    avoidance = Avoidance(RobotGeometry(chain, srdf_xml=(URDF_DIR / 'ur5e.srdf').read_text())
                          .scene(PlanningScene()), CollisionConfig())
    _, targets = random_targets(chain, 10, seed=35)
    fewer = 0
    for target in targets:
        full = solve_ik(chain, target, chain.center, timeout=1.0, mode='distance',
                        avoidance=avoidance)  # the whole second
        if not full.success or len(full.solutions) == 8:
            continue
        fewer += 1
        quick = solve_ik(chain, target, chain.center, timeout=1.0, mode='distance',
                         avoidance=avoidance, max_solutions=8)
        assert quick.success and quick.attempts < 500, quick.attempts
        assert quick.solutions.shape == full.solutions.shape
        assert np.allclose(quick.solutions, full.solutions, atol=1e-3)
    assert fewer >= 2


def test_a_branch_met_again_is_not_checked_again(chains):
    # A 6-joint arm's search meets its few branches again and again before it saturates:
    # each distinct solution, clear or in collision, is asked about once: the scene's
    # queries are distinct, one per solution kept or refused. Bug tried: only the clear
    # solutions remembered (the refused ones asked again).
    chain = chains['ur5e']
    geometry = RobotGeometry(chain, srdf_xml=(URDF_DIR / 'ur5e.srdf').read_text())
    qs, targets = random_targets(chain, 6, seed=36)
    refused_somewhere = 0
    for q_target, target in zip(qs, targets):
        # A ball at the elbow of the configuration the target came from: its branch, and
        # others, are in collision; the flipped elbows are not.
        elbow = geometry.scene(PlanningScene()).kernel.joint_placements(q_target)[3][:, 3]
        scene = geometry.scene(PlanningScene((SceneObject(
            'ball', Pose(tuple(elbow)), (Primitive('sphere', (0.06,)),)),)))
        avoidance = Avoidance(scene, CollisionConfig())
        asked = []
        is_clear = scene.is_clear

        def counted(q, *args):
            asked.append(np.array(q))
            return is_clear(q, *args)

        scene.is_clear = counted
        result = solve_ik(chain, target, chain.center, timeout=1.0, mode='distance',
                          avoidance=avoidance, max_solutions=8)
        del scene.is_clear
        turned = [chain.turned_towards(q, chain.center) for q in asked]
        for i, q in enumerate(turned):  # no query repeats an earlier one's solution
            assert all(np.abs(q - other).max() > 1e-3 for other in turned[:i])
        refused = [q for q in turned if not is_clear(q, avoidance.keep)]
        refused_somewhere += bool(refused)
        kept = result.solutions if result.success else []
        assert len(asked) == len(kept) + len(refused)
        for q in kept:  # every solution kept was asked about and is clear
            assert is_clear(q, avoidance.keep)
    assert refused_somewhere >= 2  # the case the bug breaks is met


def test_unreachable_target_fails_with_the_best_errors(panda):
    target = np.eye(4)
    target[:3, 3] = [2.0, 0.0, 0.5]  # 2 m away: beyond the Panda's reach of about 0.85 m
    result = solve_ik(panda, target, timeout=0.02)
    assert not result.success
    assert result.position_error > 0.9
    assert 'no solution' in result.message and 'best found' in result.message
    assert np.all(result.q >= panda.lower) and np.all(result.q <= panda.upper)


def test_a_stop_request_ends_the_search_before_the_timeout(panda):
    # The pipeline's IK (its probe and the fallback's) is cancelled with the plan: a newer
    # goal must not wait out a 50 ms search. Bug tried: should_stop never polled (the
    # search ran its whole second).
    target = np.eye(4)
    target[:3, 3] = [2.0, 0.0, 0.5]  # out of reach: the search would run to its timeout
    answers = []
    started = time.perf_counter()

    def should_stop() -> bool:
        answers.append(time.perf_counter() - started > 0.02)
        return answers[-1]

    result = solve_ik(panda, target, timeout=1.0, should_stop=should_stop)
    assert not result.success and 'no solution' in result.message
    assert len(answers) > 1 and answers[-1] and not any(answers[:-1])  # ended at the first yes


def test_same_random_seed_gives_the_same_answer(panda):
    """Restarts come from ik.random_seed: the same seed repeats them, another seed does not."""
    _, targets = random_targets(panda, 20, seed=34)
    # Short attempts from a start far from the targets, so that most solves restart; in
    # 'speed' mode with a generous budget the clock never decides the answer.
    far = panda.lower + 0.05 * (panda.upper - panda.lower)
    options = {'seed': far, 'timeout': 2.0, 'max_iterations': 8}
    restarted = differs = 0
    for target in targets:
        first = solve_ik(panda, target, random_seed=5, **options)
        again = solve_ik(panda, target, random_seed=5, **options)
        assert first.success and again.success
        assert again.attempts == first.attempts and np.array_equal(again.q, first.q)
        if first.attempts > 1:
            restarted += 1
            other = solve_ik(panda, target, random_seed=6, **options)
            differs += other.attempts != first.attempts or not np.array_equal(other.q, first.q)
    assert restarted >= 5 and differs >= restarted // 2, (restarted, differs)


@pytest.mark.parametrize('target, field', [
    (np.full((4, 4), np.nan), 'target'),
    (np.eye(3), 'target'),
    (np.diag([2.0, 1.0, 1.0, 1.0]), 'target'),
])
def test_bad_targets_raise(panda, target, field):
    with pytest.raises(InvalidInputError, match=field):
        solve_ik(panda, target)


def test_bad_seed_and_settings_raise(panda):
    target = panda.forward_kinematics(panda.center)
    with pytest.raises(InvalidInputError, match='seed'):
        solve_ik(panda, target, seed=np.zeros(3))
    with pytest.raises(JointLimitError, match='panda_joint4'):
        solve_ik(panda, target, seed=np.zeros(7))
    with pytest.raises(ConfigError, match='timeout'):
        solve_ik(panda, target, timeout=0.0)
    with pytest.raises(ConfigError, match='mode'):
        solve_ik(panda, target, mode='fastest')


def test_answer_takes_the_whole_turn_nearest_the_seed(chains):
    ur5e = chains['ur5e']  # every joint spans +-2 pi: q and q +- 2 pi give the same pose
    rng = np.random.default_rng(36)
    for _ in range(20):
        q_true, seed = ur5e.random_configuration(rng, 2)
        result = solve_ik(ur5e, ur5e.forward_kinematics(q_true), seed=seed, timeout=TIMEOUT)
        assert result.success
        assert np.all(result.q >= ur5e.lower) and np.all(result.q <= ur5e.upper)
        # the same pose a whole turn of one joint away is never nearer the seed
        for turn in (-2 * np.pi, 2 * np.pi):
            other = result.q + turn
            inside = (other >= ur5e.lower) & (other <= ur5e.upper)
            assert np.all(np.abs(other - seed)[inside] >= np.abs(result.q - seed)[inside])
