#!/usr/bin/env bash
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
# Run every benchmark; tables (Markdown) and figures land in bench/results/.
# Run it on a quiet machine: TRAC-IK uses two threads per solve.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST   # the stress test starts a node
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
set +u; source env.sh; set -u
python bench/ik_benchmark.py "$@"
python bench/plan_benchmark.py
python bench/timing_benchmark.py
python bench/collision_kernel.py
python bench/collision_benchmark.py
python bench/cluttered.py
python bench/pick_place.py
python bench/containment.py
python bench/pipeline_benchmark.py
python bench/screw_benchmark.py
python bench/goal_latency.py
python bench/stress.py
python bench/joint_state_load.py
python bench/startup.py
python bench/faults.py
