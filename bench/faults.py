# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Fault probes through a running node, as a careless or hostile client would send them.

Starts dq_planner_node from the shipped, unmodified config/panda.yaml (localhost
discovery, its own ROS_DOMAIN_ID) and runs each probe from a real rclpy client: a goal
storm, a bad goal before a storm, oversized requests and topics, a joint-state flood, a
stopped and a killed core process, concurrent scene edits, parameter attacks, and a
SIGTERM with a move_to_pose goal in flight (a second node). Each probe prints held or
failed with its figures; arrival poses are judged by yourdfpy's FK (the tests' model),
and the node group's memory (the node and its core processes, proportional set size) is
read before and after. Usage: python bench/faults.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from action_msgs.msg import GoalStatus
from common import ROOT, write_table

sys.path.insert(0, str(ROOT / 'test'))
from dq_planner_interfaces.action import MoveToPose  # noqa: E402
from dq_planner_interfaces.msg import CollisionObject  # noqa: E402
from dq_planner_interfaces.srv import (ApplyPlanningScene, ComputeIK,  # noqa: E402
                                       PlanCartesianPath, PlanToPose)
from geometry_msgs.msg import Pose  # noqa: E402
import numpy as np  # noqa: E402
import psutil  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
import rclpy  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from ros_harness import Client, NodeProcess, stamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from shape_msgs.msg import SolidPrimitive  # noqa: E402
from test_node import PANDA_HOME, PANDA_JOINTS, tcp_pose  # noqa: E402

PARAMS = ROOT / 'config/panda.yaml'
BIG = 1_000_000
ROWS: list[list] = []


def goal_at(dx: float, dz: float) -> np.ndarray:
    """The tip pose at PANDA_HOME moved by (dx, 0, dz) [m], in the base frame."""
    goal = tcp_pose(PANDA_HOME)
    goal[:3, 3] += [dx, 0.0, dz]
    return goal


def reaches(msg, goal, tolerance=5e-4) -> bool:
    """Whether a trajectory ends at ``goal`` by yourdfpy's FK."""
    end = tcp_pose(np.array(msg.points[-1].positions))
    return bool(np.linalg.norm(end[:3, 3] - goal[:3, 3]) < tolerance)


def ik_latency(client: Client, count: int = 10) -> float:
    """Median compute_ik answer time [ms] for a reachable target."""
    times = []
    for _ in range(count):
        started = time.perf_counter()
        client.call('compute_ik', ComputeIK.Request(target=stamped(goal_at(0.1, -0.1), ''),
                                                    timeout=0.5))
        times.append(time.perf_counter() - started)
    return 1e3 * float(np.median(times))


def group_memory(process: psutil.Process) -> tuple[float, float, str]:
    """(summed PSS, summed USS) [MiB] of a process and its children, and each one's USS.

    PSS (shared pages divided among the processes mapping them) is the footprint; it moves
    with whatever else maps the same libraries. USS (pages of one process alone) is what
    grows.
    """
    pss = uss = 0.0
    each = []
    for p in [process] + process.children(recursive=True):
        try:
            info = p.memory_full_info()
        except psutil.NoSuchProcess:
            continue
        pss, uss = pss + info.pss / 2**20, uss + info.uss / 2**20
        each.append(f'{info.uss / 2**20:.0f}')
    return pss, uss, '+'.join(each)


def row(probe: str, held: bool, figures: str) -> None:
    """Record and print one probe's outcome."""
    ROWS.append([probe, 'held' if held else 'FAILED', figures])
    print(f'{probe}: {"held" if held else "FAILED"} ({figures})', flush=True)


def wait_quiet(client: Client, seconds: float = 1.0) -> None:
    """Wait until no trajectory has arrived for ``seconds`` [s]."""
    count, since = len(client.trajectories), time.monotonic()
    while time.monotonic() - since < seconds:
        time.sleep(0.02)
        if len(client.trajectories) != count:
            count, since = len(client.trajectories), time.monotonic()


