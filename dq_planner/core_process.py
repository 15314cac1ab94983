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
one is forked at once (milliseconds: the server is warm). This module imports no ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import itertools
from multiprocessing.connection import Connection
import threading
import time
import traceback
from typing import Any, TYPE_CHECKING

from dq_planner.cartesian import CartesianResult, plan_cartesian_path
from dq_planner.collision import CollisionScene, Contact, RobotGeometry
from dq_planner.config import CollisionConfig, IkConfig, PlannerConfig, TimingConfig
from dq_planner.errors import DqPlannerError
from dq_planner.ik import IkResult, solve_ik
from dq_planner.joint_space import rrt_connect
from dq_planner.motion import Motion, plan_motion
from dq_planner.planner import Avoidance, plan_to_pose, PlanResult, PlanStatus
from dq_planner.robot import RobotChain
from dq_planner.scene import PlanningScene
from dq_planner.timing import time_parametrize, TimedTrajectory
import numpy as np

if TYPE_CHECKING:  # the server imports this module
    from dq_planner.core_server import Child, CoreServer


# How often a waiting caller polls its stop condition [s].
POLL_PERIOD = 0.005
# How often a planning child looks for a cancel message [s].
CANCEL_CHECK_PERIOD = 0.005
# How often a planning child reports its progress at most [s].
PROGRESS_PERIOD = 0.05
# Time for a forked child to say it is ready [s] (it is warm: milliseconds, unless the
# machine is overloaded).
READY_TIMEOUT = 30.0
# Time a call may take beyond its budget (pickling, timing a plan) before the child is
# taken as stuck: the call fails, the child is killed and a new one starts at once [s].
ANSWER_MARGIN = 0.5


class CoreProcessError(DqPlannerError):
    """The child process failed (did not start, died, or did not answer in time)."""


class InternalError(DqPlannerError):
    """An unexpected exception in the child (a bug); ``details`` is its traceback."""

    def __init__(self, error: BaseException) -> None:
        self.details = ''.join(traceback.format_exception(error))
        super().__init__(f'internal error: {error!r}')


@dataclass(frozen=True)
class Obstacles:
    """What a call keeps clear of: a planning scene and the collision settings."""

    scene: PlanningScene
    config: CollisionConfig


@dataclass
class TimedPlan:
    """A plan, the motion it is (:mod:`dq_planner.motion`) and its time parametrization.

    ``trajectory`` is None when planning failed.
    """

    result: PlanResult
    trajectory: TimedTrajectory | None
    motion: Motion = Motion.SCREW
    goal_contact: Contact | None = None


@dataclass
class TimedCartesianPath:
    """A Cartesian path and, when it has a path, its time parametrization."""

    result: CartesianResult
    trajectory: TimedTrajectory | None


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
                     on_progress: Callable[[float], None] | None = None) -> TimedPlan:
        """Plan to ``goal`` within ``budget`` [s]; time the path when planning succeeds.

        The plan is :func:`dq_planner.motion.plan_motion`'s. ``should_stop`` is polled by
        the calling thread; once it returns True the plan is cancelled (status CANCELLED),
        as when the budget runs out. ``avoid``: keep clear
        of this scene. ``ik``: the IK settings of the joint-space fallback.
        ``on_progress`` is called by the calling thread with the screw loop's progress, at
        most every PROGRESS_PERIOD.
        """
        args = (q_start, goal, config, budget, timing, accelerations, avoid, ik or IkConfig())
        return self._call('plan', args, budget, should_stop, on_progress)

    def plan_cartesian_path(self, q_start: np.ndarray, waypoints: list[np.ndarray],
                            config: PlannerConfig, budget: float, timing: TimingConfig,
                            accelerations: np.ndarray,
                            avoid: Obstacles | None = None) -> TimedCartesianPath:
        """Follow the waypoints within ``budget`` [s]; time whatever path was achieved.

        ``avoid``: the path stops before its first collision with this scene.
        """
        args = (q_start, waypoints, config, budget, timing, accelerations, avoid)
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
        with self._lock:
            if self._child is not None and self._child.ended():
                self._stop_child()  # died since the last call: fork afresh
            self._await_ready()
            number = next(self._calls)
            try:
                self._child.connection.send((number, function, args))
            except OSError as error:
                self._replace_child()
                raise CoreProcessError(f'{self.name} process is gone: {error}') from None
            ok, payload = self._receive(number, budget + ANSWER_MARGIN, should_stop,
                                        on_progress)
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
        cancelled = False
        while True:
            try:
                if connection.poll(POLL_PERIOD):
                    answered, ok, payload = connection.recv()
                    if answered == 'progress':
                        if ok == number and on_progress is not None:
                            on_progress(payload)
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
                raise CoreProcessError(f'{self.name} process {how}; a new one is '
                                       f'starting') from None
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


# -- the child side -------------------------------------------------------------------
class _Inbox:
    """The child's end of the socket: calls in, answers out, cancels looked for."""

    def __init__(self, connection: Connection) -> None:
        self.connection = connection
        self.current = 0  # number of the call being served
        self.cancelled = False
        self.closing = False
        self._next_check = 0.0
        self._next_report = 0.0

    def report(self, value: float) -> None:
        """Send the progress of the call being served, at most every PROGRESS_PERIOD."""
        now = time.monotonic()
        if now >= self._next_report:
            self._next_report = now + PROGRESS_PERIOD
            self.connection.send(('progress', self.current, float(value)))

    def should_stop(self) -> bool:
        """Return whether the call being served was cancelled (polled by the loops)."""
        now = time.monotonic()
        if not self.cancelled and now >= self._next_check:
            self._next_check = now + CANCEL_CHECK_PERIOD
            while self.connection.poll(0):
                message = self.connection.recv()
                if message is None:
                    self.closing = self.cancelled = True
                elif message == ('cancel', self.current):
                    self.cancelled = True
        return self.cancelled


