# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Frozen settings of the planner, the IK solver and trajectory timing.

These dataclasses are the one source of defaults, units and allowed ranges: the ROS node
declares its parameters from their fields, and every value is checked on construction.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from dq_planner.errors import ConfigError


# How much farther than safety_distance the planners keep every pair at their checked
# points [m]: the controller's replay between them may come that much closer, and no
# published trajectory comes closer than safety_distance (CollisionConfig.planning_distance).
CLEARANCE_TOLERANCE = 0.0005


def setting(default: Any, description: str, unit: str = '', low: float | None = None,
            high: float | None = None, low_open: bool = True, choices: tuple = (),
            read_only: bool = False) -> Any:
    """Return a dataclass field with its description, unit and allowed range as metadata.

    ``read_only``: a bound that protects the robot; the node takes it from its params file
    at start-up and refuses changes afterwards.
    """
    return field(default=default, metadata={
        'description': description, 'unit': unit, 'low': low, 'high': high,
        'low_open': low_open, 'choices': choices, 'read_only': read_only})


def describe(item: dataclasses.Field) -> str:
    """Return a one-line description of a setting with its unit and range."""
    m = item.metadata
    text = m['description'] + (f' [{m["unit"]}]' if m['unit'] else '')
    if m['choices']:
        text += f' (one of {", ".join(m["choices"])})'
    elif m['low'] is not None:
        left = '(' if m['low_open'] else '['
        high = m['high'] if m['high'] is not None else 'inf'
        right = ']' if m['high'] is not None else ')'
        text += f' in {left}{m["low"]}, {high}{right}'
    return text


class _Validated:
    """Checks every field against its metadata after construction."""

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            check_setting(item, getattr(self, item.name))


def check_setting(item: dataclasses.Field, value: Any) -> None:
    """Raise ConfigError when ``value`` is not allowed for the setting ``item``."""
    m = item.metadata
    name = item.name
    expected = type(item.default)
    if expected is bool:
        if not isinstance(value, bool):
            raise ConfigError(name, value, 'expected true or false')
        return
    if expected is str:
        if value not in m['choices']:
            raise ConfigError(name, value, f'expected one of {", ".join(m["choices"])}')
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, value, f'expected a number ({describe(item)})')
    if expected is int and not isinstance(value, int):
        raise ConfigError(name, value, 'expected a whole number')
    if value != value or value in (float('inf'), float('-inf')):
        raise ConfigError(name, value, 'expected a finite number')
    low, high = m['low'], m['high']
    if low is not None and (value <= low if m['low_open'] else value < low):
        raise ConfigError(name, value, f'must be {">" if m["low_open"] else ">="} {low}')
    if high is not None and value > high:
        raise ConfigError(name, value, f'must be <= {high}')


