# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The planning pipeline: the straight screw, then joint space, then the screw bent around.

1. The straight screw from the start pose to the goal (:func:`~dq_planner.planner.plan_to_pose`),
   blind to collisions, kept when its path keeps the planning distance: a ``SCREW`` motion.
2. Otherwise, with ``planner.fallback = 'joint'``: a collision-free IK solution for the goal
   closest to the start, then a joint-space motion to it (straight when clear, else
   RRTConnect, compiled, :mod:`dq_planner.joint_space`): a ``JOINT`` motion. A goal whose every IK
   solution found collides reports the closest pair; with collision checking and the
   fallback on, that is looked for first (FALLBACK_IK_TIMEOUT), before the screw.
3. Where the straight screw came too close to an obstacle and step 2 found nothing (or with
   ``planner.fallback = 'none'``, in its place): the screw loop with the collision dampers,
   ``SCREW_DETOUR`` where they steered it around an obstacle. In the collision and
   cluttered benchmarks' scenes step 2 answered in a median 2-11 ms where the damped loop
   took 19-35 ms (54-64 ms where it did not get around), so the detour comes last.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import enum
import time

from dq_planner.collision import Contact
from dq_planner.config import IkConfig, PlannerConfig
from dq_planner.differential import pose_error
from dq_planner.dual_quaternion import DualQuaternion, gammas_from_poses, StackedPoses
from dq_planner.ik import solve_ik
from dq_planner.joint_space import densify, joint_motion, MAX_JOINT_STEP, path_is_clear, shortcut
from dq_planner.planner import as_goal, Avoidance, plan_to_pose, PlanResult, PlanStatus
from dq_planner.robot import RobotChain
from dq_planner.sclerp import distance_from_screw
import numpy as np


# IK budget of the fallback [s]: the closest of the solutions found in it (or of the first
# FALLBACK_BRANCHES distinct ones) is the target.
FALLBACK_IK_TIMEOUT = 0.05
# Budget of the joint-space planner when the caller gives no deadline [s].
DEFAULT_BUDGET = 1.0
# IK solutions (branches of the arm) the joint-space planner may aim for [-].
FALLBACK_BRANCHES = 8
# Share of the budget the screw may take when a joint-space fallback may follow [-].
SCREW_SHARE = 0.5
# Share of the remaining budget the joint-space planner may take when the damped screw may
# follow it [-].
JOINT_SHARE = 0.5


class Motion(enum.Enum):
    """Which motion a plan is (dq_planner_interfaces/Motion's constants)."""

    SCREW = 0
    SCREW_DETOUR = 1
    JOINT = 2


@dataclass
class MotionPlan:
    """A plan and the motion it is.

    Attributes:
        result: the path planned, its tip poses, errors and message (the screw's, or the
            joint motion's when the screw could not be completed).
        motion: SCREW, SCREW_DETOUR or JOINT.
        screw: the screw attempt when the result is a joint motion (else None).
        goal_contact: when every IK solution found for the goal collides, the closest pair
            of the first one (found from the start).
    """

    result: PlanResult
    motion: Motion
    screw: PlanResult | None = None
    goal_contact: Contact | None = None


