<?xml version="1.0" encoding="UTF-8" ?>
<!-- Copyright 2026 The dq_planner Authors. SPDX-License-Identifier: Apache-2.0

     Fast DDS profile of dq_planner_node (set by the node before rclpy starts, unless
     FASTRTPS_DEFAULT_PROFILES_FILE is already set). rmw_fastrtps's default history
     memory, PREALLOCATED_WITH_REALLOC, keeps every reader's and writer's sample buffers
     at the size of the largest message ever seen: 50 joint_states messages of 1.5 MB,
     dropped unread by the node, kept about 55 MiB each time. DYNAMIC allocates a sample
     as it comes and frees it when taken. The ROS QoS the node sets in code (depth,
     reliability, durability) still apply; publication stays synchronous, rmw's default. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_reader profile_name="dq_planner_reader" is_default_profile="true">
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_reader>
  <data_writer profile_name="dq_planner_writer" is_default_profile="true">
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    <qos>
      <publishMode>
        <kind>SYNCHRONOUS</kind>
      </publishMode>
    </qos>
  </data_writer>
</profiles>
