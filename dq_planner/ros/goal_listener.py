# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""goal_pose, heard by a helper node that an executor thread of its own spins.

rclpy's MultiThreadedExecutor (Jazzy, rclpy 7.1) hands a ready subscription's callback to
its pool late: a do-nothing goal_pose callback in a node of it ran p95 43-280 ms (at most
0.5-0.9 s) after the message came, on a 2-core machine, against 0.8 ms for a
SingleThreadedExecutor in the same process beside it (measured 2026-12-25; through the
node, the goal reached the goal worker up to 137 ms late while an independent subscriber
heard it in 1 ms). The node's services need the multithreaded executor (their handlers
wait for the core processes); the goal_pose callback only hands the goal to the goal
worker. So a helper node, ``<name>_goals`` (as ``<name>_joint_states``: no parameter
services, no rosout, the node's namespace and its resolved topic name, so namespaces and
remaps move it), holds the subscription, and a SingleThreadedExecutor spins it in a daemon
thread. Whatever a callback raises is written to stderr and the next message is served: the
topic is never left unheard.
"""

from __future__ import annotations

from collections.abc import Callable
import sys
import threading
import traceback

from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.node import Node


# Longest wait of the listener's executor before it looks whether it should stop [s].
SPIN_PERIOD = 0.25


class GoalListener:
    """The goal_pose subscription of a node, served on a thread of its own."""

    def __init__(self, node: Node, on_goal: Callable[[bytes], None], depth: int) -> None:
        """Subscribe to ``node``'s goal_pose (serialized messages to ``on_goal``); start."""
        self._helper = Node(f'{node.get_name()}_goals', namespace=node.get_namespace(),
                            context=node.context, use_global_arguments=False,
                            start_parameter_services=False, enable_rosout=False)
        self._helper.create_subscription(PoseStamped, node.resolve_topic_name('goal_pose'),
                                         on_goal, depth, raw=True)
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(self._helper)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name='goal_pose', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._executor.spin_once(timeout_sec=SPIN_PERIOD)
            except (ExternalShutdownException, ShutdownException):
                return
            except BaseException:  # a callback's failure must not leave goal_pose unheard
                try:
                    traceback.print_exc(file=sys.stderr)
                except BaseException:
                    pass

    def destroy(self, timeout: float = 1.0) -> None:
        """Stop the thread (within ``timeout`` [s]) and destroy the helper node."""
        self._stop.set()
        self._executor.wake()
        self._thread.join(timeout)
        self._executor.shutdown(timeout_sec=0.0)
        self._helper.destroy_node()
