# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ROS parameters declared from the core's settings dataclasses (the one source of defaults).

A dataclass ``PlannerConfig`` under the prefix ``planner`` becomes the parameters
``planner.beta``, ``planner.max_linear_step``, ... with the field's description, unit and
range in the descriptor. Values are checked by the dataclass itself.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from dq_planner.config import describe, IkConfig, NodeConfig, PlannerConfig, TimingConfig
from dq_planner.errors import ConfigError
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter


# Prefix -> settings class, for every group of tunable parameters.
GROUPS: dict[str, type] = {
    'planner': PlannerConfig,
    'ik': IkConfig,
    'timing': TimingConfig,
    'node': NodeConfig,
}

_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
          str: ParameterType.PARAMETER_STRING, bool: ParameterType.PARAMETER_BOOL}
_TYPE_WORDS = {float: 'a floating-point number (write 1.0, not 1)', int: 'an integer',
               str: 'a string', bool: 'true or false'}


def declare_groups(node: Node) -> None:
    """Declare every parameter of GROUPS on the node (overrides come from the params file)."""
    for prefix, cls in GROUPS.items():
        for item in dataclasses.fields(cls):
            node.declare_parameter(
                f'{prefix}.{item.name}', item.default,
                ParameterDescriptor(description=describe(item), type=_TYPES[type(item.default)]))


def expected_type(name: str) -> str | None:
    """Return the words for the type a grouped parameter needs, or None if not one of ours."""
    prefix, _, field = name.partition('.')
    cls = GROUPS.get(prefix)
    if cls is None:
        return None
    for item in dataclasses.fields(cls):
        if item.name == field:
            return _TYPE_WORDS[type(item.default)]
    return None


def read_groups(node: Node, changes: list[Parameter] = ()) -> dict[str, Any]:
    """Return {prefix: settings instance} from the node's values with ``changes`` applied.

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
            if kind is float and isinstance(value, int) and not isinstance(value, bool):
                raise TypeError(f'{name}: expected {_TYPE_WORDS[float]}, got {value!r}')
            values[item.name] = value
        try:
            out[prefix] = cls(**values)
        except ConfigError as error:
            raise ConfigError(f'{prefix}.{error.field}', error.value, error.reason) from None
    return out
