# Two names that may touch during one request (an entry of MoveIt's allowed collision
# matrix, for that request only): a scene object's id and a robot link (the fingers closing
# on the part they grasp), or two objects' ids (a held part set down on a table). Every
# other pair is still checked, and so is the trajectory the node publishes or returns.
string first
string second
