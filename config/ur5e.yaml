# dq_planner on a Universal Robots UR5e (6 joints), base base_link, tip tool0 (the flange).
# Only robot-specific values live here; every other parameter keeps the default declared
# by the node (dq_planner/config.py), listed with units by dq_planner_node --describe.
# "/**:" matches the node under any namespace and name (-r __ns:=/right_arm, launch files).
/**:
  ros__parameters:
    # A relative path is tried against the working directory, then the dq_planner share
    # directory (where colcon installs urdf/).
    urdf_path: urdf/ur5e.urdf
    # Self-collision pairs that never collide (disable_collisions), resolved like urdf_path.
    srdf_path: urdf/ur5e.srdf
    base_link: base_link
    tip_link: tool0
    # UR does not publish joint acceleration limits; a conservative value used by the
    # ur_robot_driver's examples [rad/s^2].
    acceleration_limits: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14]
