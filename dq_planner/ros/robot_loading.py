# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Loading the robot a node's parameters name: description, SRDF, limits, core processes."""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from dq_planner.config import TimingConfig
from dq_planner.core_server import CoreProcessError, CoreServer, RobotSpec
from dq_planner.errors import DqPlannerError, InvalidInputError
from dq_planner.ros.parameters import Settings
from dq_planner.ros.robot_runtime import RobotRuntime
from dq_planner.timing import acceleration_limits
import numpy as np
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node


PACKAGE = 'dq_planner'


class StartupError(Exception):
    """The robot cannot be loaded; the message is the one line to log."""


def description_of(node: Node) -> tuple[str, str] | None:
    """Return (URDF text, where it came from) named by the parameters; None: use the topic.

    The robot_description parameter wins over urdf_path. Raises StartupError when
    base_link or tip_link is not set, or the file is not found.
    """
    if not node.get_parameter('base_link').value or not node.get_parameter('tip_link').value:
        raise StartupError(f'parameters base_link and tip_link must both be set for node '
                           f'{node.get_fully_qualified_name()} (no params file entry for it '
                           f'set them: use "/**:" or "/**/{node.get_name()}:" to match it in '
                           f'any namespace)')
    description = node.get_parameter('robot_description').value
    if description.strip():
        return description, 'the robot_description parameter'
    path = node.get_parameter('urdf_path').value
    if not path:
        return None
    file = resolve_path('urdf_path', path)
    return file.read_text(encoding='utf-8'), str(file)


def load_runtime(node: Node, urdf: str, source: str, settings: Settings,
                 server: CoreServer) -> RobotRuntime:
    """Build the chain and its geometry and fork the core processes from ``server``.

    Raises StartupError.
    """
    base = node.get_parameter('base_link').value
    tip = node.get_parameter('tip_link').value
    try:
        if not urdf.strip():
            raise DqPlannerError('the robot description is empty')
        chain, geometry = server.build(RobotSpec(urdf, base, tip, settings.collision,
                                                 _srdf(node)))
        accelerations = _acceleration_limits(node, chain.dof, settings.timing)
        return RobotRuntime(chain, accelerations, geometry, server)
    except CoreProcessError as error:
        raise StartupError(str(error)) from None
    except DqPlannerError as error:
        raise StartupError(f'cannot load the robot from {source}: {error}') from None


def resolve_path(parameter: str, path: str) -> Path:
    """Return the file ``path`` names: as given, else relative to the package's share."""
    candidates = [Path(path)]
    if not Path(path).is_absolute():
        try:
            candidates.append(Path(get_package_share_directory(PACKAGE)) / path)
        except PackageNotFoundError:
            pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise StartupError(f'{parameter}: file not found: {path} (tried '
                       f'{", ".join(str(c) for c in candidates)})')


def _srdf(node: Node) -> str:
    """Return the SRDF of robot_description_semantic or srdf_path ('' for none)."""
    semantic = node.get_parameter('robot_description_semantic').value
    if semantic.strip():
        return semantic
    path = node.get_parameter('srdf_path').value
    return resolve_path('srdf_path', path).read_text(encoding='utf-8') if path else ''


def _acceleration_limits(node: Node, dof: int, timing: TimingConfig) -> np.ndarray:
    """Return the per-joint acceleration limits, or the documented default (logged)."""
    try:
        given = node.get_parameter('acceleration_limits').value
    except ParameterUninitializedException:
        given = None
    if not given:
        node.get_logger().info(
            f'acceleration_limits not set (URDFs carry none): every joint is timed with '
            f'timing.default_acceleration_limit = {timing.default_acceleration_limit} '
            f'rad/s^2 (or m/s^2)')
        return np.full(dof, timing.default_acceleration_limit)
    try:
        return acceleration_limits(dof, given, timing.default_acceleration_limit)
    except InvalidInputError as error:
        raise StartupError(f'bad parameter: {error}') from None
