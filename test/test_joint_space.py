# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The joint-space fallback: RRTConnect's paths keep the safety distance everywhere."""

from conftest import URDF_DIR
from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.joint_space import densify, joint_motion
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
    # OMPL checks motions at a few centimetres of link motion; now and then (about one
    # fallback in 20 here) its simplified path cuts a board's edge closer than the safety
    # distance between two of its checks. joint_motion then searches again with every
    # motion checked at 1 cm. Bug tried: no second search (the fallback answered "failed
    # its collision check after simplification" in about 1 of 20 to 1 of 40 tries).
    chain, avoidance, arm, boards = in_the_shelf
    goals = chain.equivalent_configurations(IN_THE_SHELF, READY)
    assert avoidance.scene.clearance(IN_THE_SHELF) > avoidance.config.safety_distance
    searched_again = 0
    for _ in range(300):
        path, how = joint_motion(chain, READY, goals, avoidance, 2.0)
        assert path is not None, how
        assert np.allclose(path[0], READY)
        assert any(np.allclose(path[-1], g) for g in goals)
        if 'every motion checked' in how:
            searched_again += 1
            fine = densify(path, 0.005)
            assert min(arm.clearance(PANDA_JOINTS, q, boards) for q in fine) > 0.003
        if searched_again == 2:
            break
    assert searched_again == 2, 'no fallback needed the second search'
