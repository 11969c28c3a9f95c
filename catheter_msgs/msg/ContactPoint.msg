# One contact between the physical catheter and a wall (a vessel or a ring),
# as the physics backend of sim_node computes it. Part of ContactState.

# Where the two surfaces meet (the middle of the overlap), m, catheter_base.
geometry_msgs/Point position

# Unit contact normal, from the wall into the catheter, in catheter_base.
geometry_msgs/Vector3 normal

# Normal force the wall exerts on the catheter, N (>= 0).
float64 force

# How far the catheter's surface is inside the wall, m (>= 0).
float64 penetration

# The wall touched: a vessel or branch name, or a ring name, as in the scene YAML.
string wall

# Index of the catheter link touching it, 0 = the first link of the bending
# section (the one on the insertion stage); -1 for the passive shaft.
int32 link
