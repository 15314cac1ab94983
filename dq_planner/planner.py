# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The seed notes' planning loop (page 11): a joint path that moves the tip along a screw.

1. The goal pose as a unit dual quaternion A_f; the start pose A_0 by forward kinematics.
2. The next pose on the screw from A_0 to A_f: A_n = A_0 (A_0^-1 A_f)^tau, tau advanced by
   at most ``max_linear_step`` of tip travel and ``max_angular_step`` of rotation, and only
   while the tip keeps up with it.
3. ``theta += beta * B (gamma(A_n) - gamma(A_s))`` with ``B = J^T (J J^T)^-1 J2``, solved as a
   damped, box-bounded least-squares step (:mod:`dq_planner.step`) so no joint leaves its
   limits.
4. Forward kinematics gives the new tip pose A_s.
5. Stop when A_s is within the tolerances of A_f (not of the previous A_s), when progress
   stalls, or at the iteration cap; otherwise go back to 2.

The notes interpolate from the current A_s each time. Interpolating on the fixed screw
from A_0 instead is the same motion when tracking is exact, and it pulls the tip back onto
the ideal screw when it is not, instead of letting small errors add up along the path.
When the tip cannot follow the screw for ``REANCHOR_ITERATIONS`` (a singular start, a
joint at its limit), the screw is re-anchored at the current pose, as the notes do.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
import enum

from dq_planner.collision import CollisionScene, Contact
from dq_planner.config import CollisionConfig, PlannerConfig
from dq_planner.dual_quaternion import DualQuaternion, poses_from_gammas
from dq_planner.errors import InvalidInputError, StartStateInCollisionError
from dq_planner.robot import RobotChain
from dq_planner.sclerp import distance_from_screw, relative_screw
from dq_planner.step import constrained_step, posture_step
from dq_planner.step_kernel import ScrewStep
import numpy as np


# Characteristic length [m per rad] that weighs rotation against translation in progress.
PROGRESS_LENGTH = 0.1
# Over ``stall_iterations`` the weighted error must shrink by this fraction, or it stalls [-].
PROGRESS_FRACTION = 1e-2
# A joint this close to a limit counts as at the limit [rad or m].
AT_LIMIT = 1e-6
# Smallest singular value [m or rad per rad] below which a stall is called singular.
SINGULAR_VALUE = 1e-3
# Largest joint change of one step [rad or m]; keeps consecutive points close.
MAX_JOINT_STEP = 0.1
# Iterations the tip may lag behind the screw before the screw is re-anchored at the tip.
REANCHOR_ITERATIONS = 10
# Iterations a plan may spend going around obstacles before it counts as stalled.
DETOUR_ITERATIONS = 400
# Once a plan has gone around obstacles (the windowed stall test pauses meanwhile), its
# weighted error's best must shrink by PROGRESS_FRACTION within this many iterations (or
# ``stall_iterations``, if more), or it stalls: of the detours that reached their goals in
# the cluttered and collision benchmarks the longest wait was 138 iterations; of those
# that did not, most waited 150 to 575 [-].
BEST_ERROR_ITERATIONS = 150
# A step that brings a pair closer than the trajectory clearance is halved up to this often
# before the loop stops there [-].
CLEARANCE_HALVINGS = 6
# How often the loop asks ``keep_clear`` about its configuration [iterations].
CLEAR_CHECK_PERIOD = 8
_IDENTITY3 = np.eye(3)


class PlanStatus(enum.Enum):
    """How a plan ended."""

    CONVERGED = 'converged'
    JOINT_LIMIT_STALL = 'joint_limit_stall'
    SINGULAR = 'singular'
    STALLED = 'stalled'
    ITERATION_CAP = 'iteration_cap'
    CANCELLED = 'cancelled'
    OFF_PATH = 'off_path'


