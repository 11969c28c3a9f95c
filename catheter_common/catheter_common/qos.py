"""The QoS profiles of the topic contract, in one place.

Command streams keep only the newest sample: a command that waited behind a
newer one is stale and must not move a motor. State topics are latched
(transient local, depth 1), so a late subscriber (rviz2, a recorder, a node
restarted after a crash) gets the current state at once instead of waiting
for the next publish. Both are reliable, which is compatible with the
default profile of ``ros2 topic echo`` / ``ros2 bag record`` subscribers.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# diagnostic_aggregator and rqt_runtime_monitor subscribe with the default
# profile; a short history keeps bursts of reports from different nodes.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Feedback (joint_states as kinematics_node reads it): only the newest sample
# matters, and best effort + volatile match every publisher (our latched
# driver and sim, and a plain or sensor-data one such as ros2_control's
# joint_state_broadcaster); at 100 Hz the first sample comes within a period.
JOINT_FEEDBACK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

# Joy carries button presses, so none may be dropped between two ticks: a
# short reliable queue, volatile (an old pad state is no use to a late start).
JOY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# /tf as tf2_ros's TransformBroadcaster offers it (depth 100, reliable,
# volatile), so every TransformListener, rviz2 and tf2_echo match it.
TF_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Listening to an action's topics as rcl_action offers them, for a node that watches every
# client's goals (the console): the feedback of each goal (no message of a running goal
# lost behind another's) and the goals' status (latched: a late listener has it at once).
ACTION_FEEDBACK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
ACTION_STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# What rclpy's TimeSource subscribes /clock with (rclpy/time_source.py).
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)

# The profile of each topic of the contract that bag_record records by default
# (as publishers offer it; a subscriber's must match it).
CONTRACT_QOS = {
    'tip_velocity': COMMAND_QOS,
    'bend_velocity': COMMAND_QOS,
    'rack_command': COMMAND_QOS,
    'joint_states': STATE_QOS,
    'catheter_state': STATE_QOS,
    'diagnostics': DIAGNOSTICS_QOS,
    # sim_node's physics backend: the physical tip, backbone and wall contacts are state,
    # latched like joint_states (a late subscriber gets the latest at once)
    'tip_pose': STATE_QOS,
    'backbone': STATE_QOS,
    'contact_state': STATE_QOS,
    'contact_markers': STATE_QOS,
}
