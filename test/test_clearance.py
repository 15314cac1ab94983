# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The trajectory clearance: kept at the loop's points and along the controller's cubic.

Judged by the tests' own coal model (:mod:`scene_geometry`) at the points and along the
controller's cubic written in :mod:`controller_replay` (scipy's Hermite spline).
"""

import coal
from conftest import ROOT, URDF_DIR
from controller_replay import replay_arrays
from dq_planner.clear_timing import time_clear_of
from dq_planner.config import CollisionConfig, TimingConfig
from dq_planner.joint_space import densify
from dq_planner.params_file import chain_from_params_file, geometry_from_params_file
from dq_planner.planner import Avoidance, plan_to_pose
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
from dq_planner.timing import time_parametrize
from dq_planner.trajectory_contract import check_trajectory, Limits, UnsafeTrajectoryError
import numpy as np
import pytest
from scene_geometry import ArmGeometry, box


HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
FLOOR = CollisionConfig().trajectory_clearance  # the safety distance, 5 mm
# Scenes of bench/collision_benchmark.py (Panda, 3 boxes, seed 16, scenes 10 and 13) where
# the loop's own points came to 0.29 mm and 1.42 mm (a step of 0.1 rad per joint past a
# damper linearised at its start): (start, goal configuration, boxes (centre, size)).
CLOSE_STEPS = {
    'scene 10': ([-2.540413, -1.186321, 0.693404, -1.525462, -0.232523, 3.09738, -1.023037],
                 [2.855555, -1.519693, 1.82261, -1.249981, -1.726859, 3.316561, -0.190688],
                 [((0.444961, -0.406975, 0.682309), (0.062689, 0.05055, 0.082555)),
                  ((0.439051, -0.511425, 0.437517), (0.116974, 0.116308, 0.100851)),
                  ((0.469855, -0.34753, 0.663354), (0.098443, 0.110749, 0.049981))]),
    'scene 13': ([2.333896, -0.497987, 1.153462, -0.27118, 1.146876, 3.300665, -2.664624],
                 [1.214346, -1.203255, 2.474243, -0.383137, 2.21731, 3.203046, 0.760922],
                 [((-0.108448, -0.452706, 0.89942), (0.109628, 0.041826, 0.106496)),
                  ((-0.148017, -0.449731, 0.842964), (0.083571, 0.061175, 0.093612)),
                  ((-0.269661, -0.527677, 0.773143), (0.101724, 0.073208, 0.10866))]),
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
    # Bug tried: _clear_step's halving removed (the points come to 0.29 mm and 1.42 mm).
    chain, _, geometry = shipped
    start, goal, boxes = CLOSE_STEPS[name]
    avoidance = Avoidance(geometry.scene(boxes_scene(boxes)), CollisionConfig())
    plan = plan_to_pose(chain, np.array(start), chain.forward_kinematics(np.array(goal)),
                        avoidance=avoidance)
    assert len(plan.path) > 20  # it went some way along the boxes
    obstacles = [box(size, centre) for centre, size in boxes]
    worst = min(arm.clearance(chain.joint_names, q, obstacles) for q in plan.path)
    assert worst >= FLOOR - 1e-6, f'{worst * 1e3:.3f} mm at a point of the loop'


# The fingers' opening [m] each of the corner case: a finger's tip cuts the corner.
CORNER_FINGERS = 0.035


@pytest.fixture(scope='module')
def open_arm():
    """The tests' own model of the shipped Panda, its fingers open as in the corner case."""
    return ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0',
                       {'panda_finger_joint1': CORNER_FINGERS})