def plan_motion(chain: RobotChain, q_start: np.ndarray, goal: np.ndarray | DualQuaternion,
                config: PlannerConfig | None = None,
                should_stop: Callable[[], bool] | None = None,
                avoidance: Avoidance | None = None, ik: IkConfig | None = None,
                deadline: float | None = None,
                on_progress: Callable[[float], None] | None = None,
                refuse_screw: Callable[[PlanResult], str | None] | None = None) -> MotionPlan:
    """Plan from ``q_start`` to the tip pose ``goal`` (base frame): the screw, else joints.

    Args:
        chain: the robot.
        q_start: start joint coordinates (dof,), within the limits.
        goal: tip goal, a 4x4 pose or a unit dual quaternion.
        config: the loop's settings; with ``config.fallback`` 'none' the damped screw
            takes the place of step 2.
        should_stop: polled throughout; True cancels (no fallback after a cancel).
        avoidance: the scene to keep clear of.
        ik: the IK settings of the fallback (its timeout is FALLBACK_IK_TIMEOUT).
        deadline: ``time.perf_counter()`` by which the joint-space planner must end.
        on_progress: the screw loop's progress (:func:`~dq_planner.planner.plan_to_pose`).
        refuse_screw: given a completed screw, the reason not to take it (for example its
            timed trajectory breaks the trajectory contract), or None to take it; a
            refused screw falls back as one that failed.
    """
    config = config or PlannerConfig()
    target = as_goal(goal)
    settings = replace(ik or IkConfig(), mode='distance', timeout=FALLBACK_IK_TIMEOUT)

    def stopped() -> bool:
        return should_stop is not None and should_stop()

    if avoidance is not None:
        avoidance = avoidance.at_start(chain.check_configuration(q_start, field='q_start'))
    if avoidance is not None and config.fallback == 'joint':
        # A goal whose IK solutions all collide is found out before the screw spends its
        # share of the budget (about 1 s) on it: the first collision-free one ends this.
        probe = solve_ik(chain, target, q_start, config=replace(settings, mode='speed'),
                         avoidance=avoidance, should_stop=stopped)
        if not probe.success and probe.contact is not None and not stopped():
            return MotionPlan(_goal_in_collision(chain, q_start, target, probe.contact,
                                                 avoidance.keep),
                              Motion.SCREW, goal_contact=probe.contact)
    screw_end = None
    if deadline is not None and config.fallback == 'joint':
        # A screw that stalls late must leave the joint-space planner its share.
        screw_end = time.perf_counter() + SCREW_SHARE * (deadline - time.perf_counter())

    def screw_stop() -> bool:
        return (screw_end is not None and time.perf_counter() > screw_end) or stopped()

    progress = _monotone(on_progress)
    closer = False  # the straight screw stopped at a point closer than the planning distance

    def keep_clear(q: np.ndarray) -> bool:
        # A point of the path that is not clear fails path_is_clear below: stop there.
        nonlocal closer
        closer = not avoidance.scene.is_clear(q, avoidance.keep)
        return not closer

    screw = _out_of_share(plan_to_pose(chain, q_start, target, config, screw_stop, None,
                                       progress, None if avoidance is None else keep_clear),
                          stopped)
    blocked = closer or (screw.success and avoidance is not None
                         and not path_is_clear(avoidance, screw.path))
    if blocked:
        screw.success, screw.status = False, PlanStatus.STALLED
        screw.message = ('the straight screw comes closer than the planning distance to an '
                         'obstacle; ' + (f'stopped there after {screw.iterations} iterations'
                                         if closer else screw.message))
    complete = screw.success  # only refuse_screw can fail it now
    screw = _unless_refused(screw, refuse_screw)
    if screw.success or stopped():
        return MotionPlan(screw, Motion.SCREW)
    if config.fallback == 'none':
        if avoidance is None or complete:  # the damped loop would follow the same screw
            return MotionPlan(screw, Motion.SCREW)
        return _detour(chain, q_start, target, config, stopped, avoidance, progress,
                       refuse_screw)
    joint_deadline = deadline
    if blocked and deadline is not None:  # the detour may follow: it keeps its share
        joint_deadline = time.perf_counter() + JOINT_SHARE * (deadline - time.perf_counter())
    joint, why, contact = _joint(chain, q_start, target, settings, avoidance, joint_deadline,
                                 stopped, screw)
    if joint is not None:
        return joint
    if blocked and not stopped():
        detour = _detour(chain, q_start, target, config, stopped, avoidance, progress,
                         refuse_screw)
        if detour.result.success:
            return detour
        screw = detour.result
    screw.message += f'; no joint-space fallback: {why}'
    return MotionPlan(screw, Motion.SCREW, goal_contact=contact)


def _tip_poses(chain: RobotChain, path: np.ndarray, target: DualQuaternion
               ) -> tuple[StackedPoses, float]:
    """Return a joint path's tip poses (base frame) and their distance [m] from the screw.

    The screw runs from the first pose to ``target``; the distance is the largest.
    """
    poses = StackedPoses(gammas_from_poses([chain.tip_pose(q) for q in path]))
    return poses, distance_from_screw(poses.gammas[:, :3], poses[0], target)


def _out_of_share(screw: PlanResult, stopped: Callable[[], bool]) -> PlanResult:
    """Return the screw, a cancel by its share of the budget (not the caller) a stall."""
    if screw.status is PlanStatus.CANCELLED and not stopped():
        screw.status = PlanStatus.STALLED
        screw.message = screw.message.replace('cancelled', 'out of its share of the budget', 1)
    return screw


def _unless_refused(screw: PlanResult,
                    refuse_screw: Callable[[PlanResult], str | None] | None) -> PlanResult:
    """Return the screw, failed when refuse_screw gives a reason not to take it."""
    if screw.success and refuse_screw is not None and (reason := refuse_screw(screw)):
        screw.success, screw.status = False, PlanStatus.STALLED
        screw.message = f'the timed screw was refused: {reason}; {screw.message}'
    return screw


