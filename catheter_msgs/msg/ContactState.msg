# The contacts of the physical catheter with the scene's walls, published by
# sim_node (backend mujoco) at its rate; an empty list in free space.

# stamp: time of the physics state (node clock); frame_id: catheter_base.
std_msgs/Header header

ContactPoint[] contacts

# Sum of the contacts' normal forces, N.
float64 total_force

# The largest normal force of one contact, N.
float64 max_force

# The deepest penetration of one contact, m.
float64 max_penetration
