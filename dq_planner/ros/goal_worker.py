# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The goal_pose worker: the newest goal is planned, a newer one pre-empts it.

One thread plans goals one at a time. Each goal gets a serial; a plan whose goal is no
longer the newest is cancelled at every stage (the core stops between the plan and its
timing, the pipeline before the contract check) and never published: the serial is
compared, under the lock that newer goals take, right before publishing. The thread is
unkillable by design: whatever a goal raises, also in the code that reports it, is
written to stderr and the next goal is served.
"""

from __future__ import annotations

from collections.abc import Callable
import sys
import threading
import traceback

from dq_planner.ros.pipeline import CheckedPlan, report_failure, RequestError
from dq_planner_interfaces.msg import PlannerErrorCode
from geometry_msgs.msg import PoseStamped


# Longest wait for a goal before the worker looks whether it should stop [s].
WAKE_PERIOD = 0.1

# Plans a goal (``superseded()`` polled while planning); raises RequestError when refused.
PlanGoal = Callable[[PoseStamped, Callable[[], bool]], CheckedPlan]


class GoalWorker:
    """Plans the newest goal_pose in a thread of its own and publishes the plan."""

    def __init__(self, plan: PlanGoal, publish: Callable[[CheckedPlan], None], logger,
                 stopping: threading.Event) -> None:
        """Start the thread; ``publish`` is called under the worker's lock (never stale)."""
        self._plan, self._publish, self._log, self._stopping = plan, publish, logger, stopping
        self._lock = threading.Lock()
        self._pending: PoseStamped | None = None
        self._serial = 0
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name='goal_worker', daemon=True)
        self._thread.start()

    def submit(self, goal: PoseStamped) -> None:
        """Make ``goal`` the newest goal (the one being planned is pre-empted)."""
        with self._lock:
            self._pending = goal
            self._serial += 1
        self._wake.set()

    def join(self, timeout: float) -> None:
        """Wait for the thread to end once ``stopping`` is set (a plan in progress stops)."""
        self._wake.set()
        self._thread.join(timeout)

    def _run(self) -> None:
        while not self._stopping.is_set():
            try:
                self._next()
            except BaseException:  # the worker must outlive anything a goal does
                try:
                    traceback.print_exc(file=sys.stderr)
                except BaseException:
                    pass

    def _next(self) -> None:
        if not self._wake.wait(timeout=WAKE_PERIOD):
            return
        self._wake.clear()
        with self._lock:
            goal, serial, self._pending = self._pending, self._serial, None
        if goal is None:
            return
        try:
            self._serve(goal, serial)
            return
        except Exception as error:  # the node's own failures are logged as errors here
            code, message = report_failure(self._log, 'goal_pose', error)
        # One call site per severity: rclpy refuses a second severity at the same line.
        if code == PlannerErrorCode.PREEMPTED:
            self._log.info(f'goal_pose not executed: {message}')
        else:  # a client's bad goal is its own to fix: a warning, not an error
            self._log.warning(f'goal_pose not executed: {message}')

    def _serve(self, goal: PoseStamped, serial: int) -> None:
        def superseded() -> bool:
            return self._serial != serial or self._stopping.is_set()

        plan = self._plan(goal, superseded)
        with self._lock:  # a newer goal waits here, so it cannot slip in before publishing
            if superseded():
                raise RequestError(PlannerErrorCode.PREEMPTED, 'superseded by a newer goal')
            self._publish(plan)