# -- the probes -----------------------------------------------------------------------
def storm(client: Client, baseline_ms: float) -> None:
    """200 goals at 100 Hz, each a little apart; which plans were published, and when."""
    goals = [goal_at(0.12 * (i % 2) - 0.06, 0.001 * i - 0.1) for i in range(200)]
    before, sent, arrived = len(client.trajectories), [], []
    for goal in goals:
        client.goal_pub.publish(stamped(goal, 'panda_link0'))
        sent.append(time.monotonic())
        end = sent[-1] + 0.01
        while time.monotonic() < end:
            while len(client.trajectories) > before + len(arrived):
                arrived.append(time.monotonic())
            time.sleep(0.0005)
    end = time.monotonic() + 10.0
    while time.monotonic() < end and not (
            client.trajectories[before:] and reaches(client.trajectories[-1], goals[-1])):
        while len(client.trajectories) > before + len(arrived):
            arrived.append(time.monotonic())
        time.sleep(0.0005)
    while len(client.trajectories) > before + len(arrived):
        arrived.append(time.monotonic())
    # Published more than 5 ms after the newer goal reached the node: seen from here, the
    # trajectory arrives later than 5 ms plus two DDS hops (the goal's way to the node and
    # the trajectory's back) after the newer goal was sent; two hops are taken as the
    # median compute_ik round trip before the probes (which also holds a 0.3 ms IK solve).
    late, hops = [], 1e-3 * baseline_ms
    for msg, at in zip(client.trajectories[before:], arrived):
        k = next((i for i, g in enumerate(goals) if reaches(msg, g)), None)
        if k is not None and k + 1 < len(goals) and at > sent[k + 1] + 0.005 + hops:
            late.append(1e3 * (at - sent[k + 1] - hops))
    last = bool(client.trajectories[before:]) and reaches(client.trajectories[-1], goals[-1])
    after = ik_latency(client)
    published = len(client.trajectories) - before
    row('goal storm (200 at 100 Hz)', not late and last and after <= 2 * baseline_ms,
        f'{published} published, {len(late)} more than 5 ms after a newer goal reached the '
        f'node'
        f'{f" (up to {max(late):.0f} ms)" if late else ""}; last goal reached: {last}; '
        f'compute_ik {after:.1f} ms after, {baseline_ms:.1f} ms before')


def bad_goal_then_storm(client: Client) -> None:
    """A goal in an unknown frame, 50 goals at 100 Hz, then one goal: is it planned."""
    client.goal_pub.publish(stamped(goal_at(0.1, -0.1), 'no_such_link'))
    time.sleep(0.3)
    for i in range(50):
        client.goal_pub.publish(stamped(goal_at(0.1 * (i % 2) - 0.05, -0.1), 'panda_link0'))
        time.sleep(0.01)
    wait_quiet(client)
    before, last = len(client.trajectories), goal_at(0.05, 0.05)
    client.goal_pub.publish(stamped(last, 'panda_link0'))
    end = time.monotonic() + 10.0
    while len(client.trajectories) == before and time.monotonic() < end:
        time.sleep(0.01)
    served = len(client.trajectories) > before and reaches(client.trajectories[-1], last)
    row('bad goal, 50 goals at 100 Hz, a goal', served, f'the last goal planned: {served}')


def box(object_id: str = 'box', frame: str = 'panda_link0') -> CollisionObject:
    """A 10 cm box 2 m away from the base (clear of the robot)."""
    msg = CollisionObject(id=object_id, operation=CollisionObject.ADD)
    msg.header.frame_id = frame
    msg.pose.orientation.w = 1.0
    msg.pose.position.x = 2.0
    pose = Pose()
    pose.orientation.w = 1.0
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.1, 0.1, 0.1])]
    msg.primitive_poses = [pose]
    return msg


