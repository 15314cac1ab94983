# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Typed exceptions; each carries the data a caller needs to report what is wrong."""


class DqPlannerError(Exception):
    """Base class of every error dq_planner raises on purpose.

    Picklable with its type and attributes (a core process sends errors to the node), even
    for subclasses whose constructor takes other arguments than the message.
    """

    def __reduce__(self) -> tuple:
        """Rebuild as the same class with the same message and attributes."""
        return _rebuild, (type(self), str(self), self.__dict__)


def _rebuild(cls: type, message: str, state: dict) -> DqPlannerError:
    error = cls.__new__(cls)
    Exception.__init__(error, message)
    error.__dict__.update(state)
    return error


class UrdfError(DqPlannerError):
    """The robot description cannot be turned into a kinematic chain."""


class UnknownLinkError(UrdfError):
    """A base or tip link named by the caller is not in the URDF."""

    def __init__(self, role: str, link: str, known: list[str]) -> None:
        self.role, self.link, self.known = role, link, known
        super().__init__(f'{role} {link!r} is not a link of the URDF '
                         f'(links: {", ".join(sorted(known))})')


class NoChainError(UrdfError):
    """The base link is not an ancestor of the tip link."""

    def __init__(self, base_link: str, tip_link: str) -> None:
        self.base_link, self.tip_link = base_link, tip_link
        super().__init__(f'no kinematic chain from base_link {base_link!r} to tip_link '
                         f'{tip_link!r}: the base link is not an ancestor of the tip link')


class UnsupportedJointError(UrdfError):
    """A joint in the chain is of a kind the planner does not handle."""

    def __init__(self, joint: str, reason: str) -> None:
        self.joint, self.reason = joint, reason
        super().__init__(f'joint {joint!r}: {reason}')


class ConfigError(DqPlannerError, ValueError):
    """A configuration value is out of its allowed range or of the wrong type."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f'{field} = {value!r}: {reason}')


class InvalidInputError(DqPlannerError, ValueError):
    """An input (pose, configuration, request field) is malformed."""

    def __init__(self, field: str, reason: str) -> None:
        self.field, self.reason = field, reason
        super().__init__(f'{field}: {reason}')


class JointLimitError(InvalidInputError):
    """A joint position lies outside the URDF limits by more than the allowed tolerance."""

    def __init__(self, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        super().__init__(f'joint {joint}', f'position {value:.6g} rad is outside its limits '
                         f'[{lower:.6g}, {upper:.6g}]')


class StartStateInCollisionError(DqPlannerError):
    """The start configuration is closer to a collision than the safety distance."""

    def __init__(self, field: str, pair: str) -> None:
        self.field, self.pair = field, pair
        super().__init__(f'{field} is in collision: {pair} (closer than '
                         f'collision.safety_distance)')
