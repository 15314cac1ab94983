# dq_planner on a Franka Emika Panda (7 joints), base panda_link0, tip at the hand's TCP.
# Only robot-specific values live here; every other parameter keeps the default declared
# by the node (dq_planner/config.py), listed with units by dq_planner_node --describe.
# "/**:" matches the node under any namespace and name (-r __ns:=/left_arm, launch files).
/**:
  ros__parameters:
    # A relative path is tried against the working directory, then the dq_planner share
    # directory (where colcon installs urdf/).
    urdf_path: urdf/panda.urdf
    # Self-collision pairs that never collide (disable_collisions), resolved like urdf_path.
    srdf_path: urdf/panda.srdf
    base_link: panda_link0
    tip_link: panda_hand_tcp
    # Franka's published joint acceleration limits, base to tip [rad/s^2].
    acceleration_limits: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
