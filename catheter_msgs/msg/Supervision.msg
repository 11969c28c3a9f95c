# Who may move the catheter now, published by the operator's teleop
# (joystick_node, keyboard_node) on `supervision` at its command rate and at
# once on every change. navigator_node's commands reach kinematics_node only
# through the teleop, and only while the state is AUTONOMY.

# stamp: node clock; frame_id: empty.
std_msgs/Header header

# IDLE: nothing moves (deadman released, or held with no motion and no handover).
uint8 IDLE=0
# OPERATOR: the operator's own sticks or keys command motion (a running goal ends: operator took over).
uint8 OPERATOR=1
# AUTONOMY: deadman and the handover button (or key) held, sticks at rest: the navigator's commands are relayed.
uint8 AUTONOMY=2
uint8 state

# The teleop that publishes it: 'joystick' or 'keyboard'.
string source
