# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The trajectory clearance kept at the loop's points, judged by the tests' own coal model."""

from conftest import ROOT, URDF_DIR
from dq_planner.config import CollisionConfig
from dq_planner.params_file import chain_from_params_file, geometry_from_params_file
from dq_planner.planner import Avoidance, plan_to_pose
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
import numpy as np
import pytest
from scene_geometry import ArmGeometry, box


FLOOR = CollisionConfig().trajectory_clearance  # 5 mm less the 0.5 mm tolerance
# Scenes of bench/collision_benchmark.py (Panda, 3 boxes, seed 16, scenes 13 and 23) where
# the loop's own points came to 0.36 mm and -2.7 mm (a step of 0.1 rad per joint past a
# damper linearised at its start): (start, goal configuration, boxes (centre, size)).
CLOSE_STEPS = {
    'scene 13': ([2.780784, 0.730067, -0.464362, -1.884364, -2.838377, 2.750046, -0.02847],
                 [2.594432, 1.136782, -2.307362, -1.499952, 1.853319, 3.114226, 1.219678],
                 [((-0.257146, 0.485637, 0.368207), (0.106223, 0.041561, 0.056814)),
                  ((-0.165306, 0.492597, 0.476794), (0.084907, 0.094626, 0.118744)),
                  ((-0.196183, 0.47892, 0.554444), (0.072756, 0.044272, 0.111379))]),
    'scene 23': ([-2.88306, -0.841167, 1.098097, -1.334038, -0.490762, 2.792835, 1.780893],
                 [2.121153, 1.321237, 1.180201, -2.571722, -1.286668, 2.101461, 0.465898],
                 [((0.175133, -0.408042, 0.61706), (0.088848, 0.056955, 0.118491)),
                  ((0.024634, -0.348191, 0.386047), (0.051952, 0.075871, 0.051525)),
                  ((0.189147, -0.442082, 0.645146), (0.096983, 0.114977, 0.089081))]),
}


@pytest.fixture(scope='module')
def shipped():
    """The shipped Panda as its params file loads it: chain, accelerations, geometry."""
    chain, accelerations = chain_from_params_file(ROOT / 'config/panda.yaml')
    return chain, accelerations, geometry_from_params_file(ROOT / 'config/panda.yaml', chain)


@pytest.fixture(scope='module')
def arm():
    """The tests' own model of the shipped Panda's collision geometry."""
    return ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')


def boxes_scene(boxes):
    return PlanningScene(tuple(SceneObject(f'box{i}', Pose(centre), (Primitive('box', size),))
                               for i, (centre, size) in enumerate(boxes)))


@pytest.mark.parametrize('name', list(CLOSE_STEPS))
def test_the_loop_keeps_the_trajectory_clearance_at_every_point(shipped, arm, name):
    # Bug tried: _clear_step's halving removed (the points come to 0.36 mm and -2.7 mm).
    chain, _, geometry = shipped
    start, goal, boxes = CLOSE_STEPS[name]
    avoidance = Avoidance(geometry.scene(boxes_scene(boxes)), CollisionConfig())
    plan = plan_to_pose(chain, np.array(start), chain.forward_kinematics(np.array(goal)),
                        avoidance=avoidance)
    assert len(plan.path) > 20  # it went some way along the boxes
    obstacles = [box(size, centre) for centre, size in boxes]
    worst = min(arm.clearance(chain.joint_names, q, obstacles) for q in plan.path)
    assert worst >= FLOOR - 1e-6, f'{worst * 1e3:.3f} mm at a point of the loop'
