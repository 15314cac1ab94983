# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ROS parameters declared from the core's settings dataclasses (the one source of defaults).

A dataclass ``PlannerConfig`` under the prefix ``planner`` becomes the parameters
``planner.beta``, ``planner.max_linear_step``, ... with the field's description, unit and
range in the descriptor (``floating_point_range`` / ``integer_range``, so that ``ros2 param
describe`` shows them and rclpy enforces them), read-only where the field says so. Types
are checked here rather than by rclpy (``dynamic_typing``), so that a wrong type gets the
same reason on ``set_parameters`` as in a params file; values by the dataclass itself.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import difflib

from dq_planner.config import (check_setting, CollisionConfig, describe, IkConfig, NodeConfig,
                               PlannerConfig, TimingConfig)
from dq_planner.errors import ConfigError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter


# Prefix -> settings class, for every group of tunable parameters.
GROUPS: dict[str, type] = {
    'planner': PlannerConfig,
    'ik': IkConfig,
    'timing': TimingConfig,
    'collision': CollisionConfig,
    'node': NodeConfig,
}

_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
          str: ParameterType.PARAMETER_STRING, bool: ParameterType.PARAMETER_BOOL}
_TYPE_WORDS = {float: 'a floating-point number (write 1.0, not 1)', int: 'an integer',
               str: 'a string', bool: 'true or false'}


# The robot: read-only once the node runs (a client cannot switch robots or name a file).
ROBOT_PARAMETERS = (
    ('robot_description', 'the URDF XML (as robot_state_publisher takes it)'),
    ('urdf_path', 'a URDF file; a relative path is tried against the working directory, then '
     'the dq_planner share directory'),
    ('base_link', 'the chain base; poses and the trajectory are in its frame'),
    ('tip_link', 'the chain tip (the end effector or TCP)'),
    ('robot_description_semantic', 'the SRDF XML: its disable_collisions pairs are not '
     'checked for self-collision'),
    ('srdf_path', 'an SRDF file, resolved like urdf_path (robot_description_semantic wins)'),
)


def declare_robot_parameters(node: Node) -> None:
    """Declare the robot's parameters and acceleration_limits, all read-only."""
    for name, description in ROBOT_PARAMETERS:
        node.declare_parameter(name, '', ParameterDescriptor(
            description=f'{description} (read-only)', type=ParameterType.PARAMETER_STRING,
            read_only=True))
    node.declare_parameter('acceleration_limits', Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
        description=f'{ACCELERATION_LIMITS} (read-only)',
        type=ParameterType.PARAMETER_DOUBLE_ARRAY, read_only=True))


def declare_parameters(node: Node) -> Settings:
    """Declare the robot's parameters and every group's; return the groups' settings.

    Warns about a params file's entries that name no parameter (rclpy ignores them).
    Raises ConfigError, TypeError or rclpy's InvalidParameterTypeException for a bad value.
    """
    declare_robot_parameters(node)
    declare_groups(node)
    settings = read_groups(node)
    given = list(node._parameter_overrides)  # every override that matched this node
    for line in unknown_parameters(given, list(node._parameters)):
        node.get_logger().warning(f'unknown parameter ignored: {line}')
    return settings


def changed_settings(node: Node, changes: list[Parameter]) -> Settings:
    """Return the settings after ``changes``; raises ConfigError or TypeError, refused.

    A refused change leaves every descriptor's type as it was.
    """
    try:
        return read_groups(node, changes)
    except (ConfigError, TypeError):
        # rclpy has already taken the refused value's type into the descriptor (dynamic
        # typing, so that this reason and not rclpy's reaches the client): put it back.
        for parameter in changes:
            if parameter.name in GROUPED_TYPES:
                node.describe_parameter(parameter.name).type = GROUPED_TYPES[parameter.name]
        raise


def declare_groups(node: Node) -> None:
    """Declare every parameter of GROUPS on the node (overrides come from the params file).

    Raises ConfigError, with the reason :func:`read_groups` gives, for an override out of
    the descriptor's range (rclpy refuses it while declaring).
    """
    for prefix, cls in GROUPS.items():
        for item in dataclasses.fields(cls):
            name = f'{prefix}.{item.name}'
            try:
                node.declare_parameter(name, item.default, descriptor(item))
            except InvalidParameterValueException as error:
                value = node._parameter_overrides[name].value  # rclpy keeps no public copy
                try:
                    check_setting(item, value)
                except ConfigError as refused:
                    raise ConfigError(name, value, refused.reason) from None
                raise ConfigError(name, value, str(error)) from None


