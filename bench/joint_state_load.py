# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Planning through the node while joint_states stream in, against planning in-process.

Starts dq_planner_node on the Panda (localhost discovery, its own ROS_DOMAIN_ID) and,
for each joint-state rate, a publisher process at that rate and a client process that
calls plan_to_pose on the same goals (start state in the request, so the stream is pure
load). The baseline is the same plans (planning and timing) run in this process without
ROS, under the same load. Robots publish joint states at 100-500 Hz.
Usage: python bench/joint_state_load.py [--goals N] [--rates 0,250,500]
"""

from __future__ import annotations

import argparse
import multiprocessing
import signal
import time

from common import ROOT, start_node, stats_ms, wait_for, write_table
from dq_planner import load_chain, plan_to_pose
from dq_planner.timing import time_parametrize
import numpy as np


TIP = 'panda_hand_tcp'
ACCELERATION = 5.0  # [rad/s^2], config/panda.yaml's default_acceleration_limit


def goals(count: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Return (start, goal poses): random configurations within 0.5 rad of the middle."""
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', TIP)
    rng = np.random.default_rng(11)
    poses = [chain.forward_kinematics(np.clip(chain.center + rng.uniform(-0.5, 0.5, chain.dof),
                                              chain.lower, chain.upper))
             for _ in range(count)]
    return chain.center, poses


def publisher(rate: float, stop: multiprocessing.Event) -> None:
    """Publish the middle configuration on joint_states at ``rate`` Hz until stopped."""
    from dq_planner.ros import conversions as conv
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('load_joint_states')
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', TIP)
    pub = node.create_publisher(JointState, 'joint_states', 10)
    message = conv.joint_state(chain.joint_names, chain.center)
    node.create_timer(1.0 / rate, lambda: pub.publish(message))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()


def client(count: int) -> tuple[list[float], int]:
    """Return (round trips [s], failures) of plan_to_pose on the goals, one at a time."""
    from dq_planner.ros import conversions as conv
    from dq_planner_interfaces.srv import PlanToPose
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node('load_client')
    service = node.create_client(PlanToPose, 'plan_to_pose')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    service.wait_for_service(timeout_sec=30.0)
    time.sleep(0.5)  # let the reply writer match (see stress.py)
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', TIP)
    start, poses = goals(count)
    seconds, failures = [], 0
    for pose in poses:
        request = PlanToPose.Request(goal=PoseStamped(pose=conv.matrix_to_pose(pose)),
                                     start_state=conv.joint_state(chain.joint_names, start))
        started = time.perf_counter()
        future = service.call_async(request)
        wait_for(executor, future, 10.0)
        seconds.append(time.perf_counter() - started)
        failures += 0 if future.done() and future.result().success else 1
    node.destroy_node()
    rclpy.shutdown()
    return seconds, failures


def in_process(count: int) -> tuple[list[float], int]:
    """Return (seconds, failures) of the same plans and timing run here, without ROS."""
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', TIP)
    start, poses = goals(count)
    plan_to_pose(chain, start, poses[0])  # warm up, as the node's children do
    seconds, failures = [], 0
    for pose in poses:
        started = time.perf_counter()
        result = plan_to_pose(chain, start, pose)
        if result.success:
            time_parametrize(result.path, chain.velocity_limits,
                             np.full(chain.dof, ACCELERATION))
        seconds.append(time.perf_counter() - started)
        failures += 0 if result.success else 1
    return seconds, failures


def main() -> None:
    """Measure every rate against one node and write bench/results/joint_state_load.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=30)
    parser.add_argument('--rates', default='0,250,500')
    options = parser.parse_args()
    rates = [float(r) for r in options.rates.split(',')]
    node, log = start_node()
    context = multiprocessing.get_context('spawn')
    rows = []
    try:
        for rate in rates:
            stop = context.Event()
            stream = context.Process(target=publisher, args=(rate, stop)) if rate else None
            if stream:
                stream.start()
                time.sleep(2.0)
            # The baseline runs under the same load: the stream and the node receiving it.
            baseline, baseline_failures = in_process(options.goals)
            with context.Pool(1) as pool:
                seconds, failures = pool.apply(client, (options.goals,))
            if stream:
                stop.set()
                stream.join(timeout=10)
            for where, times, failed in (('in-process, no ROS', baseline, baseline_failures),
                                         ('node, plan_to_pose round trip', seconds, failures)):
                mean, median, p95 = stats_ms(times)
                rows.append([where, f'{rate:g}', options.goals, failed, mean, median, p95,
                             f'{median / (1e3 * np.median(baseline)):.2f}'])
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=20)
    write_table('joint_state_load', 'Planning while joint_states stream in', [
        'where', 'joint_states [Hz]', 'plans', 'failed', 'mean [ms]', 'median [ms]',
        'p95 [ms]', 'median / in-process'], rows, f"""
Goals: {options.goals} tip poses of random Panda configurations within 0.5 rad of the
middle of the limits, each planned from the middle (start state in the request). Each
rate's in-process baseline (planning and timing, no ROS) runs while the same stream flows
to the node, so both see the same CPU load. The node round trip adds the rclpy service call
(about 8 ms here, see latency.md) and the pickling to and from the core process, which
plans with an interpreter of its own. Node log: {log}""")


if __name__ == '__main__':
    main()
