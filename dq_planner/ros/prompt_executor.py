# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""rclpy's MultiThreadedExecutor, without handing one callback to its pool over and over.

rclpy's executor (Jazzy, rclpy 7.1) yields a task again while it has not started: the
multithreaded one hands a ready callback to its thread pool, returns to wait, finds that
task not yet executing and hands it over again, in a loop that holds the interpreter and
so keeps the pool's thread from starting it. Measured on a 2-core machine: a do-nothing
subscription callback ran p95 43-280 ms (at most 0.5-0.9 s) after its message came, the
loop handing its task over up to 729 times in between; through the node, goal_pose reached
the goal worker with a p95 of 137 ms while another process heard it within 1 ms.
:class:`PromptExecutor` hands a task over once: found again before it has run, it waits
up to HANDED_WAIT for it (the interpreter free), then waits for work as before. The same
callback then ran p95 1.2-1.5 ms late (0.8 ms with a SingleThreadedExecutor).
"""

from __future__ import annotations

from collections.abc import Callable
import concurrent.futures

from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             MultiThreadedExecutor, ShutdownException, TimeoutException)
from rclpy.task import Task


# Longest wait for a task handed to the pool that has not run yet [s].
HANDED_WAIT = 0.001


class PromptExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor that hands each task to its pool once until it has run."""

    def __init__(self, num_threads: int) -> None:
        """Run callbacks in a pool of ``num_threads`` threads."""
        super().__init__(num_threads=num_threads)
        # Each task handed over and not done yet, with its run in the pool (a task waiting
        # on a future is handed over again once that run has ended).
        self._handed: dict[Task, concurrent.futures.Future] = {}

    def _spin_once_impl(self, timeout_sec: float | None = None,
                        wait_condition: Callable[[], bool] = lambda: False) -> None:
        try:
            handler, _, _ = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException,
                ConditionReachedException):
            return
        handed = self._handed.get(handler)
        if handed is not None and not handed.done():
            concurrent.futures.wait([handed], timeout=HANDED_WAIT)
            return
        self._handed[handler] = self._executor.submit(handler)
        for task in [task for task in self._handed if task.done()]:
            del self._handed[task]
            task.result()  # a callback's exception, as MultiThreadedExecutor raises it
