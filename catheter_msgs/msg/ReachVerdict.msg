# The planner's verdict on one target from one access: an answer of
# navigator_node's `plan_cannulation` service (catheter_msgs/srv/PlanCannulation).
# Computed with the kinematic model on the map, before anything moves.

# The target branch, by its name in the scene YAML (e.g. left_renal).
string target
# The access, by its name in the scene YAML (e.g. left_iliac, aorta; empty: a
# scene without accesses).
string access
# The catheter comes down the access vessel from its proximal end (true), or
# up from the groin (false).
bool from_above

# A way in starts within the stage's travel and the bends can make the turn.
bool reachable
# The first way in the planner would try, in words (e.g. "from the groin
# (the left_iliac access), slide up"); empty when out of reach.
string way_in
# Why not, in words ("<target> is out of reach: ..."); empty when reachable.
string reason

# The first way in's predicted largest wall force, N, and the goal's
# predicted time, s; NaN when out of reach.
float64 predicted_max_force
float64 predicted_time

# The access the planner recommends for this target: one verdict per target
# has it (of a target out of reach from every access, the one whose reason
# the planner gives).
bool recommended