@dataclass
class PlanResult:
    """A joint path from the start towards the goal.

    Attributes:
        success: the last configuration reaches the goal within the tolerances.
        status: how the loop ended; ``message`` says why in words.
        path: (k, dof) joint coordinates, the start first; all within the limits.
        poses: the k tip poses (base frame) along the path.
        position_error: distance [m] from the last pose to the goal.
        orientation_error: rotation angle [rad] from the last pose to the goal.
        iterations: loop iterations run.
        reanchors: times the tip could not follow the screw and it was re-anchored at the
            tip; 0 means the path followed the one screw from start to goal.
        progress: (k,) screw parameter tau in [0, 1] of the target at each path point.
        screw_deviation: largest distance [m] of the tip from the straight screw from the
            start pose to the goal, at the path points (bends around obstacles and
            re-anchoring show here); NaN for a cancelled plan.
        contact: the closest pair within the influence distance at the last point (None
            without collision checking or when every pair is farther).
        detours: iterations in which the tip was steered around an obstacle (0: the path
            is the screw as tracked, bent by no obstacle).
    """

    success: bool
    status: PlanStatus
    message: str
    path: np.ndarray
    poses: Sequence[DualQuaternion]
    position_error: float
    orientation_error: float
    iterations: int
    reanchors: int
    progress: np.ndarray
    screw_deviation: float = 0.0
    contact: Contact | None = None
    detours: int = 0


def as_goal(goal: np.ndarray | DualQuaternion, field: str = 'goal') -> DualQuaternion:
    """Return a goal given as a 4x4 pose or a dual quaternion as a unit dual quaternion."""
    if isinstance(goal, DualQuaternion):
        if not (np.isfinite(goal.real).all() and np.isfinite(goal.dual).all()):
            raise InvalidInputError(field, 'pose has non-finite components')
        if not goal.is_unit(1e-6):
            raise InvalidInputError(field, 'dual quaternion is not unit')
        return goal
    pose = np.asarray(goal, dtype=float)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InvalidInputError(field, 'expected a finite 4x4 homogeneous matrix')
    rotation = pose[:3, :3]
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if np.abs(rotation @ rotation.T - _IDENTITY3).max() > 1e-6 or determinant < 0.0:
        raise InvalidInputError(field, 'the 3x3 block is not a rotation matrix')
    return DualQuaternion.from_matrix(pose)


def screw_fraction(travel: float, angle: float, config: PlannerConfig) -> float:
    """Return the tau in (0, 1] of a screw step within the configured step sizes.

    Args:
        travel: tip path length [m] of the whole screw.
        angle: rotation angle [rad] of the whole screw.
        config: gives the largest step along the screw, position and rotation.
    """
    tau = 1.0
    if travel > config.max_linear_step:
        tau = config.max_linear_step / travel
    if angle > config.max_angular_step:
        tau = min(tau, config.max_angular_step / angle)
    return tau


@dataclass(frozen=True)
class Avoidance:
    """What the loop keeps clear of: the robot in a scene, and the damper's settings.

    ``start_clearance`` [m]: the clearance of the request's start when it is closer than
    the planning distance (:meth:`at_start`), else inf.
    """

    scene: CollisionScene
    config: CollisionConfig
    start_clearance: float = np.inf

    @property
    def keep(self) -> float:
        """Clearance [m] the planners keep at their checked points for this request.

        The config's planning distance, or the start's own clearance when that is less: a
        start between the safety and the planning distance may still move.
        """
        return min(self.config.planning_distance, self.start_clearance)

    def at_start(self, q: np.ndarray, field: str = 'q_start') -> Avoidance:
        """Return this avoidance for a request from q, with its start's clearance.

        Raises StartStateInCollisionError when a pair at q is within the safety distance.
        """
        contact = self.scene.closest(q, within=self.config.planning_distance)
        if contact is not None and contact.clearance < self.config.safety_distance:
            raise StartStateInCollisionError(field, contact.describe())
        return replace(self, start_clearance=np.inf if contact is None else contact.clearance)


