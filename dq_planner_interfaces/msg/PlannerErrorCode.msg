# Why a dq_planner request succeeded or failed (in the style of moveit_msgs/MoveItErrorCodes).
# Every response carries one; the response's message says the same in words.
int32 val

int32 SUCCESS = 1
# The planner ran and did not reach the goal (stall at joint limits, singularity, out of reach).
int32 PLANNING_FAILED = -1
# No IK solution within the time budget.
int32 NO_IK_SOLUTION = -31
# A request field is malformed: NaN/inf numbers, a zero or far-from-unit quaternion, ...
int32 INVALID_REQUEST = -2
# The goal's header.frame_id is not a link of the robot.
int32 FRAME_TRANSFORM_FAILURE = -21
# No usable start state: no joint state yet, a stale one, missing joints, outside limits.
int32 INVALID_START_STATE = -26
# The planned trajectory failed the safety check before publishing (never sent).
int32 UNSAFE_TRAJECTORY = -4
# The node has no robot model yet (waiting for robot_description).
int32 ROBOT_NOT_READY = -7
# Part of a Cartesian path was planned (see fraction); the rest could not be.
int32 PARTIAL_PATH = -8
# The request was superseded by a newer one or the node is shutting down.
int32 PREEMPTED = -7000
# The start state is closer to a collision than collision.safety_distance (MoveIt's value).
int32 START_STATE_IN_COLLISION = -10
# Every IK solution found for the goal is in collision (MoveIt's value).
int32 GOAL_IN_COLLISION = -12
# The service's request queue was full: the request was dropped (and logged); try later.
int32 BUSY = -9