def descriptor(item: dataclasses.Field) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a setting: description, type, range, read-only."""
    m = item.metadata
    kind = type(item.default)
    out = ParameterDescriptor(description=describe(item), type=_TYPES[kind],
                              read_only=m['read_only'], dynamic_typing=True)
    if m['low'] is not None:
        high = m['high']
        if kind is float:
            out.floating_point_range = [FloatingPointRange(
                from_value=float(m['low']), to_value=float('inf') if high is None else high)]
        elif kind is int:
            out.integer_range = [IntegerRange(
                from_value=int(m['low']), to_value=2**63 - 1 if high is None else int(high))]
    return out


ACCELERATION_LIMITS = ('per-joint acceleration limits, base to tip [rad/s^2 or m/s^2]; unset: '
                       'timing.default_acceleration_limit for every joint')


def describe_parameters() -> str:
    """Return every parameter with its default, unit, range and whether it is read-only.

    The robot's parameters first: a params file must give base_link, tip_link and
    robot_description or urdf_path.
    """
    lines = [f"{name} = ''\n    {description} (read-only)"
             for name, description in ROBOT_PARAMETERS]
    lines.append(f'acceleration_limits = []\n    {ACCELERATION_LIMITS} (read-only)')
    for prefix, cls in GROUPS.items():
        for item in dataclasses.fields(cls):
            fixed = ' (read-only)' if item.metadata['read_only'] else ''
            lines.append(f'{prefix}.{item.name} = {item.default!r}\n    {describe(item)}{fixed}')
    return '\n'.join(lines)


def unknown_parameters(given: list[str], known: list[str]) -> list[str]:
    """Return one line per name in ``given`` that is not ``known``, with the nearest known one."""
    lines = []
    for name in sorted(set(given) - set(known)):
        near = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        lines.append(f'{name}' + (f' (did you mean {near[0]}?)' if near else ''))
    return lines


@dataclass(frozen=True)
class Settings:
    """Every tunable setting of the node at one moment; built once per parameter change."""

    planner: PlannerConfig
    ik: IkConfig
    timing: TimingConfig
    collision: CollisionConfig
    node: NodeConfig


def read_groups(node: Node, changes: list[Parameter] = ()) -> Settings:
    """Return the settings from the node's values with ``changes`` applied.

    Raises ConfigError (from the dataclass) for a value out of range, and TypeError for a
    value of the wrong type, each naming the parameter.
    """
    pending = {p.name: p.value for p in changes}
    out = {}
    for prefix, cls in GROUPS.items():
        values = {}
        for item in dataclasses.fields(cls):
            name = f'{prefix}.{item.name}'
            value = pending[name] if name in pending else node.get_parameter(name).value
            kind = type(item.default)
            if type(value) is not kind:
                raise TypeError(f'{name}: expected {_TYPE_WORDS[kind]}, got {value!r}')
            values[item.name] = value
        try:
            out[prefix] = cls(**values)
        except ConfigError as error:
            raise ConfigError(f'{prefix}.{error.field}', error.value, error.reason) from None
    settings = Settings(**out)
    _check_tolerance_caps(settings)
    return settings


def _check_tolerance_caps(settings: Settings) -> None:
    """Raise ConfigError for a goal tolerance above its node.max_* cap (no success beyond it)."""
    for prefix in ('ik', 'planner'):
        for name in ('position_tolerance', 'orientation_tolerance'):
            value = getattr(getattr(settings, prefix), name)
            cap = getattr(settings.node, f'max_{name}')
            if value > cap:
                raise ConfigError(f'{prefix}.{name}', value, f'must be <= node.max_{name} = {cap}')


# The declared type of every grouped parameter (what a refused change puts back).
GROUPED_TYPES = {f'{prefix}.{item.name}': _TYPES[type(item.default)]
                 for prefix, cls in GROUPS.items() for item in dataclasses.fields(cls)}
