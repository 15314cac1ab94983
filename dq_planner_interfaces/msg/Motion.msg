# Which motion a plan is: dq_planner's pipeline tries the screw first.
uint8 val

# The straight screw (ScLERP) from the start pose to the goal, as tracked.
uint8 SCREW = 0
# The screw, bent around obstacles (see the response's screw_deviation).
uint8 SCREW_DETOUR = 1
# A joint-space motion to a collision-free IK solution: the screw could not be completed.
uint8 JOINT = 2
