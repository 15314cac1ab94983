# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The joint-state cache on its own: real rclpy and DDS in this process, no node process."""

import time
import uuid

from dq_planner.ros.joint_states import JointStateCache
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


@pytest.fixture
def nodes(ros):
    """A node owning a cache, and a publisher on its joint_states, in a namespace of their own."""
    import rclpy
    namespace = f'/cache_{uuid.uuid4().hex[:8]}'
    owner = rclpy.create_node('owner', namespace=namespace)
    cache = JointStateCache(owner)
    cache.keep(('a', 'b', 'c'))  # the robot's joints
    talker = rclpy.create_node('talker', namespace=namespace)
    publisher = talker.create_publisher(
        JointState, 'joint_states', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 10.0
    while publisher.get_subscription_count() == 0:
        assert time.monotonic() < end, 'the cache never subscribed'
        time.sleep(0.01)
    yield cache, publisher
    cache.destroy()
    owner.destroy_node()
    talker.destroy_node()


def publish(publisher, names, positions, settle=0.2):
    publisher.publish(JointState(name=list(names), position=list(positions)))
    time.sleep(settle)


def test_states_merge_by_name_and_the_newest_wins(nodes):
    cache, publisher = nodes
    assert cache.positions() == ({}, float('inf'))
    publish(publisher, ('a', 'b'), (1.0, 2.0))
    publish(publisher, ('b', 'c'), (20.0, 30.0))
    positions, age = cache.positions()
    assert positions == {'a': 1.0, 'b': 20.0, 'c': 30.0}
    assert 0.2 <= age < 5.0  # 'a' arrived two settles ago
    assert cache.age(('b', 'c')) < cache.age(('a',))


def test_a_malformed_message_is_dropped_and_the_old_state_kept(nodes):
    cache, publisher = nodes
    publish(publisher, ('a', 'b'), (1.0, 2.0))
    assert cache.positions()[0] == {'a': 1.0, 'b': 2.0}
    publish(publisher, ('a', 'b'), (5.0,))  # two names, one position
    assert cache.positions()[0] == {'a': 1.0, 'b': 2.0}
    publish(publisher, ('a',), (7.0,))  # and the next good one is taken
    assert cache.positions()[0] == {'a': 7.0, 'b': 2.0}


def test_ages_grow_while_the_stream_is_silent(nodes):
    cache, publisher = nodes
    publish(publisher, ('a',), (1.0,), settle=0.1)
    positions, first = cache.positions()
    assert positions == {'a': 1.0}
    time.sleep(0.3)
    assert cache.positions()[1] >= first + 0.3


def test_only_the_robots_joints_are_kept_and_an_oversized_message_is_dropped(nodes):
    # Bugs tried: the name filter removed (the cache took every name sent, without bound),
    # and the byte cap removed (the 54 KiB message was read and merged).
    cache, publisher = nodes
    publish(publisher, ('a', 'x', 'y'), (1.0, 2.0, 3.0))
    assert cache.positions()[0] == {'a': 1.0}
    # 901 names (under the 1024 a JointState may name) of 60 characters: over 32 KiB
    names = ['b'] + [f'other_{i}'.ljust(60, '_') for i in range(900)]
    publish(publisher, names, [5.0] * len(names))
    assert cache.positions()[0] == {'a': 1.0}
    cache.keep(('b',))  # another robot: what is not its joint goes
    publish(publisher, ('a', 'b'), (7.0, 8.0))
    assert cache.positions()[0] == {'b': 8.0}
