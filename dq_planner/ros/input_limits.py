# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Bounds on what a client sends, checked on lengths before anything is converted.

A refusal costs microseconds whatever the size, names the field, and quotes at most
QUOTE_LENGTH characters of the client's string. The interface definitions bound the
node's own messages the same way (a client's serialization refuses more); the checks
here hold for whatever gets through anyway (a raw sender, or sensor_msgs/JointState and
std_msgs/Header, which no bound of ours reaches).
"""

from __future__ import annotations

from collections.abc import Sized

from dq_planner.errors import InvalidInputError
from rclpy.serialization import deserialize_message


# Longest name taken: frame_id, object id, link and joint names [characters].
MAX_NAME_LENGTH = 256
# Most characters of a client's string quoted in a message or a log line.
QUOTE_LENGTH = 64
# Most joints a JointState (a start state, a seed, a joint_states message) may name.
MAX_JOINT_NAMES = 1024
# Allowed contacts per request (the IDL's bound, checked again on the message).
MAX_ALLOWED_CONTACTS = 64
# Seconds between repeats of a log line about dropped topic messages.
LOG_EVERY = 5.0


def quote(text: str) -> str:
    """Return ``text`` quoted, cut to its first QUOTE_LENGTH characters when longer."""
    if len(text) <= QUOTE_LENGTH:
        return repr(text)
    return f'{text[:QUOTE_LENGTH]!r}... ({len(text)} characters)'


def check_name(text: str, field: str) -> str:
    """Return ``text``; raise InvalidInputError naming ``field`` when it is too long."""
    if len(text) > MAX_NAME_LENGTH:
        raise InvalidInputError(field, f'{quote(text)} is longer than {MAX_NAME_LENGTH} '
                                f'characters')
    return text


def check_count(items: Sized, most: int, field: str, what: str, cap: str = '') -> None:
    """Raise InvalidInputError naming ``field`` when ``items`` holds more than ``most``.

    ``cap`` names the parameter that sets ``most`` (empty: a fixed bound).
    """
    if len(items) > most:
        limit = f'{cap} = {most}' if cap else str(most)
        raise InvalidInputError(field, f'{len(items)} {what}, more than {limit}')


def bounded_message(data: bytes, kind: type, most: int, topic: str, logger):
    """Return the message of serialized ``data``, or None (logged) when over ``most`` bytes."""
    if len(data) > most:
        logger.warning(f'{topic}: a message of {len(data)} bytes dropped unread (more than '
                       f'{most}: names are at most {MAX_NAME_LENGTH} characters)',
                       throttle_duration_sec=LOG_EVERY)
        return None
    return deserialize_message(data, kind)