@dataclass(frozen=True)
class PlannerConfig(_Validated):
    """The seed's planning loop: ScLERP towards the goal, one joint step per screw step."""

    beta: float = setting(1.0, 'gain on each joint step, theta += beta * B * dgamma', '',
                          0.0, 1.0)
    max_linear_step: float = setting(0.01, 'how far along the screw each step aims, position',
                                     'm', 0.0)
    max_angular_step: float = setting(0.05, 'how far along the screw each step aims, rotation',
                                      'rad', 0.0)
    damping: float = setting(1e-4, 'damping l^2 of J^T (J J^T + l^2 I)^-1 near singularities',
                             'm^2', 0.0)
    posture_gain: float = setting(0.5, 'gain of the null-space pull towards the middle of the '
                                  'joint limits (0: off)', '', 0.0, 1.0, low_open=False)
    position_tolerance: float = setting(1e-4, 'goal reached when the tip is this close', 'm', 0.0)
    orientation_tolerance: float = setting(1e-3, 'goal reached when the tip rotation is this '
                                           'close', 'rad', 0.0)
    max_iterations: int = setting(3000, 'cap on planning-loop iterations', '', 0)
    stall_iterations: int = setting(40, 'a plan stops when its error shrank by less than 1 % over '
                                    'this many iterations', '', 0)
    path_position_tolerance: float = setting(5e-4, 'Cartesian paths: largest distance of the tip '
                                             'from the ideal screw path, at and between path '
                                             'points', 'm', 0.0)
    path_orientation_tolerance: float = setting(5e-3, 'Cartesian paths: largest rotation of the '
                                                'tip from the ideal screw path, at and between '
                                                'path points', 'rad', 0.0)
    jump_threshold: float = setting(10.0, "Cartesian paths, MoveIt's relative jump test: a step "
                                    'between path points longer than this many times the mean '
                                    'step of the whole path (joint-space distance, the sum of '
                                    "the joints' changes) cuts the path before it (0: off)", '',
                                    0.0, low_open=False)
    revolute_jump_threshold: float = setting(0.0, "Cartesian paths, MoveIt 2's absolute jump "
                                             'test: a revolute joint changing more than this '
                                             'between path points cuts the path before the '
                                             'step (0: off)', 'rad', 0.0, low_open=False)
    prismatic_jump_threshold: float = setting(0.0, "Cartesian paths, MoveIt 2's absolute jump "
                                              'test for prismatic joints (0: off)', 'm', 0.0,
                                              low_open=False)
    fallback: str = setting('joint', "when the straight screw cannot be taken: 'joint' reaches "
                            'the goal in joint space (a collision-free IK solution, then a '
                            'straight or RRTConnect motion), and bends the screw around '
                            "obstacles by the dampers only if that finds nothing; 'none' bends "
                            'the screw or fails with its reason', choices=('joint', 'none'))


@dataclass(frozen=True)
class IkConfig(_Validated):
    """One-shot inverse kinematics: the same loop with the whole screw per step, restarts."""

    timeout: float = setting(0.005, 'time budget of one IK solve', 's', 0.0)
    mode: str = setting('speed', "'speed' returns the first solution, 'distance' spends the "
                        'budget on the solution closest to the seed',
                        choices=('speed', 'distance'))
    position_tolerance: float = setting(1e-5, 'solution accepted when the tip is this close', 'm',
                                        0.0)
    orientation_tolerance: float = setting(1e-5, 'solution accepted when the tip rotation is this'
                                           ' close', 'rad', 0.0)
    damping: float = setting(1e-10, 'constant part of the Levenberg-Marquardt damping', 'm^2',
                             0.0)
    error_damping: float = setting(0.02, 'damping added per squared pose error', '', 0.0,
                                   low_open=False)
    max_iterations: int = setting(25, 'iterations of one attempt before a restart', '', 0)
    random_seed: int = setting(1, 'seed of the random restarts (same seed, same answers)', '',
                               0, low_open=False)


@dataclass(frozen=True)
class TimingConfig(_Validated):
    """Time parametrization of a joint path within velocity and acceleration limits."""

    velocity_scaling: float = setting(0.1, "fraction of the URDF velocity limits used (MoveIt's "
                                      'convention: 0.1 by default)', '', 0.0, 1.0)
    acceleration_scaling: float = setting(0.1, 'fraction of the acceleration limits used (0.1 '
                                          'by default)', '', 0.0, 1.0)
    default_acceleration_limit: float = setting(5.0, 'acceleration limit of every joint when '
                                                'acceleration_limits is not set (URDFs carry '
                                                'none)', 'rad/s^2 or m/s^2', 0.0, read_only=True)


