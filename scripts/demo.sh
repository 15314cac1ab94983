#!/usr/bin/env bash
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
#
# Start the node on a shipped robot, run the demo client against it, stop the node with
# SIGINT and check that it exits 0.
# Usage: scripts/demo.sh [panda|ur5e] [CLIENT [ARGS...]]  (CLIENT: dq_planner_demo, or
# dq_planner_demo_pick for the pick and place on the Panda; it gets --params-file too)
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOT=${1:-panda}
CLIENT=("${@:2}")
[[ ${#CLIENT[@]} -gt 0 ]] || CLIENT=(dq_planner_demo)
PARAMS=config/$ROBOT.yaml
[[ -f $PARAMS ]] || { echo "demo: no $PARAMS (robots: $(ls config | sed 's/.yaml//' | xargs))" >&2; exit 2; }
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST   # discovery stays on this machine
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
set +u; source env.sh; set -u
LOG=$(mktemp -t dq_planner_demo.XXXXXX.log)

echo "demo: starting dq_planner_node --ros-args --params-file $PARAMS (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, log $LOG)"
dq_planner_node --ros-args --params-file "$PARAMS" >"$LOG" 2>&1 &
NODE=$!
trap 'kill -INT $NODE 2>/dev/null || true' EXIT
status=0
"${CLIENT[@]}" --params-file "$PARAMS" || status=$?
kill -INT "$NODE"
node_status=0
wait "$NODE" || node_status=$?
trap - EXIT
echo "demo: node log:"; sed 's/^/  /' "$LOG"
echo "demo: node stopped with SIGINT, exit code $node_status"
[[ $node_status -eq 0 ]] || status=1
exit $status
