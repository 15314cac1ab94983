# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The parent's handle on the core server: one warm process that forks the core processes.

The server (``python -m dq_planner.fork_server``) imports the core (Pinocchio, coal, OMPL,
TOPPRA), receives the robot (its chain and collision geometry, pickled), warms the
core up once and freezes its objects for the garbage collector (``gc.freeze``), so that
the children it forks share its pages copy-on-write and start warm: a core process is a
fork, ready in milliseconds. A child that dies or hangs is replaced by another fork, not
by a fresh interpreter importing Pinocchio.

The server is single-threaded (OPENBLAS_NUM_THREADS=1: forking a process with threads
leaves their locks behind), ignores SIGINT and exits when its socket closes. It sends
each child's socket and a pidfd (which the parent signals and polls, with no risk of a
reused pid) over its own socket, and reaps its children as they end (SIGCHLD),
reporting how each ended.
This module imports neither ROS nor the core (Pinocchio, coal): a node starts the server
first thing, so that the server imports the core while the node imports rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import reduction
from multiprocessing.connection import Connection
import os
from pathlib import Path
import select
import signal
import socket
import subprocess
import sys
import threading
from typing import TYPE_CHECKING

from dq_planner.config import CollisionConfig
from dq_planner.errors import DqPlannerError

if TYPE_CHECKING:
    from dq_planner.collision import RobotGeometry
    from dq_planner.robot import RobotChain


# Time for the server to import the core and warm it up on the robot [s]: generous, for a
# loaded machine and a mesh robot.
STARTUP_TIMEOUT = 300.0
# Time for the server to fork a child or report one's end [s].
REQUEST_TIMEOUT = 30.0
# Time a child is given to exit after its socket closed, before SIGKILL [s].
EXIT_WAIT = 2.0
# The directory this dq_planner package was imported from.
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[1])


class CoreProcessError(DqPlannerError):
    """A core process or the server failed (did not start, died, or did not answer)."""


@dataclass(frozen=True)
class RobotSpec:
    """What a robot is built from: the URDF, the chain's ends, the collision settings."""

    urdf_xml: str
    base_link: str
    tip_link: str
    collision: CollisionConfig
    srdf_xml: str = ''


@dataclass
class Child:
    """A forked core process: its pid, its socket, and a pidfd to signal and poll it."""

    pid: int
    connection: Connection
    pidfd: int

    def ended(self) -> bool:
        """Return whether the process has ended."""
        return bool(select.select([self.pidfd], [], [], 0.0)[0])

    def kill(self) -> None:
        """Send SIGKILL (a stopped process too)."""
        try:
            signal.pidfd_send_signal(self.pidfd, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def stop(self) -> None:
        """Close the socket (the child exits), wait briefly, kill it if it does not."""
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.connection.close()
        if not select.select([self.pidfd], [], [], EXIT_WAIT)[0]:
            self.kill()
            select.select([self.pidfd], [], [], EXIT_WAIT)
        os.close(self.pidfd)


class CoreServer:
    """The parent's handle on the server process; thread-safe."""

    def __init__(self) -> None:
        """Start the server process (it imports the core while the caller goes on)."""
        self._lock = threading.Lock()
        self._robot: tuple[RobotChain, RobotGeometry | None] | None = None
        self._launch()

    def build(self, spec: RobotSpec) -> tuple[RobotChain, RobotGeometry]:
        """Return the chain and collision geometry of ``spec``, built in a forked child.

        The URDF parser (yourdfpy, trimesh: about 80 MiB and a second to import) runs
        only there, neither in the caller nor in the server; :meth:`load` then gives the
        server the robot. Raises DqPlannerError for a robot that cannot be built,
        CoreProcessError when the server fails.
        """
        with self._lock:
            try:
                self._connection.send(('build', spec))
                ok, payload = self._answer(STARTUP_TIMEOUT)
            except (EOFError, OSError):
                self._stop()
                raise CoreProcessError('the core server ended while building the robot; see '
                                       'its output above') from None
            if not ok:
                raise DqPlannerError(payload)
            return payload

    def load(self, chain: RobotChain, geometry: RobotGeometry | None) -> None:
        """Give the server the robot and wait until it is warm; raises CoreProcessError."""
        with self._lock:
            self._robot = (chain, geometry)
            self._load()

    def spawn(self, name: str) -> Child:
        """Fork a core process; a server that died is started again (slow) first."""
        with self._lock:
            try:
                return self._spawn()
            except (EOFError, OSError):
                self._restart()
                return self._spawn()

    def ending(self, pid: int) -> str:
        """Return how the child ``pid`` ended, in words (waits up to a second for it)."""
        with self._lock:
            try:
                self._connection.send(('ending', pid))
                return self._answer(REQUEST_TIMEOUT)
            except (EOFError, OSError, CoreProcessError):
                return 'ended (how is unknown: the core server is gone)'

    @property
    def pid(self) -> int:
        """The server's process id."""
        return self._process.pid

    def close(self) -> None:
        """Stop the server (its children end when their sockets close)."""
        with self._lock:
            self._stop()

    # -- the parent side --------------------------------------------------------------
    def _launch(self) -> None:
        parent, child = socket.socketpair()
        # The server imports this very package (with its compiled step_kernel): its parent
        # directory goes first on the path, and -P keeps the working directory off it.
        path = os.pathsep.join(filter(None, (_PACKAGE_ROOT, os.environ.get('PYTHONPATH'))))
        self._process = subprocess.Popen(
            [sys.executable, '-P', '-m', 'dq_planner.fork_server', str(child.fileno())],
            pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL,
            env=dict(os.environ, PYTHONPATH=path, OPENBLAS_NUM_THREADS='1'))
        child.close()
        self._socket = parent
        self._connection = Connection(os.dup(parent.fileno()))

    def _load(self) -> None:
        try:
            self._connection.send(('robot', self._robot))
            answer = self._answer(STARTUP_TIMEOUT)
        except (EOFError, OSError) as error:
            self._stop()
            raise CoreProcessError(f'the core server ended while loading the robot '
                                   f'({error or "its socket closed"}); see its output '
                                   f'above') from None
        except CoreProcessError:
            self._stop()
            raise CoreProcessError(f'the core server did not load the robot within '
                                   f'{STARTUP_TIMEOUT:.0f} s (an overloaded machine?)') from None
        if answer is not None:
            raise CoreProcessError(f'core processes did not start: {answer}')

    def _spawn(self) -> Child:
        if self._robot is None:
            raise CoreProcessError('no robot loaded into the core server')
        self._connection.send(('spawn', None))
        pid = self._answer(REQUEST_TIMEOUT)
        connection_fd, pidfd = reduction.recvfds(self._socket, 2)
        return Child(pid, Connection(connection_fd), pidfd)

    def _answer(self, timeout: float):
        if not self._connection.poll(timeout):
            raise CoreProcessError(f'the core server did not answer within {timeout:.0f} s')
        return self._connection.recv()

    def _restart(self) -> None:
        self._stop()
        self._launch()
        self._load()

    def _stop(self) -> None:
        try:
            self._connection.send(None)
        except OSError:
            pass
        self._connection.close()
        self._socket.close()
        try:
            self._process.wait(timeout=EXIT_WAIT)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait(timeout=EXIT_WAIT)