@dataclass(frozen=True)
class NodeConfig(_Validated):
    """What the ROS node accepts and publishes: safety bounds and request caps."""

    max_joint_jump: float = setting(0.2, 'largest joint change between consecutive published '
                                    'points', 'rad or m', 0.0, read_only=True)
    max_joint_state_age: float = setting(1.0, 'a joint state older than this is not used as a '
                                         'start (0: any age)', 's', 0.0, low_open=False,
                                         read_only=True)
    start_state_tolerance: float = setting(1e-3, 'a start this far outside the limits is clamped;'
                                           ' farther is refused', 'rad or m', 0.0, low_open=False,
                                           read_only=True)
    planning_timeout: float = setting(1.0, 'time budget of one plan', 's', 0.0)
    max_request_timeout: float = setting(2.0, 'cap on the timeout a client may request', 's', 0.0,
                                         read_only=True)
    max_position_tolerance: float = setting(1e-3, 'cap on the goal position tolerance of IK and '
                                            'plans, requested or set', 'm', 0.0, read_only=True)
    max_orientation_tolerance: float = setting(1e-2, 'cap on the goal orientation tolerance of IK '
                                               'and plans, requested or set', 'rad', 0.0,
                                               read_only=True)
    max_waypoints: int = setting(200, 'most waypoints a Cartesian request may have (at most '
                                 'the interface bound, 1000)', '', 0, 1000, read_only=True)
    max_path_length: float = setting(10.0, 'longest Cartesian path a request may ask for', 'm',
                                     0.0, read_only=True)
    max_trajectory_points: int = setting(20000, 'most points a published trajectory may have',
                                         '', 1, low_open=False, read_only=True)
    max_collision_objects: int = setting(64, 'most objects the planning scene may hold', '', 0,
                                         read_only=True)
    max_primitives: int = setting(256, 'most primitives the planning scene may hold, over all '
                                  'objects', '', 0, read_only=True)


@dataclass(frozen=True)
class CollisionConfig(_Validated):
    """Collision avoidance: the robot's geometry against itself and the planning scene.

    A pair of bodies closer than ``influence_distance`` adds the velocity-damper row
    ``-n^T (J_p2 - J_p1) dq <= damper_gain (d - safety_distance)`` to each planning step,
    so that their distance d approaches ``safety_distance`` no faster than exponentially.
    """

    padding: float = setting(0.0, 'added around every link of the robot (and attached object) '
                             'in every check', 'm', 0.0, 0.1, low_open=False, read_only=True)
    safety_distance: float = setting(0.005, 'distance every trajectory keeps between bodies, '
                                     'between its points too (the planners and IK keep 0.5 mm '
                                     'more at theirs); a start closer than this is in '
                                     'collision', 'm', 0.0, 0.1, low_open=False, read_only=True)
    influence_distance: float = setting(0.05, 'pairs closer than this constrain each planning '
                                        'step (above safety_distance)', 'm', 0.0, 1.0)
    damper_gain: float = setting(0.5, 'fraction of the distance beyond safety_distance a pair '
                                 'may close in one step', '', 0.0, 1.0)
    self_collision: bool = setting(True, "check the robot's links against each other",
                                   read_only=True)
    sampled_pairs: int = setting(0, 'at load, disable self pairs never or always in collision '
                                 'over this many random configurations (0: off; costs '
                                 'start-up time)', '', 0, 100000, low_open=False, read_only=True)

    def __post_init__(self) -> None:
        """Check each field, then that the influence distance exceeds the planning distance."""
        super().__post_init__()
        if self.influence_distance <= self.planning_distance:
            raise ConfigError('influence_distance', self.influence_distance,
                              f'must be above safety_distance + {CLEARANCE_TOLERANCE:g} = '
                              f'{self.planning_distance:g}')

    @property
    def planning_distance(self) -> float:
        """Clearance [m] the planners and IK keep at their checked points.

        ``safety_distance`` plus CLEARANCE_TOLERANCE: between two checked points (1 cm of
        link motion apart) the straight joint segment, and the controller's cubic where
        the trajectory is timed to run along it (:func:`~dq_planner.clear_timing.
        time_clear_of`), may come closer, by far less than the tolerance. A start closer
        than this lowers it to the start's own clearance for its request
        (:meth:`~dq_planner.planner.Avoidance.at_start`).
        """
        return self.safety_distance + CLEARANCE_TOLERANCE

    @property
    def trajectory_clearance(self) -> float:
        """Clearance [m] every pair keeps along a published trajectory: the safety distance.

        Checked at the contract's samples of the controller's cubic, between the points too.
        """
        return self.safety_distance