class Robot:
    """The child's robot: its chain, and its collision geometry in the latest scene."""

    def __init__(self, chain: RobotChain, geometry: RobotGeometry | None) -> None:
        self.chain, self.geometry = chain, geometry
        self._scene: tuple[PlanningScene, CollisionScene] | None = None

    def avoidance(self, avoid: Obstacles | None) -> Avoidance | None:
        """Return the avoidance for a call (the scene's geometry built once per scene)."""
        if avoid is None or self.geometry is None:
            return None
        if self._scene is None or self._scene[0] != avoid.scene:
            self._scene = avoid.scene, self.geometry.scene(avoid.scene)
        return Avoidance(self._scene[1], avoid.config)


def serve(connection: Connection, robot: Robot) -> None:
    """Say ready, then serve calls until the socket closes or None comes (a forked child)."""
    try:
        connection.send((0, True, None))
    except OSError:  # the parent closed before this child was ready
        return
    inbox = _Inbox(connection)
    while not inbox.closing:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        if message[0] == 'cancel':
            continue  # for a call already answered
        inbox.current, function, args = message
        inbox.cancelled = False
        try:
            answer = (True, _FUNCTIONS[function](robot, inbox, *args))
        except DqPlannerError as error:
            answer = (False, error)
        except Exception as error:  # a bug: report it with its traceback, keep serving
            answer = (False, InternalError(error))
        try:
            connection.send((inbox.current, *answer))
        except OSError:
            return


def _or_after(stopped: Callable[[], bool], budget: float) -> Callable[[], bool]:
    """Return a stop condition: ``stopped()``, or ``budget`` seconds [s] passed from now."""
    deadline = time.monotonic() + budget
    return lambda: stopped() or time.monotonic() > deadline


def _ik(robot: Robot, inbox: _Inbox, target: np.ndarray, seed: np.ndarray,
        config: IkConfig, avoid: Obstacles | None) -> IkResult:
    return solve_ik(robot.chain, target, seed, config=config, avoidance=robot.avoidance(avoid))


def _plan(robot: Robot, inbox: _Inbox, q_start: np.ndarray,
          goal: np.ndarray, config: PlannerConfig, budget: float, timing: TimingConfig,
          accelerations: np.ndarray, avoid: Obstacles | None, ik: IkConfig) -> TimedPlan:
    chain = robot.chain
    planned = plan_motion(chain, q_start, goal, config, _or_after(inbox.should_stop, budget),
                          robot.avoidance(avoid), ik, time.perf_counter() + budget, inbox.report)
    result = planned.result
    trajectory = None
    if result.success and inbox.should_stop():  # cancelled while planning: do not time it
        result = replace(result, success=False, status=PlanStatus.CANCELLED,
                         message='cancelled before timing')
    if result.success:
        trajectory = time_parametrize(result.path, chain.velocity_limits, accelerations, timing,
                                      (chain.lower, chain.upper))
    return TimedPlan(result, trajectory, planned.motion, planned.goal_contact)


def _cartesian(robot: Robot, inbox: _Inbox, q_start: np.ndarray,
               waypoints: list[np.ndarray], config: PlannerConfig, budget: float,
               timing: TimingConfig, accelerations: np.ndarray,
               avoid: Obstacles | None) -> TimedCartesianPath:
    chain = robot.chain
    result = plan_cartesian_path(chain, q_start, waypoints, config,
                                 should_stop=_or_after(inbox.should_stop, budget),
                                 avoidance=robot.avoidance(avoid))
    trajectory = None
    if len(result.plan.path) > 1:
        trajectory = time_parametrize(result.plan.path, chain.velocity_limits, accelerations,
                                      timing, (chain.lower, chain.upper), stop_at_corners=True)
    return TimedCartesianPath(result, trajectory)


_FUNCTIONS = {'ik': _ik, 'plan': _plan, 'cartesian': _cartesian}


def warm_up(robot: Robot, plans: bool) -> None:
    """Run IK (and a plan and its timing) once, so that the first call meets its budget.

    With collision geometry, in the empty scene and with its queries, and through the IK's
    random restarts: the first call of each in a process costs milliseconds (seen as a
    first compute_ik out of time).
    """
    chain = robot.chain
    q = chain.center
    goal = chain.forward_kinematics(q)
    goal[:3, 3] += 0.01
    avoidance = robot.avoidance(Obstacles(PlanningScene(), CollisionConfig()))
    if avoidance is not None:
        avoidance.scene.closest(q)
        avoidance.scene.damper_rows(q, CollisionConfig(influence_distance=1.0))
    solve_ik(chain, goal, q, timeout=0.05, avoidance=avoidance)
    far = goal.copy()
    far[:3, 3] += 100.0  # out of reach: runs the random restarts (their first costs ms)
    solve_ik(chain, far, q, timeout=0.02, avoidance=avoidance)
    if plans:
        plan = plan_to_pose(chain, q, goal, avoidance=avoidance)
        if avoidance is not None:  # OMPL's import and first plan cost a large part of a second
            rrt_connect(chain, q, chain.clip(q + 0.1), avoidance, 1.0, None)
        time_parametrize(plan.path, chain.velocity_limits, np.ones(chain.dof))
