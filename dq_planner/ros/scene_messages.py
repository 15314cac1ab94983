# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Planning-scene messages: CollisionObject in and out, and RViz markers.

A CollisionObject's pose is converted into the base frame when it arrives (a link frame
with the latest joint state, as goal poses are), and into ``attach_link``'s frame for an
attached object, so that the core's :class:`~dq_planner.scene.PlanningScene` holds no
frame names but those two.
"""

from __future__ import annotations

from collections.abc import Callable

from dq_planner.errors import InvalidInputError
from dq_planner.robot import RobotChain
from dq_planner.ros.input_limits import check_count, check_name, quote
from dq_planner.scene import (MAX_OBJECT_PRIMITIVES, ObjectChange, Operation, PlanningScene, Pose,
                              Primitive, SceneObject)
from dq_planner_interfaces.msg import CollisionObject
from geometry_msgs.msg import Pose as PoseMsg
from geometry_msgs.msg import PoseStamped
import numpy as np
from shape_msgs.msg import SolidPrimitive
from visualization_msgs.msg import Marker, MarkerArray


# shape_msgs/SolidPrimitive types the scene takes, and their names.
SHAPES = {SolidPrimitive.BOX: 'box', SolidPrimitive.SPHERE: 'sphere',
          SolidPrimitive.CYLINDER: 'cylinder'}
_TYPE_OF_SHAPE = {name: kind for kind, name in SHAPES.items()}
_TYPE_NAMES = {SolidPrimitive.CONE: 'CONE', SolidPrimitive.PRISM: 'PRISM'}
_MARKER_OF_SHAPE = {'box': Marker.CUBE, 'sphere': Marker.SPHERE, 'cylinder': Marker.CYLINDER}
# Marker colour of world and attached objects (RGBA).
WORLD_COLOUR = (0.2, 0.6, 0.9, 0.6)
ATTACHED_COLOUR = (0.9, 0.6, 0.2, 0.8)

# The interface's bounds (CollisionObject.msg, ApplyPlanningScene.srv).
MAX_OBJECTS_PER_REQUEST = 64
MAX_TOUCH_LINKS = 64

# (chain, pose stamped, field) -> 4x4 pose in the base frame; raises for a bad frame.
PoseInBase = Callable[[RobotChain, PoseStamped, str], np.ndarray]
# (link) -> 4x4 pose of a link in the base frame at the latest joint state.
LinkPose = Callable[[str, str], np.ndarray]


def pose_of_message(msg: PoseMsg) -> Pose:
    """Return a geometry_msgs/Pose as a core pose (quaternion normalised by the core's check)."""
    p, o = msg.position, msg.orientation
    return Pose((p.x, p.y, p.z), (o.w, o.x, o.y, o.z))


def pose_message(pose: Pose) -> PoseMsg:
    """Return a core pose as a geometry_msgs/Pose."""
    msg = PoseMsg()
    msg.position.x, msg.position.y, msg.position.z = pose.position
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = pose.orientation
    return msg


def changes_of_messages(chain: RobotChain, messages: list[CollisionObject], field: str,
                        pose_in_base: PoseInBase, link_pose: LinkPose) -> list[ObjectChange]:
    """Return the scene changes of CollisionObject messages; raises InvalidInputError.

    ``pose_in_base`` converts a stamped pose into the base frame (refusing unknown frames);
    ``link_pose(link, field)`` gives an attach link's pose at the latest joint state.
    """
    check_count(messages, MAX_OBJECTS_PER_REQUEST, field, 'objects')
    for i, msg in enumerate(messages):
        _check_sizes(msg, f'{field}[{i}]')
    return [_change(chain, msg, f'{field}[{i}]', pose_in_base, link_pose)
            for i, msg in enumerate(messages)]


def _check_sizes(msg: CollisionObject, where: str) -> None:
    """Refuse an object whose lists or names are longer than the interface's bounds."""
    check_name(msg.id, f'{where}.id')
    check_name(msg.header.frame_id, f'{where}.header.frame_id')
    check_name(msg.attach_link, f'{where}.attach_link')
    check_count(msg.primitives, MAX_OBJECT_PRIMITIVES, f'{where}.primitives', 'primitives')
    check_count(msg.primitive_poses, MAX_OBJECT_PRIMITIVES, f'{where}.primitive_poses',
                'poses')
    check_count(msg.touch_links, MAX_TOUCH_LINKS, f'{where}.touch_links', 'links')
    for i, link in enumerate(msg.touch_links):
        check_name(link, f'{where}.touch_links[{i}]')
    for i, primitive in enumerate(msg.primitives):
        check_count(primitive.dimensions, 3, f'{where}.primitives[{i}].dimensions', 'numbers')


def _change(chain: RobotChain, msg: CollisionObject, where: str, pose_in_base: PoseInBase,
            link_pose: LinkPose) -> ObjectChange:
    operation = msg.operation[0]  # a ROS byte is a bytes object of length 1 in rclpy
    if operation == Operation.REMOVE:
        return ObjectChange(Operation.REMOVE, SceneObject(msg.id))
    if len(msg.primitive_poses) != len(msg.primitives):
        raise InvalidInputError(f'{where}.primitive_poses', f'{len(msg.primitive_poses)} poses '
                                f'for {len(msg.primitives)} primitives (one each)')
    primitives = tuple(_primitive(p, pose, f'{where}.primitives[{i}]')
                       for i, (p, pose) in enumerate(zip(msg.primitives, msg.primitive_poses)))
    stamped = PoseStamped(header=msg.header, pose=msg.pose)
    pose = pose_in_base(chain, stamped, where)
    if msg.attach_link:
        if not chain.has_link(msg.attach_link):
            raise InvalidInputError(f'{where}.attach_link', f'{quote(msg.attach_link)} is not '
                                    f'a link of the robot')
        for link in msg.touch_links:
            if not chain.has_link(link):
                raise InvalidInputError(f'{where}.touch_links', f'{quote(link)} is not a link of '
                                        f'the robot')
        pose = np.linalg.inv(link_pose(msg.attach_link, f'{where}.attach_link')) @ pose
    return ObjectChange(operation, SceneObject(msg.id, Pose.from_matrix(pose), primitives,
                                               msg.attach_link, tuple(msg.touch_links)))


def _primitive(msg: SolidPrimitive, pose: PoseMsg, where: str) -> Primitive:
    shape = SHAPES.get(msg.type)
    if shape is None:
        name = _TYPE_NAMES.get(msg.type, str(msg.type))
        raise InvalidInputError(f'{where}.type', f'{name} is not supported (BOX, SPHERE and '
                                f'CYLINDER are)')
    return Primitive(shape, tuple(float(d) for d in msg.dimensions), pose_of_message(pose))


def messages_of_scene(scene: PlanningScene, base_link: str) -> list[CollisionObject]:
    """Return the scene's objects as CollisionObject messages (operation ADD)."""
    out = []
    for obj in scene.objects:
        msg = CollisionObject(id=obj.name, pose=pose_message(obj.pose),
                              attach_link=obj.attach_link, touch_links=list(obj.touch_links))
        msg.header.frame_id = obj.attach_link or base_link
        msg.operation = CollisionObject.ADD
        for primitive in obj.primitives:
            msg.primitives.append(SolidPrimitive(type=_TYPE_OF_SHAPE[primitive.shape],
                                                 dimensions=list(primitive.dimensions)))
            msg.primitive_poses.append(pose_message(primitive.pose))
        out.append(msg)
    return out


def _marker_scale(primitive: Primitive) -> tuple[float, float, float]:
    """Return a marker's scale (its bounding box [m]) for a primitive's dimensions."""
    d = [float(v) for v in primitive.dimensions]
    if primitive.shape == 'box':
        return d[0], d[1], d[2]
    if primitive.shape == 'sphere':
        return 2.0 * d[0], 2.0 * d[0], 2.0 * d[0]
    return 2.0 * d[1], 2.0 * d[1], d[0]  # cylinder: (height, radius)


def scene_markers(scene: PlanningScene, base_link: str, stamp) -> MarkerArray:
    """Return RViz markers of the scene: a DELETEALL, then one marker per primitive.

    World objects are in the base frame, attached ones in their link's frame (RViz places
    them with the robot's TF).
    """
    markers = [Marker(action=Marker.DELETEALL, ns='planning_scene')]
    for obj in scene.objects:
        frame = obj.attach_link or base_link
        colour = ATTACHED_COLOUR if obj.attach_link else WORLD_COLOUR
        for i, primitive in enumerate(obj.primitives):
            marker = Marker(ns='planning_scene', id=len(markers), action=Marker.ADD,
                            type=_MARKER_OF_SHAPE[primitive.shape], text=obj.name)
            marker.header.frame_id, marker.header.stamp = frame, stamp
            marker.pose = pose_message(Pose.from_matrix(obj.pose.matrix()
                                                        @ primitive.pose.matrix()))
            marker.scale.x, marker.scale.y, marker.scale.z = _marker_scale(primitive)
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = colour
            markers.append(marker)
    return MarkerArray(markers=markers)
