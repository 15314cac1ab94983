# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures: real URDFs (shipped and from example-robot-data) and their chains."""

import os
from pathlib import Path
import shutil
import sys
import sysconfig
import tempfile
import time

from dq_planner import load_chain
import numpy as np
import pytest


# Every ROS process of the tests keeps discovery on this machine, in a domain of its own
# run (set before rclpy is initialised or any node is started).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = os.environ.get('DQ_PLANNER_TEST_DOMAIN_ID',
                                             str(1 + os.getpid() % 100))
# Sphere fits are cached (dq_planner.sphere_fit): the tests and their nodes keep theirs apart
# from the user's cache, and fit afresh in every run.
os.environ['DQ_PLANNER_CACHE'] = tempfile.mkdtemp(prefix='dq_planner_spheres_')

ROOT = Path(__file__).resolve().parents[1]
NODE_LOG_TAIL = 4000  # [characters] of each node's log shown with a failed test
URDF_DIR = ROOT / 'urdf'
# The PyPI package example-robot-data installs its URDFs under the cmeel prefix.
ERD = Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix/share/example-robot-data'

# (urdf path, base link, tip link) of every arm the core is tested on.
ARMS = {
    'panda': (URDF_DIR / 'panda.urdf', 'panda_link0', 'panda_hand_tcp'),
    'ur5e': (URDF_DIR / 'ur5e.urdf', 'base_link', 'tool0'),
    'erd_panda': (ERD / 'robots/panda_description/urdf/panda.urdf', 'panda_link0',
                  'panda_link8'),
    'erd_ur5': (ERD / 'robots/ur_description/urdf/ur5_robot.urdf', 'base_link', 'tool0'),
}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Add the logs' ends of the nodes a failed test ran with (started by it or still alive)."""
    outcome = yield
    report = outcome.get_result()
    if report.when != 'call' or not report.failed or 'ros_harness' not in sys.modules:
        return
    harness = sys.modules['ros_harness']
    for process in harness.NodeProcess.started:
        if process.alive() or process.started_at >= item.started_at:
            report.sections.append((f'node log {process.log_path}',
                                    process.output()[-NODE_LOG_TAIL:]))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Note when a test starts (its nodes are those started since)."""
    item.started_at = time.monotonic()


@pytest.fixture(scope='session', autouse=True)
def sphere_cache():
    """Remove the run's sphere cache at the end of the session."""
    yield
    shutil.rmtree(os.environ['DQ_PLANNER_CACHE'], ignore_errors=True)


@pytest.fixture(scope='session')
def chains():
    """Return every arm of ARMS loaded as a RobotChain, by name."""
    return {name: load_chain(*spec) for name, spec in ARMS.items()}


@pytest.fixture(scope='session')
def panda(chains):
    """Return the shipped Panda, base to TCP."""
    return chains['panda']


def random_targets(chain, count, seed):
    """Return (configurations, 4x4 tip poses) of random configurations within the limits."""
    rng = np.random.default_rng(seed)
    qs = [chain.random_configuration(rng) for _ in range(count)]
    return qs, [chain.forward_kinematics(q) for q in qs]


@pytest.fixture(scope='session')
def panda_node(tmp_path_factory):
    """One node from the shipped config/panda.yaml, unmodified, for the node test modules."""
    from ros_harness import NodeProcess
    node = NodeProcess(tmp_path_factory.mktemp('panda'), ROOT / 'config/panda.yaml')
    yield node
    assert node.stop() == 0, node.output()


@pytest.fixture(scope='module')
def panda_module_client(panda_node, module_client_factory):
    """One client of the shared Panda node for the module (a new one costs discovery)."""
    from test_node import panda_client
    return panda_client(module_client_factory)


@pytest.fixture
def shipped_panda(panda_node, panda_module_client):
    """The module's client of the shared Panda node, playing the robot at its home pose."""
    from test_node import PANDA_HOME, PANDA_JOINTS
    panda_module_client.play_state(PANDA_JOINTS, PANDA_HOME)
    yield panda_module_client
    assert panda_node.alive(), panda_node.output()


@pytest.fixture(scope='session')
def ros():
    """Initialise rclpy once for the node tests (real DDS, localhost only)."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _clients():
    """Yield a function making test clients; close them all afterwards."""
    from ros_harness import Client
    made = []

    def make(namespace: str = '', node_name: str = 'dq_planner'):
        made.append(Client(namespace, node_name))
        return made[-1]

    yield make
    for client in made:
        client.close()


@pytest.fixture
def client_factory(ros):
    """Return a function making test clients; all are closed after the test."""
    yield from _clients()


@pytest.fixture(scope='module')
def module_client_factory(ros):
    """Return a function making test clients that last the module (discovery takes seconds)."""
    yield from _clients()


@pytest.fixture(scope='module')
def slow_node(tmp_path_factory):
    """A Panda node whose screw loop never gives up on an unreachable goal (for cancels)."""
    from ros_harness import NodeProcess
    node = NodeProcess(tmp_path_factory.mktemp('slow'), ROOT / 'config/panda.yaml',
                       {'planner.stall_iterations': 1000000, 'planner.max_iterations': 10000000,
                        'node.planning_timeout': 30.0, 'node.max_request_timeout': 60.0},
                       namespace='/slow')
    yield node
    assert node.stop() == 0, node.output()
