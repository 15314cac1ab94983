# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""An action server that answers every goal it accepted, also when the node stops.

When the node stops, new goals are rejected and a goal in progress is aborted with a
result (the node keeps spinning until every goal in progress has answered,
:meth:`DrainingAction.drain`), so that no client waits for ever and nothing is published
through a destroyed action server. Cancels are accepted; the goal's work polls them.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from dq_planner.ros.pipeline import report_failure
from dq_planner_interfaces.msg import PlannerErrorCode
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node


class DrainingAction:
    """One action of a node; ``execute(handle)`` serves a goal and returns its result."""

    def __init__(self, node: Node, kind: type, name: str, execute: Callable,
                 stopping: threading.Event, callback_group) -> None:
        """Serve ``name`` of action type ``kind``; ``stopping`` set means abort and reject."""
        self._execute, self._stopping, self._name = execute, stopping, name
        self._logger = node.get_logger()
        self._active = 0
        self._idle = threading.Condition()
        self._server = ActionServer(
            node, kind, name, self._serve, goal_callback=self._on_goal_request,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=callback_group)

    def drain(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] until no goal is in progress; return whether none is.

        The executor must keep spinning meanwhile (results go out through it).
        """
        end = time.monotonic() + timeout
        with self._idle:
            while self._active:
                left = end - time.monotonic()
                if left <= 0.0:
                    return False
                self._idle.wait(left)
        return True

    def destroy(self) -> None:
        """Destroy the action server (after :meth:`drain`)."""
        self._server.destroy()

    def failed(self, handle, result, error: Exception):
        """End a goal that failed with ``error``: canceled if a cancel was asked, else aborted.

        The result gets the error code and the reason; returns it.
        """
        code, message = report_failure(self._logger, self._name, error)
        if self._stopping.is_set() and code == PlannerErrorCode.PREEMPTED:
            message = 'the node is shutting down'
        result.success, result.error_code.val, result.message = False, code, message
        if handle.is_cancel_requested:
            handle.canceled()
            return result
        self._logger.warning(f'{self._name} failed: {message}')
        handle.abort()
        return result

    def _on_goal_request(self, goal) -> GoalResponse:
        return GoalResponse.REJECT if self._stopping.is_set() else GoalResponse.ACCEPT

    def _serve(self, handle):
        with self._idle:
            self._active += 1
        try:
            return self._execute(handle)
        finally:
            with self._idle:
                self._active -= 1
                self._idle.notify_all()