def plan_to_pose(chain: RobotChain, q_start: np.ndarray, goal: np.ndarray | DualQuaternion,
                 config: PlannerConfig | None = None,
                 should_stop: Callable[[], bool] | None = None,
                 avoidance: Avoidance | None = None,
                 on_progress: Callable[[float], None] | None = None,
                 keep_clear: Callable[[np.ndarray], bool] | None = None) -> PlanResult:
    """Plan a joint path from ``q_start`` that moves the tip to ``goal`` along a screw.

    Args:
        chain: the robot.
        q_start: start joint coordinates (dof,), within the limits.
        goal: tip goal in the base frame, a 4x4 pose or a unit dual quaternion.
        config: loop settings; defaults converge on ordinary arms.
        should_stop: polled every iteration; returning True cancels the plan.
        avoidance: the collision scene to keep clear of (velocity dampers on each step);
            a start within its safety distance raises StartStateInCollisionError.
        on_progress: called every iteration with the screw parameter tau in [0, 1] of the
            target (of the screw in use: it restarts at 0 when re-anchored).
        keep_clear: asked every CLEAR_CHECK_PERIOD iterations whether the configuration
            may stay on the path; False ends the plan there (status STALLED).
    """
    q = chain.check_configuration(q_start, field='q_start')
    if avoidance is not None:
        avoidance = avoidance.at_start(q)
    start = chain.tip_pose(q)
    return track_screw(chain, q, start, as_goal(goal), config or PlannerConfig(), should_stop,
                       avoidance, on_progress, keep_clear)


def track_screw(chain: RobotChain, q: np.ndarray, start: DualQuaternion, goal: DualQuaternion,
                config: PlannerConfig, should_stop: Callable[[], bool] | None,
                avoidance: Avoidance | None = None,
                on_progress: Callable[[float], None] | None = None,
                keep_clear: Callable[[np.ndarray], bool] | None = None) -> PlanResult:
    """Run the loop from configuration q along the screw from pose ``start`` to ``goal``.

    ``start`` is where the ideal screw begins (the tip pose at q). A tip that cannot follow
    the screw for REANCHOR_ITERATIONS re-anchors it at the tip. With ``avoidance``, each
    step also keeps every pair's velocity damper. The arithmetic of an iteration runs in
    :class:`~dq_planner.step_kernel.ScrewStep`; steps with damper rows are solved by
    :func:`~dq_planner.step.constrained_step`.
    """
    kernel = ScrewStep(goal.position(), goal.real, chain.base_from_world, chain.lower,
                       chain.upper, config.beta, config.damping, config.posture_gain,
                       MAX_JOINT_STEP, config.max_linear_step, config.max_angular_step)
    rows, bounds, contact = np.zeros((0, chain.dof)), np.zeros(0), None
    dtau, screw_start = _anchor(kernel, start, goal, config), start
    tau = 0.0
    lagging = reanchors = detours = 0
    best_error, best_at = np.inf, 0
    escape = None
    path, gammas, progress, errors = [q.copy()], [], [], []
    status = PlanStatus.ITERATION_CAP
    iteration = 0
    for iteration in range(config.max_iterations + 1):
        position_error, orientation_error = kernel.measure(*chain.world_jacobian_and_tip(q))
        if avoidance is not None and iteration == 0:
            rows, bounds, contact = avoidance.scene.damper_rows(q, avoidance.config,
                                                                avoidance.keep)
        gammas.append(kernel.gamma())
        progress.append(tau)
        if (position_error <= config.position_tolerance
                and orientation_error <= config.orientation_tolerance):
            status = PlanStatus.CONVERGED
            progress[-1] = 1.0
            break
        errors.append(position_error + PROGRESS_LENGTH * orientation_error)
        if errors[-1] < (1.0 - PROGRESS_FRACTION) * best_error:
            best_error, best_at = errors[-1], iteration
        window = config.stall_iterations
        if detours > DETOUR_ITERATIONS or (
                detours and iteration - best_at > max(BEST_ERROR_ITERATIONS, window)):
            status = PlanStatus.STALLED
            break
        if contact is not None and lagging:  # going around: the error may grow meanwhile
            errors.clear()
            detours += 1
        if len(errors) > window and errors[-1] > (1.0 - PROGRESS_FRACTION) * errors[-1 - window]:
            status = stall_reason(chain, q, kernel.jacobian())
            break
        if should_stop is not None and should_stop():
            status = PlanStatus.CANCELLED
            break
        if (keep_clear is not None and iteration and iteration % CLEAR_CHECK_PERIOD == 0
                and not keep_clear(q)):  # (the start is clear: Avoidance.at_start)
            status = PlanStatus.STALLED
            break
        if on_progress is not None:
            on_progress(tau)
        if iteration == config.max_iterations:
            break
        if tau < 1.0:
            if kernel.keeps_up(tau):
                tau, lagging = min(1.0, tau + dtau), 0
            elif (lagging := lagging + 1) >= REANCHOR_ITERATIONS:
                tip = DualQuaternion.from_pose(gammas[-1][:3], gammas[-1][3:])
                dtau = _anchor(kernel, tip, goal, config)
                tau, lagging = dtau, 0
                reanchors += 1
        if contact is None:
            escape = None
        if not len(rows) and contact is None:
            q_next = kernel.step(q, tau)
        else:
            twist = kernel.twist(tau)
            if contact is not None and lagging:
                if escape is None:  # kept until the way is clear: turning back and forth stalls
                    escape = _escape(twist, contact, chain)
                twist[:3] += float(np.linalg.norm(twist[:3])) * escape
            q_next = _damped_step(chain, q, kernel.jacobian(), twist, config, rows, bounds)
        if avoidance is not None:
            q_next, rows, bounds, contact = _clear_step(avoidance, q, q_next)
            if q_next is None:
                status = PlanStatus.STALLED
                break
        q = q_next
        path.append(q)
    if len(path) > len(gammas):  # the loop stopped before evaluating the last step
        path.pop()
    message = _message(chain, status, q, position_error, orientation_error, iteration)
    return _result(status, message, path, gammas, progress, (position_error, orientation_error),
                   iteration, reanchors, contact, detours, (screw_start, goal))


