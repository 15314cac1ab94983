# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The core in a child process: same answers as in-process, cancel, errors, restarts."""

import copy
import os
import signal
import threading
import time
import types

from dq_planner import (IkConfig, InvalidInputError, PlannerConfig, PlanStatus, solve_ik,
                        TimingConfig)
from dq_planner.core_child import InternalError
from dq_planner.core_process import CoreProcess
from dq_planner.core_server import CoreProcessError, CoreServer
from dq_planner.ros.pipeline import failure_of
from dq_planner.timing import TimingError
from dq_planner_interfaces.msg import PlannerErrorCode
import numpy as np
import psutil
import pytest


@pytest.fixture(scope='module')
def server(panda):
    made = CoreServer()
    made.load(panda, None)
    yield made
    made.close()


@pytest.fixture(scope='module')
def core(server):
    process = CoreProcess(server, 'test')
    process.wait_ready()
    yield process
    process.close()


def test_ik_answers_equal_the_in_process_ones(core, panda):
    rng = np.random.default_rng(51)
    config = IkConfig(timeout=0.05)
    for _ in range(5):
        target = panda.forward_kinematics(panda.random_configuration(rng))
        remote = core.solve_ik(target, panda.center, config)
        local = solve_ik(panda, target, panda.center, config=config)
        assert remote.success and local.success
        # same seed, same restarts: the same answer unless the clock cut an attempt short
        if remote.attempts == local.attempts:
            assert np.allclose(remote.q, local.q, atol=1e-12)
        assert np.allclose(panda.forward_kinematics(remote.q), target, atol=1e-5)


def test_a_plan_is_timed_and_a_stop_request_cancels_a_long_one(core, panda):
    goal = panda.forward_kinematics(panda.center)
    goal[:3, 3] += [0.1, -0.1, 0.0]
    accelerations = np.full(panda.dof, 5.0)
    plan = core.plan_to_pose(panda.center, goal, PlannerConfig(), 2.0, TimingConfig(),
                             accelerations)
    assert plan.result.success and plan.trajectory is not None
    assert np.allclose(plan.trajectory.positions[-1], plan.result.path[-1])

    stop = threading.Event()
    threading.Timer(0.2, stop.set).start()
    started = time.monotonic()
    # about 1.4 million steps, far beyond 0.2 s; stall detection off so that only a stop ends it
    slow = PlannerConfig(max_linear_step=1e-7, max_iterations=10**8, stall_iterations=10**8)
    plan = core.plan_to_pose(panda.center, goal, slow, 30.0, TimingConfig(), accelerations,
                             should_stop=stop.is_set)
    assert plan.result.status is PlanStatus.CANCELLED and plan.trajectory is None
    assert time.monotonic() - started < 1.0
    # the next call is not affected by the cancel of the previous one
    plan = core.plan_to_pose(panda.center, goal, PlannerConfig(), 2.0, TimingConfig(),
                             accelerations, should_stop=lambda: False)
    assert plan.result.success


def test_bad_input_raises_the_cores_error_and_the_child_keeps_serving(core, panda):
    with pytest.raises(InvalidInputError, match='target: expected a finite 4x4') as caught:
        core.solve_ik(np.full((4, 4), np.nan), panda.center, IkConfig())
    assert caught.value.field == 'target'  # the type and the fields cross the socket
    assert failure_of(caught.value) == (PlannerErrorCode.INVALID_REQUEST, str(caught.value),
                                        None)
    target = panda.forward_kinematics(panda.center)
    assert core.solve_ik(target, panda.center, IkConfig()).success


def test_a_bug_in_the_child_arrives_as_an_internal_error_with_its_traceback(core, panda):
    not_a_config = types.SimpleNamespace(timeout=0.05)  # no 'mode': an AttributeError there
    with pytest.raises(InternalError, match='internal error: AttributeError') as caught:
        core.solve_ik(panda.forward_kinematics(panda.center), panda.center, not_a_config)
    assert 'Traceback' in caught.value.details and 'solve_ik' in caught.value.details
    # what the node makes of it: a planning failure for the client, the traceback in its log
    code, message, logged = failure_of(caught.value)
    assert code == PlannerErrorCode.PLANNING_FAILED and 'internal error' in message
    assert 'Traceback' in logged and 'solve_ik' in logged
    assert core.solve_ik(panda.forward_kinematics(panda.center), panda.center,
                         IkConfig()).success


def test_a_killed_child_is_replaced_on_the_next_call(core, panda):
    old = core.pid
    os.kill(old, signal.SIGKILL)
    assert reaped(old)  # the server may reap it before psutil looks
    target = panda.forward_kinematics(panda.center)
    assert core.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success
    assert core.pid not in (None, old)


def test_a_call_right_after_a_child_died_idle_goes_to_its_replacement(core, panda):
    # The child killed between calls and the next call sent before the server reaped it
    # (plans take milliseconds: the faults benchmark's kill landed after its plan): the
    # call never started, so the replacement serves it. Bug tried: no second attempt (the
    # call failed: 'killed by SIGKILL; a new one is starting').
    target = panda.forward_kinematics(panda.center)
    for _ in range(3):
        old = core.pid
        os.kill(old, signal.SIGKILL)
        assert core.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success
        assert core.pid not in (None, old)