def corner_case(shipped):
    """A joint path turning at a corner, and a ball that only its timed cubic comes near.

    The ball (1 cm) was placed where the controller's cubic through toppra's velocities
    cuts the corner: with the fingers open by CORNER_FINGERS, 3.8 mm from the left finger
    along the cubic, 6.9 mm along the straight segments (by the tests' model).
    """
    chain, accelerations, _ = shipped
    turn = HOME + np.array([0.6, 0, 0, 0, 0, 0, 0])
    path = densify(np.array([HOME, turn, turn + np.array([0, 0.5, 0, 0.5, 0, 0, 0])]))
    centre, radius = (0.37128, 0.3354, 0.4914), 0.01
    scene = PlanningScene((SceneObject('ball', Pose(centre), (Primitive('sphere', (radius,)),)),),
                          (('panda_finger_joint1', CORNER_FINGERS),))
    pose = np.eye(4)
    pose[:3, 3] = centre
    return chain, accelerations, path, scene, [(coal.Sphere(radius), pose)]


def replayed(arm, chain, trajectory, obstacles):
    run = replay_arrays(trajectory.times, trajectory.positions, trajectory.velocities,
                        samples_per_segment=20)
    return min(arm.clearance(chain.joint_names, q, obstacles) for q in run.q)


def test_a_cubic_cutting_a_corner_is_timed_to_rest_there_and_keeps_the_clearance(
        shipped, open_arm):
    # Bug tried: time_clear_of returning the first timing (3.8 mm along the replay); the
    # fingers placed shut whatever the scene says (the ball is then 23 mm away).
    arm = open_arm
    chain, accelerations, path, scene, obstacles = corner_case(shipped)
    timing, limits = TimingConfig(), (chain.lower, chain.upper)
    straight = min(arm.clearance(chain.joint_names, q, obstacles) for q in densify(path, 0.002))
    plain = time_parametrize(path, chain.velocity_limits, accelerations, timing, limits)
    assert straight > FLOOR + 0.0015 and replayed(arm, chain, plain, obstacles) < FLOOR - 0.0003
    queries = shipped[2].scene(scene)
    timed = time_clear_of(path, chain.velocity_limits, accelerations, timing, limits, queries,
                          FLOOR)
    assert replayed(arm, chain, timed, obstacles) >= FLOOR - 1e-5
    # The path is kept: its points, in order, and points on its straight segments between.
    kept = [next(i for i, q in enumerate(timed.positions) if np.array_equal(q, p))
            for p in plain.positions]
    assert kept == sorted(kept) and kept[0] == 0 and kept[-1] == len(timed.positions) - 1
    for a, b in zip(kept[:-1], kept[1:]):
        chord = timed.positions[b] - timed.positions[a]
        for q in timed.positions[a + 1:b]:
            s = (q - timed.positions[a]) @ chord / (chord @ chord)
            np.testing.assert_allclose(q, timed.positions[a] + s * chord, atol=1e-12)
    rests = np.flatnonzero(~np.abs(timed.velocities[1:-1]).any(axis=1))
    assert 1 <= len(rests) <= 4  # it stops only where the cubic cut the corner
    assert timed.duration < 1.5 * plain.duration
    check_trajectory(chain.joint_names, timed.times, timed.positions, timed.velocities,
                     np.zeros((len(timed.times), 0)),
                     Limits(chain.lower, chain.upper,
                            chain.velocity_limits * timing.velocity_scaling,
                            accelerations * timing.acceleration_scaling),
                     queries, FLOOR)


@pytest.mark.parametrize('stop', ['cancelled', 'out of time'])
def test_the_clearance_retiming_stops_when_cancelled_or_out_of_time(shipped, monkeypatch, stop):
    # Bug tried: the stop check removed (the retiming runs on; on a path through a box it
    # ran for minutes): the corner case is then timed and returned.
    from dq_planner import clear_timing
    chain, accelerations, path, scene, _ = corner_case(shipped)
    if stop == 'out of time':
        monkeypatch.setattr(clear_timing, 'MAX_SECONDS', 0.0)
    with pytest.raises(UnsafeTrajectoryError, match=f'stops there was {stop}'):
        time_clear_of(path, chain.velocity_limits, accelerations, TimingConfig(),
                      (chain.lower, chain.upper), shipped[2].scene(scene), FLOOR,
                      should_stop=lambda: stop == 'cancelled')