def _result(status: PlanStatus, message: str, path: list[np.ndarray], gammas: list[np.ndarray],
            progress: list[float], errors: tuple[float, float], iterations: int,
            reanchors: int, contact: Contact | None, detours: int,
            screw: tuple[DualQuaternion, DualQuaternion]) -> PlanResult:
    """Return the loop's PlanResult, its message completed; ``screw`` is (start, goal)."""
    if contact is not None and status is not PlanStatus.CONVERGED:
        message += f'; held back by a collision: {contact.describe()}'
    if reanchors:
        message += (f'; the tip could not follow the one screw and it was re-anchored '
                    f'{reanchors} times, so the path leaves the straight screw')
    gammas = np.array(gammas)
    # A cancelled plan is answered at once: its deviation (over a long path) is not needed.
    deviation = (np.nan if status is PlanStatus.CANCELLED
                 else distance_from_screw(gammas[:, :3], *screw))
    return PlanResult(status is PlanStatus.CONVERGED, status, message, np.array(path),
                      poses_from_gammas(gammas), *errors, iterations, reanchors,
                      np.array(progress), deviation, contact, detours)


def _anchor(kernel: ScrewStep, start: DualQuaternion, goal: DualQuaternion,
            config: PlannerConfig) -> float:
    """Set the kernel on the screw from start to goal; return the tau per step."""
    screw = relative_screw(start, goal).log()
    kernel.anchor(start.real, start.dual, screw)
    # The tip origin moves with the constant body twist of the screw, so its path length
    # is |rho| of the relative screw's log (expressed in the start tip frame).
    travel, angle = float(np.linalg.norm(screw[3:])), float(np.linalg.norm(screw[:3]))
    return screw_fraction(travel, angle, config)


