# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The planning scene's operations (moveit_msgs/CollisionObject semantics), all or nothing."""

from dq_planner.errors import InvalidInputError
from dq_planner.scene import (ObjectChange, Operation, PlanningScene, Pose, Primitive,
                              SceneLimits, SceneObject)
import numpy as np
import pytest
from scipy.spatial.transform import Rotation


CUBE = Primitive('box', (0.1, 0.1, 0.1))


def add(name, position=(0.0, 0.0, 0.0), primitives=(CUBE,), operation=Operation.ADD, **fields):
    return ObjectChange(operation, SceneObject(name, Pose(position), primitives, **fields))


def test_add_replaces_an_object_with_the_same_id_and_keeps_the_order():
    scene = PlanningScene().apply([add('a'), add('b'), add('a', (1.0, 0.0, 0.0))])
    assert scene.ids == ('a', 'b')
    assert scene.get('a').pose.position == (1.0, 0.0, 0.0)


def test_remove_one_and_remove_all():
    scene = PlanningScene().apply([add('a'), add('b'), add('c')])
    assert scene.apply([ObjectChange(Operation.REMOVE, SceneObject('b'))]).ids == ('a', 'c')
    assert scene.apply([ObjectChange(Operation.REMOVE, SceneObject(''))]).ids == ()
    with pytest.raises(InvalidInputError, match="no object 'x' to remove"):
        scene.apply([ObjectChange(Operation.REMOVE, SceneObject('x'))])


def test_append_adds_primitives_placed_in_the_objects_frame():
    scene = PlanningScene().apply([add('a', (1.0, 0.0, 0.0))])
    ball = Primitive('sphere', (0.05,), Pose((0.0, 0.0, 0.5)))
    scene = scene.apply([add('a', (2.0, 0.0, 0.0), (ball,), Operation.APPEND)])
    cube, appended = scene.get('a').primitives
    assert cube == CUBE
    # appended at (2, 0, 0.5) in the base frame, stored relative to the object at (1, 0, 0)
    assert np.allclose(appended.pose.position, (1.0, 0.0, 0.5))
    assert scene.apply([add('new', primitives=(ball,), operation=Operation.APPEND)]).ids == (
        'a', 'new')


def test_move_changes_the_pose_only_and_needs_a_world_object():
    scene = PlanningScene().apply([add('a'), add('held', attach_link='panda_hand')])
    moved = scene.apply([add('a', (0.0, 1.0, 0.0), (), Operation.MOVE)])
    assert moved.get('a').pose.position == (0.0, 1.0, 0.0)
    assert moved.get('a').primitives == (CUBE,)
    with pytest.raises(InvalidInputError, match='MOVE applies to world objects'):
        scene.apply([add('held', (0.0, 1.0, 0.0), (), Operation.MOVE)])
    with pytest.raises(InvalidInputError, match="no object 'x' to move"):
        scene.apply([add('x', (0.0, 1.0, 0.0), (), Operation.MOVE)])


@pytest.mark.parametrize('primitive, reason', [
    (Primitive('cone', (0.1, 0.1)), "'cone' is not supported"),
    (Primitive('box', (0.1, 0.1)), 'a box takes 3'),
    (Primitive('cylinder', (0.1, 0.0)), r'radius = 0.0 is not a number in \(0, 100\]'),
    # 1e300 was accepted, and every later plan failed on NaN in the collision queries
    (Primitive('box', (1e300, 0.1, 0.1)), r'x = 1e\+300 is not a number in \(0, 100\]'),
    (Primitive('box', (0.1, 0.1, 0.1), Pose((1e300, 0.0, 0.0))), 'more than 1000 m'),
    (Primitive('sphere', (float('inf'),)), 'radius = inf'),
    (Primitive('box', (0.1, 0.1, 0.1), Pose((0.0, float('nan'), 0.0))), 'finite'),
    (Primitive('box', (0.1, 0.1, 0.1), Pose(orientation=(0.5, 0.0, 0.0, 0.0))), 'norm 0.5'),
])
def test_a_bad_primitive_is_refused_naming_it_and_nothing_applies(primitive, reason):
    scene = PlanningScene().apply([add('kept')])
    with pytest.raises(InvalidInputError, match=reason) as error:
        scene.apply([add('good'), add('bad', primitives=(CUBE, primitive))],
                    field_name='collision_objects')
    assert error.value.field.startswith('collision_objects[1].primitives[1]')
    assert scene.ids == ('kept',)


def test_a_quaternion_near_unit_is_placed_as_a_rotation():
    # norm 1.0009: accepted, and placed with determinant 1.0054 before it was normalised
    xyzw = np.array([0.1, -0.2, 0.3, 0.9])
    xyzw *= 1.0009 / np.linalg.norm(xyzw)
    pose = Pose((0.1, 0.2, 0.3), (xyzw[3], *xyzw[:3]))
    near = SceneObject('near', pose, (CUBE,))
    scene = PlanningScene().apply([ObjectChange(Operation.ADD, near)])
    rotation = scene.get('near').pose.matrix()[:3, :3]
    assert abs(np.linalg.det(rotation) - 1.0) < 1e-12
    assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    expected = Rotation.from_quat(xyzw).as_matrix()  # scipy normalises (x, y, z, w)
    assert np.allclose(rotation, expected, atol=1e-12)


def test_the_caps_count_the_scene_after_the_change():
    limits = SceneLimits(max_objects=2, max_primitives=3)
    scene = PlanningScene().apply([add('a'), add('b')], limits=limits)
    with pytest.raises(InvalidInputError, match='max_collision_objects = 2'):
        scene.apply([add('c')], limits=limits)
    assert scene.apply([add('c')], replace=True, limits=limits).ids == ('c',)
    with pytest.raises(InvalidInputError, match='max_primitives = 3'):
        scene.apply([add('a', primitives=(CUBE, CUBE, CUBE))], limits=limits)


def test_an_empty_id_or_no_primitives_is_refused():
    with pytest.raises(InvalidInputError, match='only REMOVE takes an empty id'):
        PlanningScene().apply([add('')])
    with pytest.raises(InvalidInputError, match='primitives: the list is empty'):
        PlanningScene().apply([add('a', primitives=())])
