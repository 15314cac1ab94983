# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Bounded stress test of a running node: concurrent compute_ik clients and a goal burst.

Starts dq_planner_node on the Panda (its own ROS_DOMAIN_ID, localhost discovery), runs
CLIENTS client processes that each send their share of REQUESTS compute_ik calls
(random reachable targets, one outstanding call per client), then publishes a burst of
goals; reports calls per second, latency percentiles, failures, unanswered calls and the
node's resident memory before and after. Every loop is bounded in count and time.
Usage: python bench/stress.py [--requests N] [--clients K]
"""

from __future__ import annotations

import argparse
import multiprocessing
import signal
import time

from common import ROOT, start_node, wait_for, write_table
import numpy as np
import psutil


CALL_TIMEOUT = 5.0  # [s] after which a call counts as unanswered
HUNG_CLIENTS = []  # client processes that did not exit after their calls and were killed
WARMUP = 200  # calls before the first memory reading


def client_process(index: int, count: int, queue: multiprocessing.Queue) -> None:
    """Send ``count`` compute_ik calls one after another; put (latencies, failures, lost).

    lost lists the positions (0 = first) of the calls that got no response.
    """
    from dq_planner import load_chain
    from dq_planner.ros import conversions as conv
    from dq_planner_interfaces.srv import ComputeIK
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node(f'stress_client_{index}')
    client = node.create_client(ComputeIK, 'compute_ik')
    executor = SingleThreadedExecutor()  # one executor for all calls: cheap for the client
    executor.add_node(node)
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp')
    rng = np.random.default_rng(index)
    client.wait_for_service(timeout_sec=20.0)
    # wait_for_service sees the request side only; a reply sent before the server's reply
    # writer matched this new client is dropped (the DDS discovery race of
    # ros2/rmw_cyclonedds#74). Let discovery settle before the first call.
    time.sleep(0.5)
    latencies, failures, lost = [], 0, []
    for position in range(count):
        request = ComputeIK.Request()
        request.target.pose = conv.matrix_to_pose(
            chain.forward_kinematics(chain.random_configuration(rng)))
        started = time.perf_counter()
        future = client.call_async(request)
        wait_for(executor, future, CALL_TIMEOUT)
        if not future.done():
            lost.append(position)
            client.remove_pending_request(future)
            continue
        latencies.append(time.perf_counter() - started)
        failures += 0 if future.result().success else 1
    queue.put((latencies, failures, lost))
    # Release the node from the executor first: once, after a call without a response, a
    # client spun at 100 % CPU in destroy_node (destroy_when_not_in_use) for the whole run.
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()


def trigger_server() -> None:
    """A do-nothing std_srvs/Trigger service: the floor of an rclpy round trip here."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_srvs.srv import Trigger
    rclpy.init()
    node = rclpy.create_node('stress_trigger')
    node.create_service(Trigger, 'trigger', lambda request, response: response)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    rclpy.try_shutdown()


def sequential_latency(service: str, count: int) -> np.ndarray:
    """Return the round trips [ms] of ``count`` calls, one at a time, to a service."""
    from dq_planner import load_chain
    from dq_planner.ros import conversions as conv
    from dq_planner_interfaces.srv import ComputeIK
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger
    rclpy.init()
    node = rclpy.create_node('stress_sequential')
    kind = Trigger if service == 'trigger' else ComputeIK
    client = node.create_client(kind, service)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client.wait_for_service(timeout_sec=20.0)
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp')
    rng = np.random.default_rng(7)
    latencies = []
    for _ in range(count):
        request = kind.Request()
        if kind is ComputeIK:
            request.target.pose = conv.matrix_to_pose(
                chain.forward_kinematics(chain.random_configuration(rng)))
        started = time.perf_counter()
        future = client.call_async(request)
        wait_for(executor, future, CALL_TIMEOUT)
        latencies.append(time.perf_counter() - started)
    node.destroy_node()
    rclpy.shutdown()
    return 1e3 * np.array(latencies)


def run_clients(clients: int, total: int) -> tuple[list[float], int, list[int], float]:
    """Return (latencies, failures, unanswered positions, wall time) of a concurrent round."""
    context = multiprocessing.get_context('spawn')
    queue = context.Queue()
    share = total // clients
    processes = [context.Process(target=client_process, args=(i, share, queue))
                 for i in range(clients)]
    started = time.perf_counter()
    for process in processes:
        process.start()
    results = [queue.get(timeout=600) for _ in processes]
    wall = time.perf_counter() - started
    for process in processes:
        process.join(timeout=30)
        if process.is_alive():  # hung on its way out: it must not load the next rounds
            process.kill()
            process.join()
            HUNG_CLIENTS.append(process.pid)
    latencies = [x for r in results for x in r[0]]
    return latencies, sum(r[1] for r in results), [x for r in results for x in r[2]], wall


