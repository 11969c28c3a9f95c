# Progress of a task scene (the ring course, the aortic phantom), published
# by task_node whenever it changes and once a second; latched, so the last
# message is the session's summary.

# stamp: time of the evaluated sample (node clock); frame_id: catheter_base.
std_msgs/Header header

# The scene's name, as in its YAML file.
string scene

# What must be reached, in the scene's order (rings in course order, then
# the target branches), whether it was, and when: seconds since the first
# evaluated sample (NaN while not reached).
string[] targets
bool[] reached
float64[] reached_after

# Per target, on the way there (from the previous target reached, or the
# start, until this one was reached; so far, while it is not): the largest
# normal force of one wall contact, N, and the deepest penetration into a
# wall, m. Zero when the shape is not physical.
float64[] max_wall_force
float64[] max_penetration

# Scored from the physical shape (sim_node's backbone and contact_state,
# physics backend), or from catheter_state's configuration (false).
bool physical

# Branches (target or not) the tip is inside now.
string[] inside

# Every target reached.
bool done
