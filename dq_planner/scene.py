# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The planning scene: collision objects that clients add, move and remove.

An object is a set of primitives (boxes, spheres, cylinders) placed relative to the
object's own frame. The object's pose is in the chain's base frame, or, for an object
attached to a link (a grasped part), in that link's frame, so that it moves with it.
A :class:`PlanningScene` is immutable: :meth:`PlanningScene.apply` checks every change
first and returns a new scene, or raises and changes nothing (all or nothing). Lengths
are in metres; quaternions are (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math

from dq_planner.errors import InvalidInputError
import numpy as np
import pinocchio as pin


# Dimensions each shape takes, in shape_msgs/SolidPrimitive's order.
SHAPE_DIMENSIONS = {
    'box': ('x', 'y', 'z'),  # full side lengths
    'sphere': ('radius',),
    'cylinder': ('height', 'radius'),  # along the primitive's z axis, centred
}
# A quaternion this far from unit norm is refused; a nearer one is normalised [-].
QUATERNION_NORM_TOLERANCE = 1e-3
# Largest primitive dimension (a box's side, a radius, a length) [m], and farthest
# coordinate of a pose [m]: beyond any arm's reach, and within what the collision
# geometry computes with (a 1e300 box broke every plan in the scene).
MAX_DIMENSION = 100.0
MAX_DISTANCE = 1000.0


class Operation(enum.IntEnum):
    """What a change does (moveit_msgs/CollisionObject's values)."""

    ADD = 0  # add, or replace the object with the same id
    REMOVE = 1  # remove the object; an empty id removes every object
    APPEND = 2  # add primitives to an object (a new id is added)
    MOVE = 3  # give a world object a new pose, keeping its primitives


@dataclass(frozen=True)
class Pose:
    """A rigid pose: position [m] and unit quaternion (w, x, y, z)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """Return the 4x4 homogeneous matrix of the pose (the quaternion normalised)."""
        w, x, y, z = self.orientation
        out = np.eye(4)
        out[:3, :3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        out[:3, 3] = self.position
        return out

    @staticmethod
    def from_matrix(matrix: np.ndarray) -> Pose:
        """Return the pose of a 4x4 homogeneous matrix."""
        q = pin.Quaternion(np.asarray(matrix[:3, :3]))
        return Pose(tuple(float(v) for v in matrix[:3, 3]),
                    (float(q.w), float(q.x), float(q.y), float(q.z)))


@dataclass(frozen=True)
class Primitive:
    """A box, sphere or cylinder placed at ``pose`` in its object's frame."""

    shape: str
    dimensions: tuple[float, ...]
    pose: Pose = Pose()


@dataclass(frozen=True)
class SceneObject:
    """A collision object.

    Attributes:
        name: the object's id, unique in the scene.
        pose: the object's frame, in the base frame, or in ``attach_link``'s frame.
        primitives: its shapes, placed relative to ``pose``.
        attach_link: '' for an object fixed in the world; a link name for one that moves
            with that link.
        touch_links: links an attached object may touch (besides ``attach_link``).
    """

    name: str
    pose: Pose = Pose()
    primitives: tuple[Primitive, ...] = ()
    attach_link: str = ''
    touch_links: tuple[str, ...] = ()


@dataclass(frozen=True)
class ObjectChange:
    """One change to the scene: an operation and the object it carries."""

    operation: Operation
    item: SceneObject


# Most primitives one object may hold (the bound of CollisionObject.msg).
MAX_OBJECT_PRIMITIVES = 64


@dataclass(frozen=True)
class SceneLimits:
    """What a scene may hold: objects, and primitives over all objects."""

    max_objects: int = 64
    max_primitives: int = 256


@dataclass(frozen=True)
class PlanningScene:
    """The objects of the scene, in the order they were first added, and the robot's state.

    ``joint_positions``: (name, value [rad or m]) of joints outside the planned chain, such
    as fingers: where their links are (a joint not named is at zero; see
    :meth:`~dq_planner.robot.RobotChain.outside_positions`). ``allowed_contacts``: pairs of
    names (an object's id or a robot link) that may touch, as entries of MoveIt's allowed
    collision matrix: the hand closing on the part it grasps, a held part set down on a
    table. Both belong to one request, not to the scene kept by the node.
    """

    objects: tuple[SceneObject, ...] = field(default=())
    joint_positions: tuple[tuple[str, float], ...] = field(default=())
    allowed_contacts: tuple[tuple[str, str], ...] = field(default=())

    @property
    def ids(self) -> tuple[str, ...]:
        """The ids of the objects."""
        return tuple(o.name for o in self.objects)

    def get(self, object_id: str) -> SceneObject | None:
        """Return the object with this id, or None."""
        return next((o for o in self.objects if o.name == object_id), None)

    def apply(self, changes: list[ObjectChange], replace: bool = False,
              limits: SceneLimits = SceneLimits(), field_name: str = 'collision_objects'
              ) -> PlanningScene:
        """Return the scene after ``changes`` (all of them, or none: raises InvalidInputError).

        ``replace`` removes every object first. The error's field names the change, e.g.
        ``collision_objects[2].primitives[0].dimensions``.
        """
        objects = {} if replace else {o.name: o for o in self.objects}
        for index, change in enumerate(changes):
            where = f'{field_name}[{index}]'
            _apply_one(objects, change, where)
        for obj in objects.values():
            if len(obj.primitives) > MAX_OBJECT_PRIMITIVES:  # grown by APPEND
                raise InvalidInputError(field_name, f'object {obj.name!r} would hold '
                                        f'{len(obj.primitives)} primitives, more than '
                                        f'{MAX_OBJECT_PRIMITIVES}')
        primitives = sum(len(o.primitives) for o in objects.values())
        if len(objects) > limits.max_objects:
            raise InvalidInputError(field_name, f'the scene would hold {len(objects)} objects, '
                                    f'more than node.max_collision_objects = '
                                    f'{limits.max_objects}')
        if primitives > limits.max_primitives:
            raise InvalidInputError(field_name, f'the scene would hold {primitives} primitives, '
                                    f'more than node.max_primitives = {limits.max_primitives}')
        return PlanningScene(tuple(objects.values()), self.joint_positions,
                             self.allowed_contacts)


def _apply_one(objects: dict[str, SceneObject], change: ObjectChange, where: str) -> None:
    """Apply one checked change to ``objects`` (id -> object) in place."""
    obj = change.item
    try:
        operation = Operation(change.operation)
    except ValueError:
        raise InvalidInputError(f'{where}.operation', f'{change.operation} is not ADD (0), REMOVE '
                                f'(1), APPEND (2) or MOVE (3)') from None
    if operation is Operation.REMOVE:
        if not obj.name:
            objects.clear()
        elif objects.pop(obj.name, None) is None:
            raise InvalidInputError(f'{where}.id', f'no object {obj.name!r} to remove')
        return
    if not obj.name:
        raise InvalidInputError(f'{where}.id', 'is empty (only REMOVE takes an empty id)')
    check_pose(obj.pose, f'{where}.pose')
    existing = objects.get(obj.name)
    if operation is Operation.MOVE:
        if existing is None:
            raise InvalidInputError(f'{where}.id', f'no object {obj.name!r} to move')
        if existing.attach_link or obj.attach_link:
            raise InvalidInputError(f'{where}.attach_link', 'MOVE applies to world objects; '
                                    'REMOVE an attached object and ADD it again')
        objects[obj.name] = SceneObject(obj.name, obj.pose, existing.primitives)
        return
    if not obj.primitives:
        raise InvalidInputError(f'{where}.primitives', 'the list is empty')
    for i, primitive in enumerate(obj.primitives):
        check_primitive(primitive, f'{where}.primitives[{i}]')
    if operation is Operation.APPEND and existing is not None:
        if existing.attach_link != obj.attach_link:
            raise InvalidInputError(f'{where}.attach_link', f'{obj.attach_link!r} is not the '
                                    f'attach_link of {obj.name!r} ({existing.attach_link!r})')
        relative = np.linalg.inv(existing.pose.matrix()) @ obj.pose.matrix()
        added = tuple(Primitive(p.shape, p.dimensions,
                                Pose.from_matrix(relative @ p.pose.matrix()))
                      for p in obj.primitives)
        objects[obj.name] = SceneObject(obj.name, existing.pose, existing.primitives + added,
                                        existing.attach_link, existing.touch_links)
        return
    objects[obj.name] = obj


def check_pose(pose: Pose, where: str) -> None:
    """Raise InvalidInputError unless the pose is finite and near, its quaternion unit.

    Near: no coordinate beyond MAX_DISTANCE. Unit: within QUATERNION_NORM_TOLERANCE (the
    pose's matrix normalises it).
    """
    values = (*pose.position, *pose.orientation)
    if not all(math.isfinite(v) for v in values):
        raise InvalidInputError(where, 'has a component that is not a finite number')
    if max(abs(v) for v in pose.position) > MAX_DISTANCE:
        raise InvalidInputError(f'{where}.position', f'is more than {MAX_DISTANCE:g} m from '
                                f'the origin')
    norm = math.sqrt(sum(v * v for v in pose.orientation))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InvalidInputError(f'{where}.orientation', f'the quaternion has norm {norm:.6g}, '
                                f'not 1')


def check_primitive(primitive: Primitive, where: str) -> None:
    """Raise InvalidInputError unless the shape is known with positive finite dimensions."""
    names = SHAPE_DIMENSIONS.get(primitive.shape)
    if names is None:
        raise InvalidInputError(f'{where}.type', f'{primitive.shape!r} is not supported (box, '
                                f'sphere and cylinder are)')
    if len(primitive.dimensions) != len(names):
        raise InvalidInputError(f'{where}.dimensions', f'a {primitive.shape} takes '
                                f'{len(names)} ({", ".join(names)}), got '
                                f'{len(primitive.dimensions)}')
    for name, value in zip(names, primitive.dimensions):
        if not (math.isfinite(value) and 0.0 < value <= MAX_DIMENSION):
            raise InvalidInputError(f'{where}.dimensions', f'{name} = {value!r} is not a '
                                    f'number in (0, {MAX_DIMENSION:g}] [m]')
    check_pose(primitive.pose, f'{where}.pose')