# Another client, in a process of its own (a client in this one would share this process's
# interpreter with the probes' own serialization): compute_ik until the file appears.
OTHER_CLIENT = """
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import numpy as np
import rclpy
from ros_harness import Client, stamped
from dq_planner_interfaces.srv import ComputeIK
rclpy.init()
client = Client()
client.wait_ready()
goal = np.array(json.loads(sys.argv[3]))
request = ComputeIK.Request(target=stamped(goal, ''), timeout=0.5)
print('ready', flush=True)
latencies = []
while not Path(sys.argv[1]).exists():
    started = time.perf_counter()
    client.call('compute_ik', request)
    latencies.append(time.perf_counter() - started)
print(json.dumps(latencies), flush=True)
client.close()
rclpy.shutdown()
"""


def oversized(client: Client, baseline_ms: float) -> None:
    """Each oversized request's answer time, with another client's compute_ik meanwhile."""
    names = [f'j{i}' for i in range(100_000)]
    many = JointState(name=names, position=[0.0] * len(names))
    target = stamped(goal_at(0.1, -0.1), 'panda_link0')
    requests = [
        ('compute_ik', 'frame_id of 1 MB', ComputeIK.Request(
            target=stamped(goal_at(0.1, -0.1), 'x' * BIG)), 'frame_id'),
        ('compute_ik', 'seed of 100 000 joints', ComputeIK.Request(target=target, seed=many),
         'seed.name'),
        ('plan_to_pose', 'start_state of 100 000 joints',
         PlanToPose.Request(goal=target, start_state=many), 'start_state.name'),
        ('apply_planning_scene', 'object id of 1 MB',
         ApplyPlanningScene.Request(collision_objects=[box('i' * BIG)]), '.id'),
        ('apply_planning_scene', 'object frame_id of 1 MB',
         ApplyPlanningScene.Request(collision_objects=[box(frame='f' * BIG)]),
         'collision_objects[0].header.frame_id'),
    ]
    stop = Path(tempfile.mkdtemp()) / 'stop'
    other = subprocess.Popen([sys.executable, '-c', OTHER_CLIENT, str(stop),
                              str(ROOT / 'test'), json.dumps(goal_at(0.1, -0.1).tolist())],
                             stdout=subprocess.PIPE, text=True)
    assert other.stdout.readline().strip() == 'ready'
    time.sleep(1.0)
    for service, what, request, field in requests:
        started = time.perf_counter()
        serialize_message(request)  # what the client's own serialization costs
        own = time.perf_counter() - started
        started = time.perf_counter()
        response = client.call(service, request)
        ms = 1e3 * (time.perf_counter() - started - own)
        named = field in response.message and len(response.message) < 400
        row(f'{service}: {what}', not response.success and named and ms < 100.0,
            f'refused in {ms:.1f} ms after the client serialized it ({1e3 * own:.0f} ms), '
            f'field named: {named}, {len(response.message)} characters')
    for service, what, request in (
            ('apply_planning_scene', '65 objects',
             ApplyPlanningScene.Request(collision_objects=[box()] * 65)),
            ('plan_cartesian_path', '100 000 waypoints',
             PlanCartesianPath.Request(waypoints=[target] * 100_000))):
        started = time.perf_counter()
        try:
            client.call_async(service, request)
            refused = False
        except Exception:  # the interface's bound: the client's serialization refuses it
            refused = True
        ms = 1e3 * (time.perf_counter() - started)
        row(f'{service}: {what}', refused, "refused by the client's own middleware "
            f'(the interface bound) after {ms:.0f} ms: {refused}')
    # A nested list over its bound: the client's middleware prints "array size exceeds
    # upper bound" and never sends it (the call never completes); the node never sees it.
    started = time.perf_counter()
    future = client.call_async('apply_planning_scene', ApplyPlanningScene.Request(
        collision_objects=[_many_primitives(BIG)]))
    ms = 1e3 * (time.perf_counter() - started)
    time.sleep(2.0)
    row('apply_planning_scene: an object of 1 000 000 primitives', not future.done(),
        f"not sent by the client's middleware (the interface bound) after {ms:.0f} ms of "
        f'its own conversion; no answer (the node never saw it): {not future.done()}')
    stop.touch()
    latencies = json.loads(other.communicate(timeout=60)[0].strip().splitlines()[-1])
    worst = 1e3 * max(latencies)
    row("another client's compute_ik meanwhile", worst <= 2 * max(baseline_ms, 10.0),
        f'{len(latencies)} calls, median {1e3 * np.median(latencies):.1f} ms, worst '
        f'{worst:.1f} ms; {baseline_ms:.1f} ms before (judged against 2x)')


