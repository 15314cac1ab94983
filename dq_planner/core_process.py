# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The core (IK, planning, timing) run in a child process, one call at a time.

Python runs one thread at a time (the GIL). In the ROS node the executor runs Python for
every joint_states message and every request; a plan computed in a thread of the node's
process slowed down 4-6x under a 50-250 Hz joint-state stream, and a newer goal could not
pre-empt it until the planning thread let go of the interpreter. A :class:`CoreProcess`
is a child forked by the warm :class:`~dq_planner.core_server.CoreServer`, holding the
robot with its own interpreter; the caller waits on a socket, which takes no interpreter
time.

Calls and answers are pickled over a socket pair; a caller that wants a plan to stop
sends a cancel message, which the child looks for every CANCEL_CHECK_PERIOD. The child
ignores SIGINT (a Ctrl-C in a terminal reaches the whole process group; the parent decides
when to stop) and exits when the socket closes, so it never outlives the parent. A call
that does not come back within its budget and ANSWER_MARGIN kills the child, and a new
one is forked at once (milliseconds: the server is warm). A child that ends before it says
it started a call (it died idle, and nobody noticed yet) is replaced and the call sent to
the new one, once. This module imports no ROS.
"""

from __future__ import annotations

from collections.abc import Callable
import itertools
import threading
import time
from typing import Any

from dq_planner.config import IkConfig, PlannerConfig, TimingConfig
from dq_planner.core_child import Obstacles, TimedCartesianPath, TimedPlan
from dq_planner.core_server import Child, CoreProcessError, CoreServer
from dq_planner.ik import IkResult
from dq_planner.trajectory_contract import Limits
import numpy as np


# How often a waiting caller polls its stop condition [s].
POLL_PERIOD = 0.005
# Time for a forked child to say it is ready [s] (it is warm: milliseconds, unless the
# machine is overloaded).
READY_TIMEOUT = 30.0
# Time a call may take beyond its budget (pickling, timing a plan) before the child is
# taken as stuck: the call fails, the child is killed and a new one starts at once [s].
ANSWER_MARGIN = 0.5
# Time a call may take from the moment its child says it starts timing a path [s]: the
# child is alive then, and TOPP-RA's time is not bounded by the budget.
TIMING_ALLOWANCE = 10.0


class _NotStarted(CoreProcessError):
    """The child ended before it said it started the call: the call may go to another."""


class CoreProcess:
    """A child process serving IK, planning and timing for one robot, a call at a time.

    Thread-safe: concurrent callers are served one after the other, in lock order.
    """

    def __init__(self, server: CoreServer, name: str) -> None:
        """Fork a child of ``server`` (which holds the robot); ``name`` names it in errors."""
        self._server, self.name = server, name
        self._calls = itertools.count(1)
        self._lock = threading.Lock()
        self._child: Child | None = None
        self._ready = False
        with self._lock:
            self._launch()

    # -- the calls --------------------------------------------------------------------
    def solve_ik(self, target: np.ndarray, seed: np.ndarray, config: IkConfig,
                 avoid: Obstacles | None = None) -> IkResult:
        """Return :func:`dq_planner.solve_ik` of the target (4x4, base frame).

        ``avoid``: reject solutions in collision with this scene.
        """
        return self._call('ik', (target, seed, config, avoid), config.timeout)

    def plan_to_pose(self, q_start: np.ndarray, goal: np.ndarray, config: PlannerConfig,
                     budget: float, timing: TimingConfig, accelerations: np.ndarray,
                     should_stop: Callable[[], bool] | None = None,
                     avoid: Obstacles | None = None, ik: IkConfig | None = None,
                     on_progress: Callable[[float], None] | None = None,
                     limits: Limits | None = None, max_points: int | None = None) -> TimedPlan:
        """Plan to ``goal`` within ``budget`` [s]; time the path when planning succeeds.

        The plan is :func:`dq_planner.motion.plan_motion`'s. ``should_stop`` is polled by
        the calling thread; once it returns True the plan is cancelled (status CANCELLED),
        as when the budget runs out. ``avoid``: keep clear
        of this scene. ``ik``: the IK settings of the joint-space fallback.
        ``on_progress`` is called by the calling thread with the screw loop's progress, at
        most every PROGRESS_PERIOD. ``limits``: a screw whose timed trajectory breaks the
        trajectory contract against them (and ``avoid``'s scene) is not taken: the
        joint-space fallback is tried instead, as for a screw of more than ``max_points``
        points (a plan of more is refused before it is timed).
        """
        args = (q_start, goal, config, budget, timing, accelerations, avoid, ik or IkConfig(),
                limits, max_points)
        return self._call('plan', args, budget, should_stop, on_progress)

    def plan_cartesian_path(self, q_start: np.ndarray, waypoints: list[np.ndarray],
                            config: PlannerConfig, budget: float, timing: TimingConfig,
                            accelerations: np.ndarray,
                            avoid: Obstacles | None = None,
                            max_points: int | None = None) -> TimedCartesianPath:
        """Follow the waypoints within ``budget`` [s]; time whatever path was achieved.

        ``avoid``: the path stops before its first collision with this scene. A path of
        more than ``max_points`` is not timed (``refused`` says why).
        """
        args = (q_start, waypoints, config, budget, timing, accelerations, avoid, max_points)
        return self._call('cartesian', args, budget)

    def wait_ready(self) -> None:
        """Wait until the child answers; raises CoreProcessError if it does not."""
        with self._lock:
            self._await_ready()

    def close(self) -> None:
        """Ask the child to exit and wait for it briefly; kill it if it does not."""
        with self._lock:
            self._stop_child()

    @property
    def pid(self) -> int | None:
        """The child's process id, None when no child runs."""
        return None if self._child is None else self._child.pid

    # -- the parent side --------------------------------------------------------------
    def _launch(self) -> None:
        self._child = self._server.spawn(self.name)
        self._ready = False

    def _await_ready(self) -> None:
        if self._child is None:
            self._launch()
        if self._ready:
            return
        ok, payload = self._receive(0, READY_TIMEOUT, None)
        if not ok:
            self._stop_child()
            raise CoreProcessError(f'{self.name} process did not start: {payload}')
        self._ready = True

    def _call(self, function: str, args: tuple, budget: float,
              should_stop: Callable[[], bool] | None = None,
              on_progress: Callable[[float], None] | None = None) -> Any:
        """Return the child's answer to the call.

        A child found dead before it started the call is replaced and the call sent
        again, once; a child that dies in a call fails it.
        """
        with self._lock:
            for attempt in (1, 2):
                if self._child is not None and self._child.ended():
                    self._stop_child()  # died since the last call: fork afresh
                self._await_ready()
                number = next(self._calls)
                try:
                    self._child.connection.send((number, function, args))
                    ok, payload = self._receive(number, budget + ANSWER_MARGIN, should_stop,
                                                on_progress)
                    break
                except _NotStarted as error:
                    if attempt == 2:
                        raise CoreProcessError(str(error)) from None
                except OSError as error:  # the send: the child's end is closed
                    self._replace_child()
                    if attempt == 2:
                        raise CoreProcessError(f'{self.name} process is gone: {error}') from None
        if not ok:
            raise payload  # the child's error, with its type and fields
        return payload

    def _receive(self, number: int, limit: float, should_stop: Callable[[], bool] | None,
                 on_progress: Callable[[float], None] | None = None) -> tuple[bool, Any]:
        """Wait up to ``limit`` [s] for the answer to call ``number``.

        A child that dies or does not answer in time is replaced at once (the new one is
        forked while the failure goes back to the caller).
        """
        deadline = time.monotonic() + limit
        connection = self._child.connection
        cancelled = started = False
        while True:
            try:
                if connection.poll(POLL_PERIOD):
                    answered, ok, payload = connection.recv()
                    if answered == 'started':
                        started = started or ok == number
                        continue
                    if answered == 'progress':
                        if ok == number and on_progress is not None:
                            on_progress(payload)
                        continue
                    if answered == 'timing':  # alive, and timing: not bound by the budget
                        if ok == number:
                            deadline = max(deadline, time.monotonic() + TIMING_ALLOWANCE)
                        continue
                    if answered == number:
                        return ok, payload
                    continue  # the late answer to a call that was given up on
                if not cancelled and should_stop is not None and should_stop():
                    connection.send(('cancel', number))
                    cancelled = True
            except (EOFError, OSError):
                how = self._server.ending(self._child.pid)
                self._replace_child()
                kind = CoreProcessError if started else _NotStarted
                raise kind(f'{self.name} process {how}; a new one is starting') from None
            if time.monotonic() > deadline:
                self._replace_child(kill=True)
                raise CoreProcessError(f'{self.name} process did not answer within {limit:.3g} s '
                                       f'(stopped, or the machine overloaded); it was killed '
                                       f'and a new one is starting')

    def _replace_child(self, kill: bool = False) -> None:
        """Stop the child (``kill``: at once, with SIGKILL) and fork a new one."""
        if kill and self._child is not None:
            self._child.kill()
        self._stop_child()
        self._launch()

    def _stop_child(self) -> None:
        child, self._child = self._child, None
        self._ready = False
        if child is not None:
            child.stop()