def goal_burst(count: int) -> int:
    """Publish ``count`` goals at once (with a joint state); return trajectories received."""
    from dq_planner import load_chain
    from dq_planner.ros import conversions as conv
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from trajectory_msgs.msg import JointTrajectory
    rclpy.init()
    node = rclpy.create_node('stress_goals')
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp')
    received = []
    node.create_subscription(JointTrajectory, 'joint_trajectory', received.append, 100)
    state = node.create_publisher(conv.JointState, 'joint_states', 10)
    goals = node.create_publisher(PoseStamped, 'goal_pose', 100)
    end = time.monotonic() + 30.0  # discovery, however loaded the machine is
    matched = False
    while not matched and time.monotonic() < end:
        state.publish(conv.joint_state(chain.joint_names, chain.center))
        rclpy.spin_once(node, timeout_sec=0.02)
        matched = (goals.get_subscription_count() > 0
                   and node.count_publishers('joint_trajectory') > 0)
    if not matched:
        raise RuntimeError('the node never matched goal_pose and joint_trajectory in 30 s')
    for _ in range(25):  # the joint state reaches the node's cache
        state.publish(conv.joint_state(chain.joint_names, chain.center))
        rclpy.spin_once(node, timeout_sec=0.02)
    rng = np.random.default_rng(99)
    for _ in range(count):
        goal = chain.forward_kinematics(np.clip(chain.center + rng.uniform(-0.3, 0.3, 7),
                                                chain.lower, chain.upper))
        goals.publish(PoseStamped(pose=conv.matrix_to_pose(goal)))
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        state.publish(conv.joint_state(chain.joint_names, chain.center))
        rclpy.spin_once(node, timeout_sec=0.02)
    node.destroy_node()
    rclpy.shutdown()
    return len(received)


def _resident(process: psutil.Process) -> int:
    """Return the resident set [bytes] of the node and its core processes together."""
    return sum(p.memory_info().rss for p in [process, *process.children(recursive=True)])


def in_process(context, function, *args):
    """Run ``function(*args)`` in a fresh process (rclpy is initialised once per process)."""
    with context.Pool(1) as pool:
        return pool.apply(function, args)


def main() -> None:
    """Run the stress rounds against a fresh node and write bench/results/stress.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--requests', type=int, default=10000)
    parser.add_argument('--clients', type=int, default=4)
    parser.add_argument('--goals', type=int, default=50)
    parser.add_argument('--rounds', type=int, default=10)
    options = parser.parse_args()
    node, log = start_node()
    context = multiprocessing.get_context('spawn')
    trigger = context.Process(target=trigger_server)
    trigger.start()
    try:
        process = psutil.Process(node.pid)
        run_clients(1, WARMUP)
        floor = in_process(context, sequential_latency, 'trigger', 300)
        single = in_process(context, sequential_latency, 'compute_ik', 300)
        before = _resident(process)
        latencies, failures, lost, wall = [], 0, [], 0.0
        # Fresh client processes per round: an rclpy client slows down over thousands of
        # calls through one executor (its task bookkeeping grows), which would measure the
        # client instead of the node. The node runs through all rounds.
        for _ in range(options.rounds):
            round_latencies, round_failures, round_lost, round_wall = run_clients(
                options.clients, options.requests // options.rounds)
            latencies += round_latencies
            failures += round_failures
            lost += round_lost
            wall += round_wall
        after = _resident(process)
        trajectories = goal_burst(options.goals)
        alive = node.poll() is None
    finally:
        trigger.terminate()
        trigger.join(timeout=10)
        node.send_signal(signal.SIGINT)
        code = node.wait(timeout=20)
    write_table('latency', 'Single-client round trip against an empty rclpy service', [
        'service', 'calls', 'p50 [ms]', 'p90 [ms]', 'p99 [ms]', 'p50 / Trigger'], [
        ['std_srvs/Trigger (does nothing)', len(floor), *np.percentile(floor, [50, 90, 99]),
         '1.00'],
        ['compute_ik (random reachable Panda targets)', len(single),
         *np.percentile(single, [50, 90, 99]),
         f'{np.percentile(single, 50) / np.percentile(floor, 50):.2f}']], """
Both measured in this run, one call at a time from one client process (rclpy and Fast DDS
from PyPI, localhost discovery). The Trigger service is the floor of an rclpy round trip on
this machine; compute_ik adds the IK solve (about 0.3 ms in-process, see ik.md).""")
    ms = 1e3 * np.array(latencies)
    rows = [[options.requests, options.clients, f'{len(latencies) / wall:.0f}',
             float(np.percentile(ms, 50)), float(np.percentile(ms, 99)), failures, len(lost),
             f'{before / 2**20:.1f}', f'{after / 2**20:.1f}',
             f'{(after - before) / 2**20:+.1f}', f'{options.goals} -> {trajectories}',
             'yes' if alive else 'NO', code]]
    write_table('stress', 'Stress: concurrent compute_ik clients and a goal burst', [
        'requests', 'client processes', 'calls/s', 'p50 [ms]', 'p99 [ms]', 'failed', 'unanswered',
        'RSS before [MiB]', 'RSS after [MiB]', 'growth [MiB]', 'goal burst -> published',
        'node alive', 'exit code (SIGINT)'], rows, f"""
Targets: random reachable Panda poses (5 ms IK budget, the node's default), one
outstanding call per client process, in {options.rounds} rounds of fresh client processes
against the same node; latency is the client's round trip; calls/s counts the rounds'
wall time including client start-up. "failed" are IK answers without a solution in the
5 ms budget (the 4 clients load the 2 cores too) and BUSY answers (a full request queue;
with one outstanding call per client there are none), "unanswered" calls got no response
within {CALL_TIMEOUT:g} s (their positions in their client's sequence, 0 = first call:
{sorted(lost) or 'none'}; client processes killed for not exiting after their calls:
{len(HUNG_CLIENTS)}). Memory: the resident sets of the node and its three core
processes, summed (shared library pages count once per process), after a {WARMUP}-call
warm-up and after the run. The goal burst publishes {options.goals} goals at once: a newer
goal pre-empts the one being planned, so few trajectories are expected, each the plan of
a goal that was newest when it began.
Node log: {log}""")


if __name__ == '__main__':
    main()
