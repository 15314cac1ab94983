# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The core process's own side: the calls it serves, its warm-up, and what it answers.

A core process (forked by :mod:`dq_planner.core_server`) holds a :class:`Robot` and runs
:func:`serve` on its socket: calls in (pickled), answers out, a cancel message looked for
every CANCEL_CHECK_PERIOD, progress sent at most every PROGRESS_PERIOD. What it answers
(:class:`TimedPlan`, :class:`TimedCartesianPath`, :class:`InternalError`) is defined here,
so that the parent (:mod:`dq_planner.core_process`) and the server share one definition.
This module imports no ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
import time
import traceback

from dq_planner.cartesian import CartesianResult, plan_cartesian_path
from dq_planner.clear_timing import time_clear_of
from dq_planner.collision import CollisionScene, Contact, RobotGeometry
from dq_planner.config import CollisionConfig, IkConfig, PlannerConfig, TimingConfig
from dq_planner.errors import DqPlannerError
from dq_planner.ik import IkResult, solve_ik
from dq_planner.motion import Motion, plan_motion
from dq_planner.planner import Avoidance, plan_to_pose, PlanResult, PlanStatus
from dq_planner.robot import RobotChain
from dq_planner.scene import PlanningScene
from dq_planner.timing import time_parametrize, TimedTrajectory
from dq_planner.trajectory_contract import check_trajectory, Limits, UnsafeTrajectoryError
import numpy as np


# How often a planning child looks for a cancel message [s].
CANCEL_CHECK_PERIOD = 0.005
# How often a planning child reports its progress at most [s].
PROGRESS_PERIOD = 0.05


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
    refused: str = ''  # why the path was not timed ('' when it was, or has one point)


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

    def timing(self, points: int) -> None:
        """Tell the parent that this call now times a path of ``points`` points.

        TOPP-RA's time is not bounded by the request's budget (a 2 650-point path took up
        to 3.2 s): the parent then gives the call TIMING_ALLOWANCE more before it takes the
        child as stuck.
        """
        self.connection.send(('timing', self.current, points))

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
            connection.send(('started', inbox.current, None))
        except OSError:
            return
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
          accelerations: np.ndarray, avoid: Obstacles | None, ik: IkConfig,
          limits: Limits | None, max_points: int | None) -> TimedPlan:
    chain = robot.chain
    avoidance = robot.avoidance(avoid)
    timed: dict[int, TimedTrajectory] = {}

    def time_path(path: np.ndarray) -> TimedTrajectory:
        if id(path) not in timed:
            inbox.timing(len(path))
            timed[id(path)] = _timed(chain, path, timing, accelerations, avoidance,
                                     should_stop=inbox.should_stop)
        return timed[id(path)]

    def breaks_contract(result: PlanResult) -> str | None:
        """Why the screw's timed trajectory breaks the contract (None: it does not).

        Its clearance is kept by the timing (or refused there); the limits are checked.
        """
        if (reason := _too_many(result.path, max_points)):
            return reason  # refused before the timing that would cost seconds
        try:
            trajectory = time_path(result.path)
            check_trajectory(chain.joint_names, trajectory.times, trajectory.positions,
                             trajectory.velocities, np.zeros((len(trajectory.times), 0)),
                             limits)
        except UnsafeTrajectoryError as error:
            return str(error)
        return None

    planned = plan_motion(chain, q_start, goal, config, _or_after(inbox.should_stop, budget),
                          avoidance, ik, time.perf_counter() + budget, inbox.report,
                          None if limits is None else breaks_contract)
    result = planned.result
    if result.success and (reason := _too_many(result.path, max_points)):
        result = replace(result, success=False, message=reason)
    trajectory = None
    if result.success and inbox.should_stop():  # cancelled while planning: do not time it
        result = replace(result, success=False, status=PlanStatus.CANCELLED,
                         message='cancelled before timing')
    if result.success:
        try:
            trajectory = time_path(result.path)
        except UnsafeTrajectoryError as error:
            result = replace(result, success=False, status=PlanStatus.STALLED,
                             message=f'{error}; {result.message}')
    return TimedPlan(result, trajectory, planned.motion, planned.goal_contact)


def _timed(chain: RobotChain, path: np.ndarray, timing: TimingConfig,
           accelerations: np.ndarray, avoidance: Avoidance | None,
           stop_at_corners: bool = False,
           should_stop: Callable[[], bool] = lambda: False) -> TimedTrajectory:
    """Return the path timed within the limits, its cubic kept clear of ``avoidance``.

    ``should_stop``: the call was cancelled (the clearance's retiming then stops).
    """
    limits = (chain.lower, chain.upper)
    if avoidance is None:
        return time_parametrize(path, chain.velocity_limits, accelerations, timing, limits,
                                stop_at_corners)
    return time_clear_of(path, chain.velocity_limits, accelerations, timing, limits,
                         avoidance.scene, avoidance.config.trajectory_clearance,
                         stop_at_corners, should_stop)


def _cartesian(robot: Robot, inbox: _Inbox, q_start: np.ndarray,
               waypoints: list[np.ndarray], config: PlannerConfig, budget: float,
               timing: TimingConfig, accelerations: np.ndarray,
               avoid: Obstacles | None, max_points: int | None) -> TimedCartesianPath:
    chain = robot.chain
    avoidance = robot.avoidance(avoid)
    result = plan_cartesian_path(chain, q_start, waypoints, config,
                                 should_stop=_or_after(inbox.should_stop, budget),
                                 avoidance=avoidance)
    if (reason := _too_many(result.plan.path, max_points)):
        return TimedCartesianPath(result, None, reason)
    trajectory = None
    if len(result.plan.path) > 1:
        inbox.timing(len(result.plan.path))
        try:
            trajectory = _timed(chain, result.plan.path, timing, accelerations, avoidance,
                                stop_at_corners=True, should_stop=inbox.should_stop)
        except UnsafeTrajectoryError as error:
            return TimedCartesianPath(result, None, str(error))
    return TimedCartesianPath(result, trajectory)


def _too_many(path: np.ndarray, most: int | None) -> str | None:
    """Why a path has too many points to be timed (None: it has not)."""
    if most is not None and len(path) > most:
        return (f'the plan has {len(path)} points, more than node.max_trajectory_points = '
                f'{most}')
    return None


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
        time_parametrize(plan.path, chain.velocity_limits, np.ones(chain.dof))
