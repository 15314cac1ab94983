# An object of the planning scene (modelled on moveit_msgs/CollisionObject).
# An object has at most 64 primitives and 64 touch links: a client's middleware does not
# send more (rclpy prints "array size exceeds upper bound" and the call never completes).
# Names (id, frame_id, links) of more than 256 characters are refused by the node.

# Frame of pose: the base link, '' (the base link) or any URDF link (converted with the
# latest joint state).
std_msgs/Header header
string id
# The object's frame; primitive_poses are relative to it.
geometry_msgs/Pose pose
# BOX, SPHERE and CYLINDER; other types are refused with a reason.
shape_msgs/SolidPrimitive[<=64] primitives
geometry_msgs/Pose[<=64] primitive_poses
# '' = fixed in the world; a link name = moves with that link (a grasped part).
string attach_link
# Links allowed to touch an attached object (besides attach_link).
string[<=64] touch_links

# ADD replaces an object with the same id.
byte ADD=0
# REMOVE with an empty id removes every object.
byte REMOVE=1
# APPEND adds primitives to an object (a new id is added).
byte APPEND=2
# MOVE gives a world object a new pose, keeping its primitives.
byte MOVE=3
byte operation
