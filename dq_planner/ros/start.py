# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The dq_planner_node executable: the core server starts before the node is imported.

The server imports the core (Pinocchio, coal, OMPL, TOPP-RA) and waits for the robot in
its own process while this one imports rclpy and the node (:mod:`dq_planner.ros.node`),
so that start-up takes the longer of the two, not their sum. This module imports
neither: only the server's handle.
"""

from __future__ import annotations

import sys

from dq_planner.core_server import CoreServer


def runs_node(argv: list[str]) -> bool:
    """Return whether the arguments run the node (not --help, -h or --describe)."""
    return argv[:1] not in (['--help'], ['-h'], ['--describe'])


def main(args: list[str] | None = None) -> int:
    """Start the core server, then run the node (see :func:`dq_planner.ros.node.main`)."""
    argv = sys.argv[1:] if args is None else args
    server = CoreServer() if runs_node(argv) else None
    try:
        from dq_planner.ros import node
    except BaseException:
        if server is not None:
            server.close()
        raise
    return node.main(args, server)
