# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Through the node: goal_pose to joint_trajectory, against an empty service's round trip.

Starts dq_planner_node from the shipped config/panda.yaml (self-collision on, as shipped;
localhost discovery, its own ROS_DOMAIN_ID) and a do-nothing std_srvs/Trigger service.
One client process publishes joint_states at the middle of the limits and then, one goal
at a time, a goal_pose and waits for the joint_trajectory it answers with; the latency is
from the publish to the trajectory's arrival. Goals are the tip poses of random
self-collision-free configurations; each is sorted by the motion the pipeline gives it in
this process (the node plans the same goal from the same state). The Trigger round trip
(300 calls, same run) is the floor of a request and an answer over rclpy here.
Usage: python bench/goal_latency.py [--goals N]
"""

from __future__ import annotations

import argparse
import multiprocessing
import signal
import time

from common import ROOT, start_node, write_table
from dq_planner import load_chain, PlannerConfig
from dq_planner.config import CollisionConfig
from dq_planner.motion import Motion, plan_motion
from dq_planner.params_file import geometry_from_params_file
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene
import numpy as np
from stress import in_process, sequential_latency, trigger_server


WAIT = 3.0  # [s] for a trajectory before the goal counts as unanswered
TARGET = 50.0  # [ms] over the Trigger round trip, the target for the p95


def goals_and_motions(count: int, seed: int) -> tuple[list[np.ndarray], list[Motion | None]]:
    """Return goals (4x4) and the motion the pipeline gives each from the middle."""
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp')
    geometry = geometry_from_params_file(ROOT / 'config/panda.yaml', chain)
    avoidance = Avoidance(geometry.scene(PlanningScene()), CollisionConfig())
    rng = np.random.default_rng(seed)
    goals, motions = [], []
    while len(goals) < count:
        q = chain.random_configuration(rng)
        if avoidance.scene.clearance(q) <= 0.01:
            continue
        goal = chain.forward_kinematics(q)
        plan = plan_motion(chain, chain.center, goal, PlannerConfig(), None, avoidance,
                           deadline=time.perf_counter() + 1.0)
        goals.append(goal)
        motions.append(plan.motion if plan.result.success else None)
    return goals, motions


def goal_round_trips(goals: list[np.ndarray]) -> list[float | None]:
    """Publish each goal after the last answer; return its latency [ms] or None."""
    from dq_planner.ros import conversions as conv
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import JointTrajectory
    rclpy.init()
    node = rclpy.create_node('goal_latency')
    chain = load_chain(ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp')
    arrivals = []
    node.create_subscription(JointTrajectory, 'joint_trajectory',
                             lambda _: arrivals.append(time.perf_counter()), 10)
    state = node.create_publisher(conv.JointState, 'joint_states', 10)
    publisher = node.create_publisher(PoseStamped, 'goal_pose', 10)
    node.create_timer(0.02, lambda: state.publish(
        conv.joint_state(chain.joint_names, chain.center)))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + 3.0  # discovery, and the node's joint state
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    latencies = []
    for goal in goals:
        before = len(arrivals)
        started = time.perf_counter()
        publisher.publish(PoseStamped(pose=conv.matrix_to_pose(goal)))
        while len(arrivals) == before and time.perf_counter() - started < WAIT:
            executor.spin_once(timeout_sec=0.005)
        latencies.append(1e3 * (arrivals[before] - started) if len(arrivals) > before
                         else None)
        end = time.monotonic() + 0.05  # a late answer to this goal must not count for the next
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return latencies


def main() -> None:
    """Measure both and write bench/results/goal_latency.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=300)
    parser.add_argument('--seed', type=int, default=11)
    options = parser.parse_args()
    goals, motions = goals_and_motions(options.goals, options.seed)
    node, log = start_node(ROOT / 'config/panda.yaml')
    context = multiprocessing.get_context('spawn')
    trigger = context.Process(target=trigger_server)
    trigger.start()
    try:
        floor = in_process(context, sequential_latency, 'trigger', 300)
        latencies = in_process(context, goal_round_trips, goals)
    finally:
        trigger.terminate()
        trigger.join(timeout=10)
        node.send_signal(signal.SIGINT)
        node.wait(timeout=20)
    floor_p95 = float(np.percentile(floor, 95))
    rows = [['std_srvs/Trigger round trip (does nothing)', len(floor), len(floor),
             float(np.percentile(floor, 50)), floor_p95, '']]
    groups = (('goal_pose -> joint_trajectory, SCREW goals', (Motion.SCREW,)),
              ('goal_pose -> joint_trajectory, SCREW_DETOUR goals', (Motion.SCREW_DETOUR,)),
              ('goal_pose -> joint_trajectory, JOINT goals', (Motion.JOINT,)),
              ('goal_pose -> joint_trajectory, all goals', tuple(Motion) + (None,)))
    for name, kinds in groups:
        picked = [ms for ms, motion in zip(latencies, motions) if motion in kinds]
        answered = [ms for ms in picked if ms is not None]
        if not answered:
            continue
        p95 = float(np.percentile(answered, 95))
        rows.append([name, len(picked), len(answered), float(np.median(answered)), p95,
                     f'{p95 - floor_p95:+.1f}'])
    write_table('goal_latency', 'Through the node: goal_pose to joint_trajectory', [
        'round trip', 'sent', 'answered', 'p50 [ms]', 'p95 [ms]', 'p95 - Trigger p95 [ms]'],
        rows, f"""
{options.goals} goals (seed {options.seed}), one at a time, the next after the answer to
the last; the node from the shipped config/panda.yaml (self-collision checked, the
trajectory contract and its collision check on every answer), the state at the middle of
the limits. Goals are grouped by the motion dq_planner's pipeline gives them from that
state in the benchmark's own process. Target: the p95 of goal_pose to joint_trajectory
within {TARGET:g} ms of the Trigger round trip's p95 (both measured here, in this run).
A goal counts as unanswered after {WAIT:g} s. Node log: {log}""")


if __name__ == '__main__':
    main()
