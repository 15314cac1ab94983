# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One warm process that forks the core processes: one start-up, replacements in ms.

The server (``python -m dq_planner.core_server``) imports the core (Pinocchio, coal,
OMPL, TOPPRA), receives the robot (its chain and collision geometry, pickled), warms the
core up once and freezes its objects for the garbage collector (``gc.freeze``), so that
the children it forks share its pages copy-on-write and start warm: a core process is a
fork, ready in milliseconds. A child that dies or hangs is replaced by another fork, not
by a fresh interpreter importing Pinocchio.

The server is single-threaded (OPENBLAS_NUM_THREADS=1: forking a process with threads
leaves their locks behind), ignores SIGINT and exits when its socket closes. It sends
each child's socket and a pidfd (which the parent signals and polls, with no risk of a
reused pid) over its own socket, and reaps its children as they end (SIGCHLD),
reporting how each ended.
This module imports no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
import gc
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
import time

from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.core_child import Robot, serve, warm_up
from dq_planner.errors import DqPlannerError
from dq_planner.robot import RobotChain


# Time for the server to import the core and warm it up on the robot [s]: generous, for a
# loaded machine and a mesh robot.
STARTUP_TIMEOUT = 300.0
# Time for the server to fork a child or report one's end [s].
REQUEST_TIMEOUT = 30.0
# Time a child is given to exit after its socket closed, before SIGKILL [s].
EXIT_WAIT = 2.0
# How many ends of children the server remembers until asked.
MAX_ENDINGS = 64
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
            [sys.executable, '-P', '-m', 'dq_planner.core_server', str(child.fileno())],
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


# -- the server side ------------------------------------------------------------------
def _preload() -> None:
    """Import what the core imports on first use (TOPP-RA, OMPL): a second of start-up.

    A missing one is left to fail where it is used, with its own message.
    """
    try:
        import ompl.base  # noqa: F401
        import ompl.geometric  # noqa: F401
        import toppra.algorithm  # noqa: F401
        import toppra.constraint  # noqa: F401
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

    def build(self, spec: RobotSpec) -> None:
        """Build the robot in a forked child (the parser stays out of the server)."""
        parent, child = socket.socketpair()
        pid = os.fork()
        if pid == 0:
            try:
                parent.close()
                connection = Connection(child.detach())
                connection.send(_built(spec))
            finally:
                os._exit(0)
        child.close()
        _preload()  # meanwhile: what the warm-up would import, on the machine's other core
        with Connection(parent.detach()) as connection:
            try:
                answer = connection.recv()
            except EOFError:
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
    # OMPL's nanobind bindings report "leaked" objects when the interpreter finalizes,
    # into the node's log: nothing is left to finalize here, so skip it.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == '__main__':
    # Serve from the imported module, so that its children's pickled answers name their
    # modules (dq_planner.core_child), not __main__.
    from dq_planner import core_server
    core_server.main()
