# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The robot's latest joint state, read from joint_states when a request needs it.

Robots publish joint states at 100-1000 Hz, and an rclpy callback per message costs the
executor about 1 ms. So no callback runs: a helper node, ``<name>_joint_states``, which no
executor spins (no parameter services, no rosout), holds a subscription whose middleware
queue keeps the newest HISTORY messages; a read takes whatever arrived since the last one,
oldest first, and merges it by joint name, with each joint's age from the middleware's
reception stamp. Only the robot's own joints are kept (:meth:`JointStateCache.keep`), and a
message larger than MAX_MESSAGE_BYTES is dropped unread, so that memory and the cost of a
read stay bounded whatever arrives.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
import time

from dq_planner.errors import InvalidInputError
from dq_planner.ros import conversions as conv
from dq_planner.ros.input_limits import LOG_EVERY
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState


# joint_states messages the middleware keeps between two reads (newest first to go).
HISTORY = 50
# Largest joint_states message read [bytes]: about 500 joints with names of 30 characters.
MAX_MESSAGE_BYTES = 32 * 1024


@dataclass(frozen=True)
class JointSample:
    """One joint's latest position [rad or m] and when it arrived (time.time() [s])."""

    position: float
    received: float


class JointStateCache:
    """The merged joint state of a node's ``joint_states`` topic; thread-safe."""

    def __init__(self, node: Node) -> None:
        """Subscribe, through a helper node beside ``node``, to ``node``'s joint_states."""
        self._log = node.get_logger()
        self._lock = threading.Lock()
        self._joints: dict[str, JointSample] = {}
        self._known: frozenset[str] = frozenset()
        self._helper = Node(f'{node.get_name()}_joint_states', namespace=node.get_namespace(),
                            context=node.context, use_global_arguments=False,
                            start_parameter_services=False, enable_rosout=False)
        self._reader = self._helper.create_subscription(
            JointState, node.resolve_topic_name('joint_states'), lambda msg: None,
            QoSProfile(depth=HISTORY, reliability=ReliabilityPolicy.BEST_EFFORT))

    def positions(self) -> tuple[dict[str, float], float]:
        """Return (joint name -> position, age [s] of the oldest sample), after a read."""
        samples = self._read()
        if not samples:
            return {}, float('inf')
        return ({n: s.position for n, s in samples.items()},
                time.time() - min(s.received for s in samples.values()))

    def age(self, names: tuple[str, ...]) -> float:
        """Return the age [s] of the oldest sample among the named joints (all known)."""
        with self._lock:
            return time.time() - min(self._joints[n].received for n in names)

    def keep(self, names: tuple[str, ...]) -> None:
        """Keep the joints named (the robot's), and no other; none are kept before."""
        with self._lock:
            self._known = frozenset(names)
            self._joints = {n: s for n, s in self._joints.items() if n in self._known}

    def destroy(self) -> None:
        """Destroy the helper node."""
        self._helper.destroy_node()

    def _read(self) -> dict[str, JointSample]:
        """Merge the messages that arrived since the last read, oldest first; return a copy."""
        with self._lock:
            while True:
                with self._reader.handle:
                    taken = self._reader.handle.take_message(JointState, True)
                if taken is None:
                    return dict(self._joints)
                data, info = taken
                try:
                    if len(data) > MAX_MESSAGE_BYTES:
                        raise InvalidInputError('joint_states', f'{len(data)} bytes, more than '
                                                f'{MAX_MESSAGE_BYTES}')
                    positions = conv.joint_positions(deserialize_message(data, JointState))
                except InvalidInputError as error:
                    self._log.warning(f'joint_states message ignored: {error}',
                                      throttle_duration_sec=LOG_EVERY)
                    continue
                received = info['received_timestamp'] * 1e-9
                for name in self._known.intersection(positions):
                    self._joints[name] = JointSample(positions[name], received)
