# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The bounded first-come first-served request queue, with real threads."""

import threading
import time

from dq_planner.ros.request_queue import QueueFullError, RequestQueue
import pytest


def test_requests_are_served_in_arrival_order_one_at_a_time():
    queue = RequestQueue(capacity=20)
    served, inside = [], []
    first = threading.Event()

    def request(index):
        with queue.turn():
            inside.append(index)
            assert len(inside) == 1  # nobody else is being served
            if index == 0:
                first.wait(5.0)  # hold the turn until every other request is queued
            served.append(index)
            inside.remove(index)

    threads = []
    for index in range(10):
        threads.append(threading.Thread(target=request, args=(index,)))
        threads[-1].start()
        while len(queue) < index + 1:  # request i is queued before request i + 1 starts
            time.sleep(0.001)
    first.set()
    for thread in threads:
        thread.join(5.0)
    assert served == list(range(10)) and len(queue) == 0


def test_a_full_queue_refuses_at_once_and_counts_the_drop():
    queue = RequestQueue(capacity=2)
    release = threading.Event()
    holders = [threading.Thread(target=lambda: _hold(queue, release)) for _ in range(2)]
    for thread in holders:
        thread.start()
    while len(queue) < 2:
        time.sleep(0.001)
    started = time.monotonic()
    with pytest.raises(QueueFullError, match='2 requests already queued'):
        with queue.turn():
            pass
    assert time.monotonic() - started < 0.1 and queue.dropped == 1
    release.set()
    for thread in holders:
        thread.join(5.0)
    with queue.turn() as ahead:  # room again
        assert ahead == 0


def test_a_failing_request_gives_up_its_turn():
    queue = RequestQueue(capacity=1)
    with pytest.raises(RuntimeError):
        with queue.turn():
            raise RuntimeError('the core failed')
    with queue.turn() as ahead:
        assert ahead == 0


def _hold(queue, release):
    with queue.turn():
        release.wait(5.0)
