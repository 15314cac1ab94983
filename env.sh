# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
# Source after 'make setup': the venv, the colcon install and localhost-only DDS discovery.
_dq_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
# shellcheck disable=SC1091
source "$_dq_root/.venv/bin/activate"
export AMENT_PREFIX_PATH=$_dq_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}
# shellcheck disable=SC1091
source "$_dq_root/install/local_setup.bash"
# Where 'ros2 run dq_planner ...' would find the executables; put them on PATH too.
export PATH=$_dq_root/install/dq_planner/lib/dq_planner:$PATH
# Fast DDS's default discovery multicasts off the machine; keep it on this host.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset _dq_root
