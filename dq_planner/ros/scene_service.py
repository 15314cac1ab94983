# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The node's planning scene: its changes, its services, its topic and its RViz markers.

Changes come from apply_planning_scene and the collision_object topic; get_planning_scene
answers with the scene's messages; every new scene is published as markers.

Changes are applied all or nothing against the robot and the caps of the moment; the
scene a plan is made in is whatever :attr:`SceneService.scene` was when it started.
"""

from __future__ import annotations

from collections.abc import Callable
import threading

from dq_planner.ros import scene_messages
from dq_planner.ros.input_limits import bounded_message
from dq_planner.ros.parameters import Settings
from dq_planner.ros.pipeline import report_failure, RequestError, RequestPipeline
from dq_planner.ros.planning_services import served
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.scene import PlanningScene, SceneLimits
from dq_planner_interfaces.msg import CollisionObject, PlannerErrorCode
from dq_planner_interfaces.srv import ApplyPlanningScene, GetPlanningScene
from rclpy.callback_groups import CallbackGroup, MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

# Largest serialized collision_object message taken [bytes]: a CollisionObject at the
# IDL's caps is about 12 KiB. Larger ones are dropped before they are converted (logged).
MAX_COLLISION_OBJECT_BYTES = 64 * 1024


class SceneService:
    """The planning scene of a node, with its markers publisher; thread-safe."""

    def __init__(self, node: Node, pipeline: RequestPipeline,
                 robot: Callable[[], tuple[RobotRuntime, Settings]], depth: int) -> None:
        """Open the markers topic and the collision_object subscription (queue ``depth``).

        ``robot()`` gives the runtime and settings of the moment (raises when none).
        """
        self._node, self._pipeline, self._robot = node, pipeline, robot
        self._logger = node.get_logger()
        self._lock = threading.Lock()
        self._scene = PlanningScene()
        self._markers_pub = node.create_publisher(MarkerArray, 'scene_markers', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(CollisionObject, 'collision_object', self._on_collision_object,
                                 depth, callback_group=MutuallyExclusiveCallbackGroup(),
                                 raw=True)

    def open_services(self, qos: QoSProfile, group: CallbackGroup) -> None:
        """Create apply_planning_scene and get_planning_scene."""
        self._node.create_service(ApplyPlanningScene, 'apply_planning_scene',
                                  self._on_apply_planning_scene, qos_profile=qos,
                                  callback_group=group)
        self._node.create_service(GetPlanningScene, 'get_planning_scene',
                                  self._on_get_planning_scene, qos_profile=qos,
                                  callback_group=group)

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
        self._logger.info(f'planning scene: {len(scene.objects)} objects '
                          f'({", ".join(scene.ids) or "none"})')

    def messages(self, base_link: str) -> list[CollisionObject]:
        """Return the scene as CollisionObject messages in ``base_link``."""
        return scene_messages.messages_of_scene(self.scene, base_link)

    @served('apply_planning_scene')
    def _on_apply_planning_scene(
            self, request: ApplyPlanningScene.Request,
            response: ApplyPlanningScene.Response) -> ApplyPlanningScene.Response:
        try:
            self.apply(request.collision_objects, request.replace, 'collision_objects')
        finally:
            response.object_ids = list(self.scene.ids)
        response.success = True
        response.error_code.val = PlannerErrorCode.SUCCESS
        response.message = f'the scene holds {len(response.object_ids)} objects'
        return response

    def _on_get_planning_scene(
            self, request: GetPlanningScene.Request,
            response: GetPlanningScene.Response) -> GetPlanningScene.Response:
        try:
            runtime, _ = self._robot()
        except RequestError:  # no robot yet: the scene is empty
            return response
        response.collision_objects = self.messages(runtime.chain.base_link)
        return response

    def _on_collision_object(self, data: bytes) -> None:
        msg = bounded_message(data, CollisionObject, MAX_COLLISION_OBJECT_BYTES,
                              'collision_object', self._logger)
        try:
            if msg is not None:
                self.apply([msg], False, 'collision_object')
        except Exception as error:
            _, message = report_failure(self._logger, 'collision_object', error)
            self._logger.warning(f'collision_object refused: {message}')
