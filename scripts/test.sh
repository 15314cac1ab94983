#!/usr/bin/env bash
# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
# Run the whole test suite (core, node over real DDS, linters) in the set-up environment.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST   # discovery stays on this machine
set +u; source env.sh; set -u
# pytest, not python -m pytest: the tests import the built package (with its compiled
# step_kernel) from install/, not the source tree that the current directory would put first.
exec pytest "${@:-test}"
