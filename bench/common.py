# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Shared pieces of the benchmarks: the robots, statistics and the result tables."""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import platform
import subprocess
import sysconfig
import tempfile
import time

from dq_planner import load_chain, RobotChain
import numpy as np


ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench' / 'results'
ERD = Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix/share/example-robot-data/robots'


@dataclass(frozen=True)
class Robot:
    """A benchmark arm: URDF file, chain links and a home pose away from singularities."""

    name: str
    urdf: Path
    base: str
    tip: str
    home: tuple[float, ...] | None = None  # None: the middle of the limits

    def chain(self) -> RobotChain:
        """Load the chain."""
        return load_chain(self.urdf, self.base, self.tip)


ROBOTS = (
    Robot('panda', ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp'),
    Robot('ur5e', ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0',
          (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)),
    Robot('ur5 (example-robot-data)', ERD / 'ur_description/urdf/ur5_robot.urdf', 'base_link',
          'tool0', (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)),
)


class FkJudge:
    """Tip pose errors by yourdfpy's forward kinematics: a judge apart from the project's model."""

    def __init__(self, robot: Robot, joint_names: tuple[str, ...]) -> None:
        """Load the URDF with yourdfpy (no meshes)."""
        import yourdfpy
        self._urdf = yourdfpy.URDF.load(str(robot.urdf), load_meshes=False,
                                        build_collision_scene_graph=False)
        self._robot, self._names = robot, joint_names

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Return the 4x4 tip pose in the base frame at q."""
        self._urdf.update_cfg(dict(zip(self._names, q)))
        return self._urdf.get_transform(self._robot.tip, self._robot.base)

    def reaches(self, q: np.ndarray, target: np.ndarray, tolerances: tuple[float, float]) -> bool:
        """Return whether the tip at q is within (position [m], rotation [rad]) of the target."""
        return all(e <= t for e, t in zip(self.errors(q, target), tolerances))

    def errors(self, q: np.ndarray, target: np.ndarray) -> tuple[float, float]:
        """Return (position error [m], rotation angle [rad]) of the tip at q from a 4x4 target."""
        pose = self.pose(q)
        rotation = pose[:3, :3].T @ target[:3, :3]
        sine = 0.5 * np.linalg.norm([rotation[2, 1] - rotation[1, 2],
                                     rotation[0, 2] - rotation[2, 0],
                                     rotation[1, 0] - rotation[0, 1]])
        angle = float(np.arctan2(sine, 0.5 * (np.trace(rotation) - 1.0)))
        return float(np.linalg.norm(pose[:3, 3] - target[:3, 3])), angle


def start_node(params_file: Path = ROOT / 'config/panda.yaml',
               timeout: float = 60.0) -> tuple[subprocess.Popen, Path]:
    """Start dq_planner_node (localhost discovery); return it and its log once it is ready.

    Ready means the robot and the core processes are loaded (the log says 'robot loaded').
    Runs in this process's ROS_DOMAIN_ID, or one of its own when none is set.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    log = tempfile.NamedTemporaryFile('w', suffix='.log', delete=False)
    node = subprocess.Popen([str(ROOT / 'install/dq_planner/lib/dq_planner/dq_planner_node'),
                             '--ros-args', '--params-file', str(params_file)],
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    path = Path(log.name)
    end = time.monotonic() + timeout
    while 'robot loaded' not in path.read_text() and time.monotonic() < end:
        if node.poll() is not None:
            raise RuntimeError(f'the node exited with {node.returncode}: {path.read_text()}')
        time.sleep(0.2)
    return node, path


def wait_for(executor, future, timeout: float) -> None:
    """Spin ``executor`` until ``future`` is done or ``timeout`` [s] has passed.

    A loop of spin_once, as the shipped demo client waits: rclpy 7.1's
    spin_until_future_complete took 10-17 ms per call here (p50, a do-nothing Trigger
    service in another process) where this loop took 0.6-0.8 ms, and a benchmark must not
    time its own client.
    """
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))