def reaped(pid, timeout=5.0):
    """Whether the process ``pid`` ends and its parent (the server) reaps it in time."""
    end = time.monotonic() + timeout
    while psutil.pid_exists(pid):
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def slow_plan(core, panda, budget):
    """Start a plan that runs its whole budget [s] in a thread; return the thread's outcome."""
    goal = panda.forward_kinematics(panda.center)
    goal[:3, 3] += [0.1, -0.1, 0.0]
    slow = PlannerConfig(max_linear_step=1e-7, max_iterations=10**8, stall_iterations=10**8)
    outcome = {}

    def run():
        started = time.monotonic()
        try:
            core.plan_to_pose(panda.center, goal, slow, budget, TimingConfig(),
                              np.full(panda.dof, 5.0))
        except CoreProcessError as error:
            outcome['error'] = str(error)
        outcome['seconds'] = time.monotonic() - started

    thread = threading.Thread(target=run)
    thread.start()
    return thread, outcome


def test_a_child_killed_in_a_call_is_named_by_its_signal_and_replaced_at_once(core, panda):
    old = core.pid
    thread, outcome = slow_plan(core, panda, 5.0)
    time.sleep(0.5)
    os.kill(old, signal.SIGKILL)
    thread.join(timeout=10.0)
    assert outcome['error'] == 'test process was killed by SIGKILL; a new one is starting'
    assert core.pid not in (None, old)  # started before the next call
    target = panda.forward_kinematics(panda.center)
    assert core.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success


def test_a_stopped_child_fails_the_call_at_its_budget_and_is_replaced(core, panda):
    # Bug tried: the old 10 s grace (the call came back after the SIGSTOP ended, 5 s on).
    old = core.pid
    thread, outcome = slow_plan(core, panda, 1.0)
    time.sleep(0.3)
    os.kill(old, signal.SIGSTOP)
    thread.join(timeout=30.0)
    assert 'did not answer within 1.5 s' in outcome['error'], outcome
    assert outcome['seconds'] < 5.0  # 1.5 s on a quiet machine; not the stopped child's time
    assert reaped(old)  # killed, although stopped
    target = panda.forward_kinematics(panda.center)
    assert core.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success


def test_a_killed_server_is_started_again_when_a_core_must_be_replaced(panda):
    # Issue 20: the server that forks the cores is killed (OOM killer, a stray kill), then
    # a core dies: the next call starts a new server, loads the robot and forks a core.
    # Bug tried: spawn without the restart (the call fails with the server's EOF).
    own = CoreServer()
    own.load(panda, None)
    process = CoreProcess(own, 'orphan')
    try:
        process.wait_ready()
        first_server, first_core = own.pid, process.pid
        os.kill(first_server, signal.SIGKILL)
        psutil.Process(first_server).wait(timeout=5)  # a child of this process
        target = panda.forward_kinematics(panda.center)
        # The running core still serves: it does not need its server.
        assert process.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success
        os.kill(first_core, signal.SIGKILL)
        assert reaped(first_core)  # the server may reap it before psutil looks
        assert process.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success
        assert own.pid != first_server and process.pid not in (None, first_core)
    finally:
        process.close()
        own.close()


def test_close_ends_the_child_and_a_server_that_cannot_warm_up_says_why(server, panda):
    process = CoreProcess(server, 'short-lived')
    process.wait_ready()
    pid = process.pid
    process.close()
    assert reaped(pid)
    broken = copy.copy(panda)
    broken.center = np.zeros(2)  # the warm-up IK fails on a seed of the wrong size
    other = CoreServer()
    try:
        with pytest.raises(CoreProcessError, match='(?s)did not start: .*wrong argument size'):
            other.load(broken, None)
    finally:
        other.close()


def test_a_replacement_is_a_warm_fork_that_shares_the_servers_pages(server, core, panda):
    # A fresh interpreter took 2-9 s to import Pinocchio and load the robot.
    target = panda.forward_kinematics(panda.center)
    old = core.pid
    os.kill(old, signal.SIGKILL)
    assert reaped(old)  # the server may reap it before psutil looks
    started = time.monotonic()
    assert core.solve_ik(target, panda.center, IkConfig(timeout=0.05)).success
    assert time.monotonic() - started < 1.0  # tens of ms on a quiet machine
    child = psutil.Process(core.pid)
    assert child.ppid() == server.pid and core.pid != old
    memory = child.memory_full_info()
    assert memory.pss < 0.6 * memory.rss  # most of its pages are the server's
    assert old not in [c.pid for c in psutil.Process(server.pid).children()]  # reaped


def test_the_node_tells_its_own_failures_from_bad_requests():
    code, message, logged = failure_of(TimingError('no parametrization'))
    assert code == PlannerErrorCode.PLANNING_FAILED and message.startswith('timing failed')
    assert logged == ''  # logged as an error, without a traceback
    code, message, logged = failure_of(KeyError('x'))
    assert code == PlannerErrorCode.PLANNING_FAILED and message == "internal error: KeyError('x')"
    assert 'KeyError' in logged