def _many_primitives(count: int) -> CollisionObject:
    msg = box()
    msg.primitives = msg.primitives * count
    msg.primitive_poses = msg.primitive_poses * count
    return msg


def topic_floods(client: Client, node: NodeProcess, baseline_ms: float) -> None:
    """Oversized topic messages and joint-state floods; compute_ik meanwhile."""
    raw = client.node.create_publisher(CollisionObject, 'collision_object', 10)
    raw.publish(serialize_message(box(frame='f' * BIG)))
    names = [f'joint_{i}' for i in range(100_000)]
    big = JointState(name=names, position=[0.0] * len(names))
    for _ in range(50):
        client.state_pub.publish(big)
        time.sleep(0.005)
    first = ik_latency(client, 1)
    time.sleep(0.5)  # Fast DDS reassembles the 50 messages of 1.5 MB meanwhile
    settled = ik_latency(client, 1)
    for k in range(10_000):  # 3 million names never seen before, 300 per message
        fresh = [f'n{k}_{i}' for i in range(300)]
        client.state_pub.publish(JointState(name=fresh, position=[0.0] * 300))
        if k % 100 == 0:
            client.call('compute_ik', ComputeIK.Request(target=stamped(goal_at(0.1, -0.1), ''),
                                                        timeout=0.5))
    client.play_state(PANDA_JOINTS, PANDA_HOME)
    after = ik_latency(client)
    dropped = 'collision_object: a message of' in node.output()
    row('joint_states: 50 x 100 000 names, then 3 million new names',
        settled <= 2 * baseline_ms and after <= 2 * baseline_ms,
        f'compute_ik {first:.1f} ms right after the first flood, {settled:.1f} ms 0.5 s '
        f'later, {after:.1f} ms at the end; {baseline_ms:.1f} ms before')
    row('collision_object topic: a message of 1 MB', dropped, f'dropped unread: {dropped}')


def core_pids(node: NodeProcess) -> dict[str, int]:
    """The core processes' pids, from the node's 'robot loaded' log line."""
    line = next(x for x in node.output().splitlines() if 'core processes (pid):' in x)
    found = re.findall(r"'(\w+)': (\d+)", line.split('core processes (pid):')[1])
    return {name: int(pid) for name, pid in found}


def core_faults(client: Client, node: NodeProcess) -> None:
    """SIGSTOP the ik core under a call, SIGKILL the plan core under one; the next calls."""
    ik = psutil.Process(core_pids(node)['ik'])
    request = ComputeIK.Request(target=stamped(goal_at(2.0, 0.0), ''), timeout=1.0)
    future = client.call_async('compute_ik', request)  # out of reach: runs its 1 s
    time.sleep(0.2)
    started = time.perf_counter()
    ik.send_signal(signal.SIGSTOP)
    while not future.done() and time.perf_counter() - started < 20.0:
        time.sleep(0.005)
    seconds = time.perf_counter() - started + 0.2
    threading.Timer(5.0, lambda: _continue(ik)).start()
    message = future.result().message if future.done() else 'no answer'
    row('ik core stopped (SIGSTOP) under a 1 s compute_ik', seconds < 2.0,
        f'answered after {seconds:.2f} s: {message[:90]}')
    started = time.perf_counter()
    response = client.call('compute_ik', ComputeIK.Request(
        target=stamped(goal_at(0.1, -0.1), ''), timeout=0.5))
    next_s = time.perf_counter() - started
    row('next compute_ik after the stopped core', response.success and next_s < 1.0,
        f'{next_s:.2f} s, success {response.success}')
    plan = psutil.Process(core_pids(node)['plan'])
    # Out of reach: the screw stalls and the fallback's IK runs its 50 ms, so the kill 10 ms
    # in lands in the call (a reachable goal is planned in a few milliseconds).
    far = stamped(goal_at(2.0, 0.0), 'panda_link0')
    future = client.call_async('plan_to_pose', PlanToPose.Request(goal=far, timeout=1.0))
    time.sleep(0.01)
    plan.kill()
    end = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < end:
        time.sleep(0.005)
    message = future.result().message if future.done() else 'no answer'
    named = future.done() and 'SIGKILL' in message
    target = stamped(goal_at(0.1, -0.1), 'panda_link0')
    started = time.perf_counter()
    response = client.call('plan_to_pose', PlanToPose.Request(goal=target, timeout=1.0))
    next_s = time.perf_counter() - started
    row('plan core killed (SIGKILL) in a plan_to_pose', named, f'the answer: {message[:80]}')
    row('next plan_to_pose after the killed core', response.success and next_s < 1.0,
        f'{next_s:.2f} s, success {response.success}'
        f'{"" if response.success else ": " + response.message[:80]}')


