# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The core server's own side: build the robot, warm up, fork core processes on request.

Runs as ``python -m dq_planner.fork_server FD``, started by
:class:`dq_planner.core_server.CoreServer`, which describes the protocol: it serves the
socket FD until it closes. This module imports no ROS.
"""

from __future__ import annotations

import gc
from multiprocessing import reduction
from multiprocessing.connection import Connection
import os
import signal
import socket
import sys
import time

from dq_planner.collision import RobotGeometry
from dq_planner.core_child import Robot, serve, warm_up
from dq_planner.core_server import RobotSpec
from dq_planner.errors import DqPlannerError
from dq_planner.robot import RobotChain
from dq_planner.timing import import_toppra


# How many ends of children the server remembers until asked.
MAX_ENDINGS = 64


def _preload() -> None:
    """Import what the core imports on first use (TOPP-RA): a large part of a second.

    A missing one is left to fail where it is used, with its own message.
    """
    try:
        import_toppra()
    except ImportError:
        pass


def _built(spec: RobotSpec) -> tuple[bool, object]:
    """Return (True, (chain, geometry)) of a spec, or (False, the reason)."""
    try:
        chain = RobotChain(spec.urdf_xml, spec.base_link, spec.tip_link)
        return True, (chain, RobotGeometry(chain, spec.collision, spec.srdf_xml))
    except DqPlannerError as error:
        return False, str(error)
    except Exception as error:
        return False, f'{type(error).__name__}: {error}'


def _words(status: int) -> str:
    """Return a wait status in words."""
    if os.WIFSIGNALED(status):
        return f'was killed by {signal.Signals(os.WTERMSIG(status)).name}'
    return f'exited with code {os.WEXITSTATUS(status)}'


class _Server:
    """The server's state: the warm robot, and how each reaped child ended."""

    def __init__(self, control: socket.socket) -> None:
        self.control = control
        self.connection = Connection(os.dup(control.fileno()))
        self.robot: Robot | None = None
        self.endings: dict[int, str] = {}
        self.builder: tuple[int, Connection] | None = None

    def load(self, chain: RobotChain, geometry: RobotGeometry | None) -> None:
        gc.unfreeze()
        self.robot = Robot(chain, geometry)
        try:
            warm_up(self.robot, True)
        except Exception as error:  # reported to the parent, which raises it
            self.robot = None
            self.connection.send(f'{type(error).__name__}: {error}')
            return
        gc.collect()
        gc.freeze()  # the children's garbage collection leaves these pages shared
        self.connection.send(None)

    def fork_builder(self) -> None:
        """Fork the child that builds the next robot; it imports the URDF parser at once.

        Forked as soon as the server has imported the core, the builder imports yourdfpy
        (trimesh, scipy: about a second) while the node starts, so that the node's robot
        is built as soon as it is named. Neither the parser nor the spheres' fitting ever
        runs in the server.
        """
        parent, child = socket.socketpair()
        pid = os.fork()
        if pid == 0:
            try:
                parent.close()
                self.connection.close()
                self.control.close()
                connection = Connection(child.detach())
                try:  # a missing one fails in the build below, with its own message
                    import scipy.spatial  # noqa: F401
                    import yourdfpy  # noqa: F401
                except ImportError:
                    pass
                connection.send(_built(connection.recv()))
            except (EOFError, OSError):  # the server ended first
                pass
            finally:
                os._exit(0)
        child.close()
        self.builder = (pid, Connection(parent.detach()))

    def build(self, spec: RobotSpec) -> None:
        """Build the robot in the builder child (a new one if it was used)."""
        if self.builder is None:
            self.fork_builder()
        (pid, connection), self.builder = self.builder, None
        with connection:
            try:
                connection.send(spec)
                answer = connection.recv()
            except (EOFError, OSError):
                answer = (False, f'the process building the robot {self.ending(pid)}')
        self.connection.send(answer)

    def spawn(self) -> None:
        parent, child = socket.socketpair()
        pid = os.fork()
        if pid == 0:  # the child: serve on its socket, then end without finalizing
            try:
                parent.close()
                self.connection.close()
                self.control.close()
                serve(Connection(child.detach()), self.robot)
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(0)
        child.close()
        pidfd = os.pidfd_open(pid)
        self.connection.send(pid)
        reduction.sendfds(self.control, [parent.fileno(), pidfd])
        parent.close()
        os.close(pidfd)

    def ending(self, pid: int) -> str:
        end = time.monotonic() + 1.0
        while pid not in self.endings and time.monotonic() < end:
            self.reap()
            time.sleep(0.005)
        return self.endings.pop(pid, 'closed its socket but still runs')

    def reap(self) -> None:
        while True:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            self.endings[pid] = _words(status)
            if len(self.endings) > MAX_ENDINGS:  # children closed normally: nobody asks
                del self.endings[next(iter(self.endings))]


def main() -> None:
    """Serve the socket whose file descriptor is the only argument until it closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    server = _Server(socket.socket(fileno=int(sys.argv[1])))
    # Children are reaped as they end (no zombies), and how each ended is kept.
    signal.signal(signal.SIGCHLD, lambda signum, frame: server.reap())
    server.fork_builder()
    _preload()  # meanwhile: what the warm-up would import, on the machine's other core
    while True:
        try:
            message = server.connection.recv()
        except (EOFError, OSError):
            break
        if message is None:
            break
        kind, payload = message
        if kind == 'robot':
            server.load(*payload)
        elif kind == 'build':
            server.build(payload)
        elif kind == 'spawn':
            server.spawn()
        elif kind == 'ending':
            server.connection.send(server.ending(payload))
    # Nothing is left to finalize here: skip the interpreter's finalization.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == '__main__':
    # Serve from the imported module, so that its children's pickled answers name their
    # modules (dq_planner.core_child), not __main__.
    from dq_planner import fork_server
    fork_server.main()