class ServiceClient:
    """A client node of a running dq_planner node: its services by name, called blocking."""

    def __init__(self, name: str, services: dict[str, type]) -> None:
        """Create the node ``name`` and a client per service (name -> type); wait for them."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        rclpy.init()
        self.rclpy, self.node = rclpy, rclpy.create_node(name)
        self.clients = {service: self.node.create_client(kind, service)
                        for service, kind in services.items()}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        for service, kind in services.items():
            self._settle(service, kind)

    def _settle(self, service: str, kind: type, timeout: float = 60.0) -> None:
        """Wait until ``service`` has answered this client once (its empty request).

        A service found is not yet a way back: a response sent before the node matched
        this client's reader is dropped, and the benchmark would count a failure. Every
        service here refuses or ignores an empty request at once (no waypoints, no object,
        no joint state, nothing to apply).
        """
        client = self.clients[service]
        end = time.monotonic() + timeout
        assert client.wait_for_service(timeout_sec=timeout), f'the node has no {service}'
        while time.monotonic() < end:
            future = client.call_async(kind.Request())
            wait_for(self.executor, future, 2.0)
            if future.done():
                return
            client.remove_pending_request(future)
        raise AssertionError(f'{service}: no answer within {timeout} s')

    def call(self, service: str, request, timeout: float = 60.0):
        """Call ``service`` and return the response (None after ``timeout``)."""
        future = self.clients[service].call_async(request)
        wait_for(self.executor, future, timeout)
        return future.result() if future.done() else None

    def close(self) -> None:
        """Destroy the client node."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown()


def stats_ms(seconds: list[float]) -> tuple[float, float, float]:
    """Return (mean, median, 95th percentile) in milliseconds."""
    ms = 1e3 * np.asarray(seconds)
    return float(ms.mean()), float(np.median(ms)), float(np.percentile(ms, 95))


def timed(function, *args, **kwargs):
    """Return (result, seconds) of one call."""
    started = time.perf_counter()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - started


def reference_loop_ms() -> float:
    """Return the best of 5 timings of a fixed loop of 10**6 Python additions [ms].

    A measure of the machine's speed at the moment: tables written on a slow or busy
    machine say so, and runs of different days can be compared by it.
    """
    best = np.inf
    for _ in range(5):
        started, total = time.perf_counter(), 0
        for i in range(1_000_000):
            total += i
        best = min(best, time.perf_counter() - started)
    return 1e3 * best


def write_table(name: str, title: str, header: list[str], rows: list[list], notes: str) -> str:
    """Print a Markdown table and write it to bench/results/NAME.md; return the text."""
    lines = [f'## {title}', '', f'_{time.strftime("%Y-%m-%d %H:%M")} UTC, '
             f'{platform.machine()}, {platform.python_implementation()} '
             f'{platform.python_version()}, commit {COMMIT}; machine speed: 10^6 Python '
             f'additions in {REFERENCE_AT_START:.0f} ms at the start, '
             f'{reference_loop_ms():.0f} ms at the end_', '',
             '| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for row in rows:
        lines.append('| ' + ' | '.join(_cell(v) for v in row) + ' |')
    text = '\n'.join(lines + ['', notes.strip(), ''])
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f'{name}.md').write_text(text)
    print(text)
    return text


def source_commit() -> str:
    """Return the checked-out commit (short), '+changes' when the code differs from it."""
    def git(*args: str) -> str:
        return subprocess.run(['git', *args], cwd=ROOT, capture_output=True, text=True,
                              check=False).stdout.strip()
    commit = git('rev-parse', '--short', 'HEAD') or 'unknown'
    # The tables the benchmarks write, and the prose quoting them, are not the code.
    changed = git('status', '--porcelain', '--untracked-files=no', '--', '.',
                  ':(exclude)bench/results', ':(exclude)*.md')
    return commit + ('+changes' if changed else '')


# The code a benchmark measures: taken when it starts, not when it writes its table.
COMMIT = source_commit()
REFERENCE_AT_START = reference_loop_ms()


def _cell(value) -> str:
    if isinstance(value, float):
        return f'{value:.3g}' if abs(value) < 1000 else f'{value:.0f}'
    return str(value)