def _continue(process: psutil.Process) -> None:
    try:
        process.send_signal(signal.SIGCONT)
    except psutil.NoSuchProcess:
        pass


def concurrent_edits(clients: list[Client]) -> None:
    """Four clients add and remove objects while a fifth plans; every answer consistent."""
    errors, answers = [], []

    def edit(index: int, client: Client) -> None:
        for k in range(25):
            ok = client.call('apply_planning_scene', ApplyPlanningScene.Request(
                collision_objects=[box(f'c{index}_{k}')]))
            answers.append(ok.success)
            gone = CollisionObject(id=f'c{index}_{k}', operation=CollisionObject.REMOVE)
            ok = client.call('apply_planning_scene',
                             ApplyPlanningScene.Request(collision_objects=[gone]))
            if not ok.success:
                errors.append(ok.message)

    threads = [threading.Thread(target=edit, args=(i, c)) for i, c in enumerate(clients[:4])]
    for thread in threads:
        thread.start()
    plans = [clients[4].call('plan_to_pose', PlanToPose.Request(
        goal=stamped(goal_at(0.1, -0.1), 'panda_link0'))).success for _ in range(10)]
    for thread in threads:
        thread.join()
    left = clients[4].call('apply_planning_scene', ApplyPlanningScene.Request()).object_ids
    row('concurrent scene edits (4 clients) while planning',
        all(answers) and not errors and all(plans) and not list(left),
        f'{len(answers)} adds, {len(errors)} failed removes, {sum(plans)}/10 plans, '
        f'{len(left)} objects left')


def parameter_attacks(client: Client) -> None:
    """Read-only, wrongly typed, out-of-range and NaN parameter values."""
    cases = [('node.max_request_timeout', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                         double_value=3600.0)),
             ('urdf_path', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                          string_value='/etc/passwd')),
             ('planner.max_linear_step', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                        string_value='fast')),
             ('planner.max_linear_step', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=-1.0)),
             ('planner.max_linear_step', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=float('nan')))]
    refused = [not client.set_raw_parameter(ParameterMsg(name=n, value=v))[0].successful
               for n, v in cases]
    alive = client.call('compute_ik', ComputeIK.Request(
        target=stamped(goal_at(0.1, -0.1), ''), timeout=0.5)).success
    row('parameter attacks (read-only, wrong type, out of range, NaN)', all(refused) and alive,
        f'{sum(refused)}/{len(cases)} refused; served after: {alive}')


def shutdown_in_flight(workdir: Path) -> None:
    """SIGTERM to a second node while a move_to_pose goal plans."""
    process = NodeProcess(workdir, PARAMS, namespace='/term')
    try:
        _shutdown_probe(process)
    finally:  # a probe that fails leaves no node behind
        if process.alive():
            process.process.kill()


