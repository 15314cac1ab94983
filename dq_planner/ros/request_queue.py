# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A bounded first-come first-served queue in front of a core process.

Requests take a ticket and are served strictly in ticket order (a plain lock wakes its
waiters in no promised order). When ``capacity`` requests are already waiting or being
served, a new one is refused at once with :class:`QueueFullError`, so the node, not the
middleware, decides what is dropped, and can say so. This module imports no ROS.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import threading


class QueueFullError(Exception):
    """The queue already holds ``waiting`` requests, its capacity."""

    def __init__(self, waiting: int) -> None:
        self.waiting = waiting
        super().__init__(f'{waiting} requests already queued')


class RequestQueue:
    """At most ``capacity`` requests waiting or served, served in arrival order."""

    def __init__(self, capacity: int) -> None:
        """Make an empty queue; ``capacity`` >= 1."""
        if capacity < 1:
            raise ValueError(f'capacity must be at least 1, got {capacity}')
        self.capacity = capacity
        self.dropped = 0  # requests refused since the start
        self._changed = threading.Condition()
        self._next_ticket = 0
        self._serving = 0

    def __len__(self) -> int:
        """Return the number of requests waiting or being served."""
        with self._changed:
            return self._next_ticket - self._serving

    @contextmanager
    def turn(self) -> Iterator[int]:
        """Wait for this request's turn and hold it for the ``with`` block.

        Yields the number of requests that were ahead of this one. Raises QueueFullError,
        without waiting, when the queue is full.
        """
        with self._changed:
            ahead = self._next_ticket - self._serving
            if ahead >= self.capacity:
                self.dropped += 1
                raise QueueFullError(ahead)
            ticket = self._next_ticket
            self._next_ticket += 1
            while self._serving != ticket:
                self._changed.wait()
        try:
            yield ahead
        finally:
            with self._changed:
                self._serving += 1
                self._changed.notify_all()
