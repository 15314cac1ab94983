# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The node's planning scene: its changes, its messages and its RViz markers.

Changes come from apply_planning_scene and the collision_object topic; get_planning_scene
answers with the scene's messages; every new scene is published as markers.

Changes are applied all or nothing against the robot and the caps of the moment; the
scene a plan is made in is whatever :attr:`SceneService.scene` was when it started.
"""

from __future__ import annotations

from collections.abc import Callable
import threading

from dq_planner.ros import scene_messages
from dq_planner.ros.parameters import Settings
from dq_planner.ros.pipeline import RequestPipeline
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.scene import PlanningScene, SceneLimits
from dq_planner_interfaces.msg import CollisionObject
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray


class SceneService:
    """The planning scene of a node, with its markers publisher; thread-safe."""

    def __init__(self, node: Node, pipeline: RequestPipeline,
                 robot: Callable[[], tuple[RobotRuntime, Settings]]) -> None:
        """``robot()`` gives the runtime and settings of the moment (raises when none)."""
        self._node, self._pipeline, self._robot = node, pipeline, robot
        self._lock = threading.Lock()
        self._scene = PlanningScene()
        self._markers_pub = node.create_publisher(MarkerArray, 'scene_markers', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))

    @property
    def scene(self) -> PlanningScene:
        """The scene now (immutable)."""
        with self._lock:
            return self._scene

    def apply(self, messages: list[CollisionObject], replace: bool, field: str) -> None:
        """Apply changes all or nothing, then publish the markers; raises when refused."""
        runtime, settings = self._robot()
        chain, pipeline = runtime.chain, self._pipeline
        changes = scene_messages.changes_of_messages(
            chain, messages, field,
            lambda c, stamped, where: pipeline.pose_in_base(c, stamped, where, None,
                                                            'joint_states'),
            lambda link, where: pipeline.link_pose_now(chain, link, where))
        node = settings.node
        limits = SceneLimits(node.max_collision_objects, node.max_primitives)
        stamp = self._node.get_clock().now().to_msg()
        with self._lock:
            scene = self._scene.apply(changes, replace, limits, field)
            markers = scene_messages.scene_markers(scene, chain.base_link, stamp)
            self._scene = scene
        self._markers_pub.publish(markers)
        self._node.get_logger().info(f'planning scene: {len(scene.objects)} objects '
                                     f'({", ".join(scene.ids) or "none"})')

    def messages(self, base_link: str) -> list[CollisionObject]:
        """Return the scene as CollisionObject messages in ``base_link``."""
        return scene_messages.messages_of_scene(self.scene, base_link)