def _shutdown_probe(process: NodeProcess) -> None:
    client = Client('/term')
    client.wait_ready(120.0)
    client.play_state(PANDA_JOINTS, PANDA_HOME)
    client.set_parameters(planner__max_linear_step=2e-6, planner__stall_iterations=10**6,
                          planner__max_iterations=10**6)
    action = ActionClient(client.node, MoveToPose, 'move_to_pose')
    action.wait_for_server(timeout_sec=30.0)
    sent = action.send_goal_async(MoveToPose.Goal(
        goal=stamped(goal_at(0.15, -0.15), 'panda_link0'), timeout=2.0))
    while not sent.done():
        time.sleep(0.01)
    result = sent.result().get_result_async()
    time.sleep(0.3)
    started = time.perf_counter()
    process.process.send_signal(signal.SIGTERM)
    end = time.monotonic() + 20.0
    while not result.done() and time.monotonic() < end:
        time.sleep(0.01)
    answered = result.done() and result.result().status == GoalStatus.STATUS_ABORTED
    seconds = time.perf_counter() - started
    code = process.stop(signal.SIGTERM)
    clean = 'Traceback' not in process.output()
    row('SIGTERM with a move_to_pose goal planning', answered and code == 0 and clean,
        f'aborted result after {seconds:.2f} s: {answered}; exit code {code}; no traceback: '
        f'{clean}')
    action.destroy()
    client.close()


def probe_node(node: NodeProcess) -> float:
    """Run the probes against ``node`` and stop it; return the compute_ik baseline [ms]."""
    clients = [Client() for _ in range(6)]
    client = clients[0]
    client.wait_ready(120.0)
    client.play_state(PANDA_JOINTS, PANDA_HOME)
    group = psutil.Process(node.process.pid)
    baseline = ik_latency(client, 20)
    # Memory from here, once each core has served once (a fork's first work copies the
    # server's pages it writes: a one-time cost, not growth).
    client.call('plan_to_pose', PlanToPose.Request(goal=stamped(goal_at(0.1, -0.1),
                                                                'panda_link0')))
    client.goal_pub.publish(stamped(goal_at(-0.05, -0.1), 'panda_link0'))
    wait_quiet(client)
    pss_start, uss_start, each_start = group_memory(group)
    storm(client, baseline)
    bad_goal_then_storm(client)
    oversized(client, baseline)
    topic_floods(client, node, baseline)
    core_faults(client, node)
    concurrent_edits(clients[1:6])
    parameter_attacks(client)
    time.sleep(2.0)
    pss_end, uss_end, each_end = group_memory(group)
    row('memory of the node and its core processes',
        pss_start <= 250.0 and uss_end - uss_start <= 20.0,
        f'PSS {pss_start:.0f} -> {pss_end:.0f} MiB; USS {uss_start:.0f} -> {uss_end:.0f} MiB '
        f'(node+server+cores: {each_start} -> {each_end}); targets: 250 MiB PSS after '
        f'start-up and a first request of each kind, USS growth at most 20 MiB')
    for made in clients:
        made.close()
    code = node.stop(signal.SIGTERM)
    row('the node at the end', code == 0, f'exit code {code}')
    return baseline


def main() -> None:
    """Run every probe and write bench/results/faults.md."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    rclpy.init()
    workdir = Path(tempfile.mkdtemp(prefix='faults-'))
    node = NodeProcess(workdir, PARAMS)
    try:
        baseline = probe_node(node)
    finally:  # a probe that fails leaves no node behind
        if node.alive():
            node.process.kill()
    shutdown_in_flight(workdir)
    held = sum(r[1] == 'held' for r in ROWS)
    write_table('faults', 'Fault probes through the node (shipped config/panda.yaml)',
                ['probe', 'result', 'figures'], ROWS,
                f'{held} of {len(ROWS)} probes held. compute_ik baseline: median of 20 calls '
                f'before the probes, {baseline:.1f} ms. Times are wall-clock from the client, '
                f'DDS delivery included; "more than 5 ms after a newer goal reached the node" '
                "compares a trajectory's arrival here with the send time of the next goal plus "
                'two DDS hops (the compute_ik baseline).')
    rclpy.shutdown()


if __name__ == '__main__':
    main()
