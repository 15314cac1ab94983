# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The joint-space fallback: the compiled RRTConnect's paths keep the safety distance."""

import time

from conftest import URDF_DIR
from dq_planner import joint_space, rrt_kernel
from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.joint_space import (CHECK_MOTION, COARSE_CHECK as COARSE, densify,
                                    joint_motion, path_is_clear)
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
import numpy as np
import pytest
from scene_geometry import ArmGeometry, box


PANDA_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
OPEN = 0.04  # each finger [m]
# A grasp on the shelf's lower board, 20 cm right of its middle (found by IK once).
IN_THE_SHELF = np.array([-0.966, 0.4817, 0.6229, -2.0827, 2.6292, 2.2734, 0.8383])


def shelf() -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Return a bookshelf 55 cm in front of the robot as (size, centre) boxes [m]."""
    front, depth, half_width, boards = 0.55, 0.3, 0.4, (0.2, 0.5, 0.82)
    x = front + depth / 2
    boxes = [((depth, 2 * half_width, 0.02), (x, 0.0, z - 0.01)) for z in boards]
    boxes += [((depth, 0.02, boards[2]), (x, s * half_width, boards[2] / 2)) for s in (-1, 1)]
    boxes.append(((0.02, 2 * half_width, boards[2]), (front + depth, 0.0, boards[2] / 2)))
    return boxes


@pytest.fixture(scope='module')
def in_the_shelf(chains):
    """(chain, avoidance, the test's own model of the arm, its obstacles) for the shelf."""
    chain = chains['panda']
    objects = tuple(SceneObject(f'box{k}', Pose(centre), (Primitive('box', size),))
                    for k, (size, centre) in enumerate(shelf()))
    fingers = (('panda_finger_joint1', OPEN),)
    geometry = RobotGeometry(chain, srdf_xml=(URDF_DIR / 'panda.srdf').read_text())
    avoidance = Avoidance(geometry.scene(PlanningScene(objects, fingers)), CollisionConfig())
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0',
                      others={'panda_finger_joint1': OPEN, 'panda_finger_joint2': OPEN})
    return chain, avoidance, arm, [box(size, centre) for size, centre in shelf()]


def test_every_fallback_path_into_a_shelf_keeps_the_safety_distance(in_the_shelf):
    chain, avoidance, arm, boards = in_the_shelf
    goals = chain.equivalent_configurations(IN_THE_SHELF, READY)
    assert avoidance.scene.clearance(IN_THE_SHELF) > avoidance.config.safety_distance
    for _ in range(10):
        path, how = joint_motion(chain, READY, goals, avoidance, 2.0)
        assert path is not None, how
        assert 'RRTConnect' in how  # the straight motion collides: the search ran
        assert np.allclose(path[0], READY)
        assert any(np.allclose(path[-1], g) for g in goals)
        assert ((path >= chain.lower) & (path <= chain.upper)).all()
        fine = densify(path, 0.005)
        assert min(arm.clearance(PANDA_JOINTS, q, boards) for q in fine) > 0.003


def test_a_search_whose_coarse_checks_miss_a_contact_searches_again(in_the_shelf, monkeypatch):
    # The search checks its motions every COARSE_CHECK of link motion; where its path then
    # comes closer than the planning distance between two of those checks, joint_motion
    # searches again with every motion checked every CHECK_MOTION. Here the coarse checks
    # are 10 m apart (a motion's end only) and there are no shortcuts (each confirmed at
    # CHECK_MOTION would mend the path): most first paths cut a board (19 of 20 searched
    # again when tried). Bugs tried: no second search (the fallback then answers "the
    # joint path failed its collision check after simplification"); the path not checked
    # (one went 36 mm into a board).
    chain, avoidance, arm, boards = in_the_shelf
    monkeypatch.setattr(joint_space, 'COARSE_CHECK', 10.0)
    monkeypatch.setattr(joint_space, 'SIMPLIFY_SHARE', 0.0)
    goals = chain.equivalent_configurations(IN_THE_SHELF, READY)
    searched_again = 0
    for _ in range(20):
        path, how = joint_motion(chain, READY, goals, avoidance, 2.0)
        assert path is not None, how
        searched_again += 'every motion checked' in how
        fine = densify(path, 0.005)
        assert min(arm.clearance(PANDA_JOINTS, q, boards) for q in fine) > 0.003, how
    assert searched_again, 'no search missed a contact'


