# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 layer of dq_planner: the node, its parameters, message conversions, the demo.

Everything that imports rclpy or a message package lives here; the core above
(``dq_planner``) imports no ROS. The node converts messages and parameters and delegates.
"""
