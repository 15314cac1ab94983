# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The node's executor runs each callback once and raises what a callback raises.

Real rclpy and DDS in one process (localhost only); how late a callback runs is the
goal_latency benchmark's (bench/goal_latency.py), not a timed test's.
"""

import time

from dq_planner.ros.prompt_executor import PromptExecutor
import pytest
from std_msgs.msg import Int32


def spin_until(executor, done, seconds=10.0):
    """Spin ``executor`` until ``done()`` or ``seconds`` pass."""
    end = time.monotonic() + seconds
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def test_every_message_is_handed_to_its_callback_once(ros):
    # The executor's job: no message lost, none run twice. This is not what proves the
    # fix (rclpy's Task runs a callback once however often it is handed over: handing it
    # over again after the wait, or keeping hand-overs by entity, pass here); how soon a
    # callback runs is what bench/goal_latency.py measures.
    import rclpy
    node = rclpy.create_node('prompt_executor_once')
    heard = []
    node.create_subscription(Int32, 'prompt_executor_once', lambda m: heard.append(m.data), 100)
    publisher = node.create_publisher(Int32, 'prompt_executor_once', 100)
    executor = PromptExecutor(num_threads=4)
    executor.add_node(node)
    try:
        spin_until(executor, lambda: publisher.get_subscription_count() > 0)
        for i in range(50):
            publisher.publish(Int32(data=i))
            spin_until(executor, lambda: i in heard)
        spin_until(executor, lambda: False, seconds=0.5)  # a duplicate would come by now
        assert sorted(heard) == list(range(50))
    finally:
        executor.shutdown()
        node.destroy_node()


def test_a_callbacks_exception_comes_out_of_spin_once(ros):
    # As from rclpy's MultiThreadedExecutor: a node's bug must not pass unseen. Bug tried:
    # the task's result never asked for (spin_once returns as if nothing happened).
    import rclpy
    node = rclpy.create_node('prompt_executor_raises')

    def fail(message):
        raise RuntimeError(f'callback failed on {message.data}')

    node.create_subscription(Int32, 'prompt_executor_raises', fail, 10)
    publisher = node.create_publisher(Int32, 'prompt_executor_raises', 10)
    executor = PromptExecutor(num_threads=2)
    executor.add_node(node)
    try:
        spin_until(executor, lambda: publisher.get_subscription_count() > 0)
        publisher.publish(Int32(data=7))
        with pytest.raises(RuntimeError, match='callback failed on 7'):
            spin_until(executor, lambda: False)
    finally:
        executor.shutdown()
        node.destroy_node()
