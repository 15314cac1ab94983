# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ROS messages to and from the core's numpy arrays and dual quaternions.

Every reader validates its message and raises InvalidInputError naming the field.
geometry_msgs quaternions are (x, y, z, w); they are reordered only here, through
:func:`dq_planner.quaternion.wxyz_from_xyzw`.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from builtin_interfaces.msg import Duration
from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion, gammas_from_poses
from dq_planner.errors import InvalidInputError
from dq_planner.ros.input_limits import check_count, MAX_JOINT_NAMES
from dq_planner.timing import TimedTrajectory
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


# A quaternion whose norm is this close to 1 is normalised; farther off it is refused [-].
QUATERNION_NORM_TOLERANCE = 1e-3
NANOSECONDS = 1_000_000_000


def pose_to_matrix(pose: Pose, field: str = 'pose') -> np.ndarray:
    """Return the 4x4 matrix of a geometry_msgs/Pose, checking its numbers."""
    p, o = pose.position, pose.orientation
    position = np.array([p.x, p.y, p.z])
    xyzw = np.array([o.x, o.y, o.z, o.w])
    if not np.all(np.isfinite(position)):
        raise InvalidInputError(f'{field}.position', 'is not finite (NaN or inf)')
    if not np.all(np.isfinite(xyzw)):
        raise InvalidInputError(f'{field}.orientation', 'is not finite (NaN or inf)')
    norm = float(np.linalg.norm(xyzw))
    if norm == 0.0:
        raise InvalidInputError(f'{field}.orientation', 'is the zero quaternion')
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InvalidInputError(f'{field}.orientation', f'has norm {norm:.6g}, not unit '
                                f'(tolerance {QUATERNION_NORM_TOLERANCE})')
    return DualQuaternion.from_pose(position, quat.wxyz_from_xyzw(xyzw / norm)).to_matrix()


def matrix_to_pose(matrix: np.ndarray) -> Pose:
    """Return the geometry_msgs/Pose of a 4x4 matrix."""
    return dual_quaternion_to_pose(DualQuaternion.from_matrix(matrix))


def dual_quaternion_to_pose(pose: DualQuaternion) -> Pose:
    """Return the geometry_msgs/Pose of a unit dual quaternion."""
    msg = Pose()
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in pose.position())
    x, y, z, w = quat.xyzw_from_wxyz(pose.real)
    msg.orientation.x, msg.orientation.y = float(x), float(y)
    msg.orientation.z, msg.orientation.w = float(z), float(w)
    return msg


def joint_positions(msg: JointState, field: str = 'joint_state') -> dict[str, float]:
    """Return name -> position of a JointState, refusing malformed or oversized ones."""
    check_count(msg.name, MAX_JOINT_NAMES, f'{field}.name', 'joint names')
    if len(msg.name) != len(msg.position):
        raise InvalidInputError(field, f'{len(msg.name)} names but {len(msg.position)} positions')
    if len(set(msg.name)) != len(msg.name):
        raise InvalidInputError(field, 'a joint name appears twice')
    return dict(zip(msg.name, (float(v) for v in msg.position)))


def chain_positions(positions: dict[str, float], joint_names: tuple[str, ...],
                    field: str = 'joint_state') -> np.ndarray:
    """Return the chain's joint coordinates from name -> position (extra joints ignored)."""
    missing = [name for name in joint_names if name not in positions]
    if missing:
        raise InvalidInputError(field, f'missing chain joints: {", ".join(missing)}')
    q = np.array([positions[name] for name in joint_names])
    bad = [name for name, value in zip(joint_names, q) if not math.isfinite(value)]
    if bad:
        raise InvalidInputError(field, f'position of {", ".join(bad)} is not finite')
    return q


def joint_state(joint_names: tuple[str, ...], q: np.ndarray) -> JointState:
    """Return a JointState of the chain joints at q."""
    msg = JointState()
    msg.name = list(joint_names)
    msg.position = [float(v) for v in q]
    return msg


def seconds_to_duration(seconds: float) -> Duration:
    """Return a builtin_interfaces/Duration of a non-negative time [s]."""
    total = int(round(seconds * NANOSECONDS))
    return Duration(sec=total // NANOSECONDS, nanosec=total % NANOSECONDS)


def duration_to_seconds(duration: Duration) -> float:
    """Return a Duration in seconds."""
    return duration.sec + duration.nanosec / NANOSECONDS


def trajectory_message(joint_names: tuple[str, ...],
                       trajectory: TimedTrajectory) -> JointTrajectory:
    """Return a JointTrajectory for joint_trajectory_controller.

    The fields of the trajectory contract (:mod:`dq_planner.trajectory_contract`):
    header.stamp zero ("start now"), positions and velocities for every chain joint on
    every point, no accelerations (so the controller runs the cubic that was checked).
    """
    msg = JointTrajectory()
    msg.joint_names = list(joint_names)
    # Python floats through the constructor: it packs them into array('d') at once.
    msg.points = [JointTrajectoryPoint(positions=q, velocities=v,
                                       time_from_start=seconds_to_duration(t))
                  for t, q, v in zip(trajectory.times.tolist(), trajectory.positions.tolist(),
                                     trajectory.velocities.tolist())]
    return msg


def trajectory_arrays(msg: JointTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """Return (times, positions, velocities, accelerations) read back from a message.

    Positions and velocities are (k, dof), NaN-filled with a wrong width when a point has
    the wrong count; accelerations are (k, 0) when no point carries any.
    """
    times = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    dof = len(msg.joint_names)

    def rows(attribute: str) -> np.ndarray:
        values = [list(getattr(p, attribute)) for p in msg.points]
        if any(len(v) != dof for v in values):
            return np.full((len(values), dof + 1), np.nan)  # the shape check reports it
        return np.array(values, dtype=float).reshape(len(values), dof)

    if not any(len(p.accelerations) for p in msg.points):
        accelerations = np.zeros((len(msg.points), 0))
    else:
        accelerations = rows('accelerations')
    return times, rows('positions'), rows('velocities'), accelerations


def path_message(poses: Sequence[DualQuaternion], frame_id: str, stamp) -> Path:
    """Return a nav_msgs/Path of tip poses in ``frame_id``."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    header = msg.header
    msg.poses = [PoseStamped(header=header, pose=Pose(
        position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)))
        for x, y, z, qw, qx, qy, qz in gammas_from_poses(poses).tolist()]
    return msg
