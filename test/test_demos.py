# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The demos as ``make demo`` and ``make demo-pick`` run them: scripts/demo.sh, a real node."""

import os
import subprocess

from ros_harness import ROOT


def run_demo(*args, tmp_path):
    """Run scripts/demo.sh with ``args`` in a DDS domain of its own; return its result."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(150 + os.getpid() % 50),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    return subprocess.run(['bash', str(ROOT / 'scripts/demo.sh'), *args], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)


def test_make_demo_answers_as_expected(tmp_path):
    done = run_demo('panda', tmp_path=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'demo: all answers as expected' in done.stdout
    assert 'node stopped with SIGINT, exit code 0' in done.stdout


def test_make_demo_pick_plans_the_task_and_draws_it(tmp_path):
    picture = tmp_path / 'task.png'
    done = run_demo('panda', 'dq_planner_demo_pick', '--picture', str(picture),
                    tmp_path=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'demo-pick: all answers as expected' in done.stdout
    for stage in ('pre_grasp', 'approach', 'lift', 'carry', 'place', 'retreat'):
        assert f'  {stage} ' in done.stdout
    assert picture.stat().st_size > 10_000 and picture.read_bytes()[:4] == b'\x89PNG'