def _joint(chain: RobotChain, q_start: np.ndarray, target: DualQuaternion,
           settings: IkConfig, avoidance: Avoidance | None, deadline: float | None,
           stopped: Callable[[], bool], screw: PlanResult
           ) -> tuple[MotionPlan | None, str, Contact | None]:
    """Return (the JOINT motion or None, why not, the IK's closest pair when none was clear).

    The IK's collision-free solutions, every branch with its whole-turn variants (the
    nearest solution may sit behind a folded elbow where another branch is in reach),
    nearest first; a straight joint motion or RRTConnect by ``deadline``.
    """
    solution = solve_ik(chain, target, q_start, config=settings, avoidance=avoidance,
                        max_solutions=FALLBACK_BRANCHES, should_stop=stopped)
    if not solution.success:
        return None, solution.message, solution.contact
    budget = DEFAULT_BUDGET if deadline is None else deadline - time.perf_counter()
    start = chain.clip(np.asarray(q_start, dtype=float))
    goals = np.vstack([chain.equivalent_configurations(q, start)
                       for q in solution.solutions[:FALLBACK_BRANCHES]])
    path, how = joint_motion(chain, start, goals, avoidance, budget, stopped)
    if path is None:
        return None, how, None
    poses, deviation = _tip_poses(chain, path, target)
    position_error, orientation_error = pose_error(poses[-1], target)
    result = PlanResult(
        True, PlanStatus.CONVERGED,
        f'reached the goal in joint space ({how}): position error '
        f'{position_error * 1e3:.3g} mm, orientation error '
        f'{orientation_error * 1e3:.3g} mrad; the screw was not completed: {screw.message}',
        path, poses, position_error, orientation_error, screw.iterations,
        screw.reanchors, np.linspace(0.0, 1.0, len(path)), deviation)
    return MotionPlan(result, Motion.JOINT, screw=screw), how, None


def _detour(chain: RobotChain, q_start: np.ndarray, target: DualQuaternion,
            config: PlannerConfig, stopped: Callable[[], bool], avoidance: Avoidance,
            progress: Callable[[float], None] | None,
            refuse_screw: Callable[[PlanResult], str | None] | None) -> MotionPlan:
    """Return the screw loop with the collision dampers: SCREW_DETOUR when they bent it.

    Its path is checked between its points (the dampers act at the points only) and a
    detour is shortcut in joint space (:func:`_shortcut_detour`).
    """
    screw = plan_to_pose(chain, q_start, target, config, stopped, avoidance, progress)
    if screw.success and not path_is_clear(avoidance, screw.path,
                                           avoidance.config.trajectory_clearance):
        # The loop keeps the clearance at its points; between two of them a step may still
        # cut a corner. A trajectory stopped at both ends of a segment runs along it.
        screw.success, screw.status = False, PlanStatus.STALLED
        screw.message = ('the screw path collides between two of its points (the dampers '
                         f'act at the points only); {screw.message}')
    if screw.success and screw.detours:
        screw = _shortcut_detour(chain, screw, target, avoidance, stopped)
    screw = _unless_refused(screw, refuse_screw)
    return MotionPlan(screw, Motion.SCREW_DETOUR if screw.success and screw.detours
                      else Motion.SCREW)


def _monotone(on_progress: Callable[[float], None] | None
              ) -> Callable[[float], None] | None:
    """Return on_progress reporting only progress beyond the best so far (or None)."""
    if on_progress is None:
        return None
    best = [-np.inf]

    def report(tau: float) -> None:
        if tau > best[0]:
            best[0] = tau
            on_progress(tau)
    return report


def _shortcut_detour(chain: RobotChain, screw: PlanResult, target: DualQuaternion,
                     avoidance: Avoidance, should_stop: Callable[[], bool]) -> PlanResult:
    """Return a detour with its path shortcut in joint space (:func:`shortcut`).

    The dampers bend the screw around an obstacle a step at a time; the timed bends made
    detours last 1.7-3x IK + RRTConnect's simplified path (bench/results/cluttered.md).
    The straight segments are densified as joint-space paths are; each point's progress
    is interpolated between the kept points' own.
    """
    kept = shortcut(avoidance, screw.path, should_stop)
    if len(kept) == len(screw.path):
        return screw
    corners = screw.path[kept]
    path = densify(corners)
    # Each densified point's position along its segment, as a fraction of the segment.
    counts = np.maximum(1, np.ceil(np.abs(np.diff(corners, axis=0)).max(axis=1)
                                   / MAX_JOINT_STEP)).astype(int)
    at = np.concatenate(([0.0], np.concatenate([i + np.arange(1, n + 1) / n
                                                for i, n in enumerate(counts)])))
    progress = np.interp(at, np.arange(len(kept)), screw.progress[kept])
    poses, deviation = _tip_poses(chain, path, target)
    message = (f'{screw.message}; the detour shortcut in joint space to {len(kept) - 1} '
               f'straight segments')
    return replace(screw, message=message, path=path, poses=poses, progress=progress,
                   screw_deviation=deviation)


def _goal_in_collision(chain: RobotChain, q_start: np.ndarray, target: DualQuaternion,
                       contact: Contact, keep: float) -> PlanResult:
    """Return the failed plan of a goal whose every IK solution found is closer than keep."""
    q = chain.clip(np.asarray(q_start, dtype=float))
    pose = chain.tip_pose(q)
    position_error, orientation_error = pose_error(pose, target)
    return PlanResult(
        False, PlanStatus.STALLED,
        f'the goal is in collision: every IK solution found in {FALLBACK_IK_TIMEOUT * 1e3:g} ms '
        f'collides or comes within the planning distance, {keep * 1e3:.3g} mm '
        f'({contact.describe()}); no motion was planned',
        q[None, :], [pose], position_error, orientation_error, 0, 0, np.zeros(1), 0.0, contact)