def _damped_step(chain: RobotChain, q: np.ndarray, jacobian: np.ndarray, twist: np.ndarray,
                 config: PlannerConfig, rows: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Return the next q: the step for twist that also keeps ``rows @ dq <= bounds``."""
    lower = np.maximum(chain.lower - q, -MAX_JOINT_STEP)
    upper = np.minimum(chain.upper - q, MAX_JOINT_STEP)
    dq = constrained_step(jacobian, twist, lower, upper, config.damping, rows, bounds,
                          posture_step(q, chain.lower, chain.upper, config.posture_gain))
    return chain.clip(q + dq)


def _clear_step(avoidance: Avoidance, q: np.ndarray, q_next: np.ndarray
                ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray, Contact | None]:
    """Return (q_next, its damper rows, bounds, closest pair), the step halved if need be.

    The dampers are linearised at q: a long step near a body (or one that brings a pair
    from beyond the influence distance into contact) can cut deeper than they allow. The
    step from q is halved until no pair at its end is closer than the trajectory
    clearance, at most CLEARANCE_HALVINGS times; q_next is None when even the shortest
    one is. The rows are those of the returned q_next (the next step's).
    """
    floor = avoidance.config.trajectory_clearance
    for _ in range(CLEARANCE_HALVINGS + 1):
        rows, bounds, contact = avoidance.scene.damper_rows(q_next, avoidance.config,
                                                            avoidance.keep)
        if contact is None or contact.clearance >= floor:
            return q_next, rows, bounds, contact
        q_next = q + 0.5 * (q_next - q)
    return None, rows, bounds, contact


def _escape(twist: np.ndarray, contact: Contact, chain: RobotChain) -> np.ndarray:
    """Return the unit direction (base frame) that takes the tip around a blocking body.

    A tip held back by a damper slides only along the tangent part of its twist; aimed
    straight at an obstacle it has none and stalls. The direction is across the travel,
    towards the blocking body's nearest edge (the contact's escape); its part added to the
    twist has the magnitude of the twist's linear part.
    """
    speed = float(np.linalg.norm(twist[:3]))
    travel = twist[:3] / speed if speed > 0.0 else np.zeros(3)
    for direction in (chain.base_from_world[:3, :3] @ np.asarray(contact.escape),
                      np.array((0.0, 0.0, 1.0)), np.array((0.0, 1.0, 0.0))):
        across = direction - (direction @ travel) * travel
        norm = float(np.linalg.norm(across))
        if norm > 0.1:
            return across / norm
    return np.zeros(3)


def stall_reason(chain: RobotChain, q: np.ndarray, jacobian: np.ndarray) -> PlanStatus:
    """Return why the loop stalls at q: joints at their limits, a singularity, or neither."""
    at_limit = (q <= chain.lower + AT_LIMIT) | (q >= chain.upper - AT_LIMIT)
    if at_limit.any():
        return PlanStatus.JOINT_LIMIT_STALL
    if np.linalg.svd(jacobian, compute_uv=False)[-1] < SINGULAR_VALUE:
        return PlanStatus.SINGULAR
    return PlanStatus.STALLED


def _message(chain: RobotChain, status: PlanStatus, q: np.ndarray, position_error: float,
             orientation_error: float, iterations: int) -> str:
    errors = (f'position error {position_error * 1e3:.3g} mm, orientation error '
              f'{orientation_error * 1e3:.3g} mrad after {iterations} iterations')
    if status is PlanStatus.CONVERGED:
        return f'reached the goal: {errors}'
    if status is PlanStatus.JOINT_LIMIT_STALL:
        at_limit = [name for name, value, low, high in zip(chain.joint_names, q, chain.lower,
                                                           chain.upper)
                    if value <= low + AT_LIMIT or value >= high - AT_LIMIT]
        return f'stalled with joints at their limits ({", ".join(at_limit)}): {errors}'
    if status is PlanStatus.SINGULAR:
        return f'stalled at a singular configuration: {errors}'
    if status is PlanStatus.STALLED:
        return f'stopped making progress (goal out of reach?): {errors}'
    if status is PlanStatus.CANCELLED:
        return f'cancelled: {errors}'
    return f'iteration cap reached: {errors}'
