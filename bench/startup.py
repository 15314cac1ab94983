# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Start-up and footprint: time from process start to services, and the group's memory.

Starts dq_planner_node from the shipped config/panda.yaml ROUNDS times (localhost
discovery, its own ROS_DOMAIN_ID), each time timing from the process start to the moment
a client sees compute_ik (and to the first answer), then reads the memory of the node
and its core processes (summed proportional set size: shared pages count once; and the
summed resident size). The baseline in the same run is a bare rclpy node offering one
service, started and timed the same way. Usage: python bench/startup.py [--rounds N]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

from common import ROOT, write_table
from dq_planner_interfaces.srv import ComputeIK
import numpy as np
import psutil
import rclpy

NODE = ROOT / 'install/dq_planner/lib/dq_planner/dq_planner_node'
# A first call unanswered this long [s] is sent again; none answered within ANSWER_WITHIN
# [s] of the start fails the benchmark (every wait here is bounded).
RESEND_AFTER = 2.0
ANSWER_WITHIN = 60.0
BARE = ('import rclpy\nfrom std_srvs.srv import Trigger\nrclpy.init()\n'
        'node = rclpy.create_node("bare")\n'
        'node.create_service(Trigger, "compute_ik", lambda q, r: r)\nrclpy.spin(node)\n')


def group_memory(pid: int) -> tuple[float, float]:
    """(summed PSS, summed RSS) [MiB] of a process and its descendants."""
    root = psutil.Process(pid)
    pss = rss = 0.0
    for process in [root] + root.children(recursive=True):
        info = process.memory_full_info()
        pss, rss = pss + info.pss / 2**20, rss + info.rss / 2**20
    return pss, rss


def start(command: list[str], kind: type, client,
          resent: list[int]) -> tuple[subprocess.Popen, float, float]:
    """Start ``command``; return it, seconds to the service, seconds to the first answer.

    A first call unanswered after RESEND_AFTER is sent again (counted in ``resent``): a
    request sent as the service is first seen can be lost before both ends have matched.
    """
    started = time.monotonic()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    service = client.create_client(kind, 'compute_ik')
    if not service.wait_for_service(timeout_sec=120.0):
        raise RuntimeError(f'{command[0]}: no service within 120 s')
    seen = time.monotonic() - started
    sent = time.monotonic()
    future = service.call_async(kind.Request())
    while not future.done():
        if time.monotonic() - sent > RESEND_AFTER:
            if time.monotonic() - started > ANSWER_WITHIN:
                raise RuntimeError(f'{command[0]}: no answer within {ANSWER_WITHIN:g} s')
            sent, future = time.monotonic(), service.call_async(kind.Request())
            resent[0] += 1
        rclpy.spin_once(client, timeout_sec=0.01)
    answered = time.monotonic() - started
    client.destroy_client(service)
    return process, seen, answered


def main() -> None:
    """Time ROUNDS start-ups of the node and of the bare node; write startup.md."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--rounds', type=int, default=5)
    rounds = parser.parse_args().rounds
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    from std_srvs.srv import Trigger
    rclpy.init()
    client = rclpy.create_node('startup_bench')
    figures = {'node': [], 'bare': []}
    memory, resent = [], [0]
    for _ in range(rounds):
        for name, command, kind in (
                ('node', [str(NODE), '--ros-args', '--params-file',
                          str(ROOT / 'config/panda.yaml')], ComputeIK),
                ('bare', [sys.executable, '-c', BARE], Trigger)):
            process, seen, answered = start(command, kind, client, resent)
            if name == 'node':
                time.sleep(1.0)
                memory.append(group_memory(process.pid))
            figures[name].append((seen, answered))
            process.send_signal(signal.SIGINT)
            process.wait(timeout=30)
            time.sleep(0.5)  # the graph forgets the node before the next start
    node, bare = np.array(figures['node']), np.array(figures['bare'])
    pss, rss = np.array(memory).T
    rows = [['services seen [s]', np.median(node[:, 0]), node[:, 0].max(),
             np.median(bare[:, 0]), np.median(node[:, 0]) / np.median(bare[:, 0])],
            ['first compute_ik answered [s]', np.median(node[:, 1]), node[:, 1].max(),
             np.median(bare[:, 1]), np.median(node[:, 1]) / np.median(bare[:, 1])],
            ['group memory, summed PSS [MiB]', np.median(pss), pss.max(), '', ''],
            ['group memory, summed RSS [MiB]', np.median(rss), rss.max(), '', '']]
    write_table('startup', 'Start-up to services and footprint (shipped config/panda.yaml)',
                ['figure', 'median', 'worst', 'bare rclpy node (median)', 'ratio'], rows,
                f'{rounds} start-ups of each, alternating. The group is the node and its core '
                f'processes (the core server and the three cores it forks). Targets: '
                f'services within 3 s on a quiet machine, at most 250 MiB summed PSS. '
                f'First calls sent again after {RESEND_AFTER:g} s unanswered: {resent[0]}.')
    client.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