def search(chain, avoidance, exact, step=CHECK_MOTION, share=0.0, budget=2.0, stop=None,
           seed=7):
    """Run the compiled search into the shelf: (states or None, (states, exact) checked)."""
    scene, within = avoidance.scene, avoidance.keep
    return rrt_kernel.rrt_connect(
        scene.kernel, exact, within, READY, chain.equivalent_configurations(IN_THE_SHELF, READY),
        chain.lower, chain.upper, scene.motion_rates, step, CHECK_MOTION,
        0.2 * np.linalg.norm(chain.upper - chain.lower), time.perf_counter() + budget, share,
        stop, seed)


def test_the_searchs_motions_are_checked_where_the_paths_check_looks(in_the_shelf):
    # Every motion the search adds is checked at the states path_is_clear checks it at
    # (no link point moving more than CHECK_MOTION between two), so its raw path (no
    # shortcuts) passes that check. Bug tried: motions checked at their ends only (16 of
    # 20 seeds' paths then cut a board).
    chain, avoidance, _, _ = in_the_shelf
    scene = avoidance.scene
    for seed in range(10):
        path, _ = search(chain, avoidance, lambda q: scene.is_clear(q, avoidance.keep),
                         seed=seed)
        assert path is not None and len(path) > 2
        assert path_is_clear(avoidance, path)


def test_states_the_kernels_bounds_cannot_clear_go_to_the_exact_check(in_the_shelf):
    # Only the states whose bounds are below the planning distance are asked of coal (and
    # all of them are). Bug tried: such states taken as clear (the exact check never asked).
    chain, avoidance, _, _ = in_the_shelf
    scene, asked = avoidance.scene, []

    def exact(q):
        asked.append(q)
        return scene.is_clear(q, avoidance.keep)

    path, (states, exact_states) = search(chain, avoidance, exact, share=0.3)
    assert path is not None
    assert 0 < exact_states == len(asked) < states
    assert all(scene.kernel.below(q, avoidance.keep, fine=True) for q in asked)


def test_the_search_ends_at_its_deadline_and_when_told(in_the_shelf):
    chain, avoidance, _, _ = in_the_shelf
    clear = avoidance.scene.is_clear
    assert search(chain, avoidance, lambda q: clear(q, avoidance.keep), budget=0.0)[0] is None
    assert search(chain, avoidance, lambda q: clear(q, avoidance.keep),
                  stop=lambda: True)[0] is None
    with pytest.raises(ZeroDivisionError):  # the exact check's error is the caller's
        search(chain, avoidance, lambda q: 1 / 0)


def test_shortcuts_ask_the_exact_check_within_their_share(in_the_shelf, monkeypatch):
    # A search's shortcuts ask the exact check at most SHORTCUT_EXACT times (here 5): with
    # the same seed, a search and its shortcuts ask it at most 5 times more than the search
    # alone, and the shortcuts shorten the path. Bug tried: no such limit (the shortcuts
    # asked 29 more on one seed; on the xArm7's meshes one search's shortcuts took 204 ms
    # of exact checks, 1158 of them).
    chain, avoidance, _, _ = in_the_shelf
    scene = avoidance.scene
    monkeypatch.setattr(rrt_kernel, 'SHORTCUT_EXACT', 5)
    used = []
    for seed in range(5):
        exact = lambda q: scene.is_clear(q, avoidance.keep)  # noqa: E731
        raw, (states, exact_states) = search(chain, avoidance, exact, COARSE, seed=seed)
        short, (more, total) = search(chain, avoidance, exact, COARSE, share=1.0, seed=seed)
        assert more > states and exact_states <= total <= exact_states + 5
        assert length(short) <= length(raw) + 1e-9
        used.append(total - exact_states)
    assert max(used) == 5, used  # the limit was reached


def length(path: np.ndarray) -> float:
    """Return a joint path's length (L2) [rad]."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
