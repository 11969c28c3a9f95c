"""What crosses the operator link: a fixed, reviewed allowlist (no rclpy).

Nothing else crosses: a topic, service or action that is not listed here
stays on its host whatever anyone publishes. Each entry is relayed one way,
as serialized ROS messages (CDR, exactly as DDS carries them) under a fixed
key of its own, so the access control can allow each key to one side:

- operator -> robot: the teleop's commands, the handle's services and the
  ``cannulate`` action (its three services one way, its two topics back), so
  joystick_node, keyboard_node and the console on the operator's host work as
  on one host;
- robot -> operator: the state the console, the teleop's arming rule and rviz2
  read, each at the rate those consumers need (``rate``; None: every sample,
  for topics that are already slow or where each sample counts).

An action is its three services and two topics (rcl_action's own names under
``<action>/_action/``): relaying those lets an rclpy or rclcpp ActionClient
on the operator's host find and use the server on the robot's.
"""

import dataclasses

# Key expressions: one prefix per direction and kind, so each access-control
# rule names one of them.
COMMAND_KEYS = 'catheter/command'     # operator -> robot topics
STATE_KEYS = 'catheter/state'         # robot -> operator topics
SERVICE_KEYS = 'catheter/service'     # operator -> robot queries, the robot's replies back
HEARTBEAT_KEYS = 'catheter/heartbeat'  # each side's heartbeat, under its role

# The rate of the state the console draws (its page refreshes at 20 Hz) and the
# teleop's arming rule reads (a press waits one catheter_state: 50 ms at most).
CONSOLE_RATE = 20.0
# task_node's scene markers are latched and change only when a target is reached.
MARKERS_RATE = 1.0


@dataclasses.dataclass(frozen=True)
class Topic:
    name: str           # ROS name, relative (the link_node's namespace applies)
    type: str           # 'package/msg/Type'
    qos: str            # the contract's profile in catheter_common.qos
    to_robot: bool      # True: operator -> robot; False: robot -> operator
    rate: float = None  # Hz at most across the link (the newest sample); None: every one

    @property
    def key(self):
        return f'{COMMAND_KEYS if self.to_robot else STATE_KEYS}/{key_name(self.name)}'


@dataclasses.dataclass(frozen=True)
class Service:
    name: str           # ROS name, relative; always operator -> robot
    type: str           # 'package/srv/Type' (an action's parts: 'package/action/Type:Part')
    timeout: float      # s the operator's side waits for the robot's reply

    @property
    def key(self):
        return f'{SERVICE_KEYS}/{key_name(self.name)}'


def key_name(ros_name):
    """A ROS name as a key chunk: '/' stays a key separator, '_action' is a valid chunk."""
    return ros_name.strip('/')


ACTION = 'cannulate'
ACTION_TYPE = 'catheter_msgs/action/Cannulate'
# get_result answers when the goal ends: the longest goal a user may set (the
# action's own timeout is in its goal) plus a margin, so a waiting client is freed.
RESULT_TIMEOUT = 900.0

TOPICS = (
    # operator -> robot: the teleop's commands (kinematics_node's command_timeout holds the catheter
    # when they stop) and who supervises (navigator_node relays autonomy only while it says so)
    Topic('tip_velocity', 'geometry_msgs/msg/TwistStamped', 'command', to_robot=True),
    Topic('bend_velocity', 'catheter_msgs/msg/BendVelocity', 'command', to_robot=True),
    Topic('supervision', 'catheter_msgs/msg/Supervision', 'state', to_robot=True),
    # robot -> operator: what the operator's nodes read
    Topic('catheter_state', 'catheter_msgs/msg/CatheterState', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('joint_states', 'sensor_msgs/msg/JointState', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('tip_pose', 'geometry_msgs/msg/PoseStamped', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('backbone', 'nav_msgs/msg/Path', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('contact_state', 'catheter_msgs/msg/ContactState', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('contact_markers', 'visualization_msgs/msg/MarkerArray', 'state', to_robot=False, rate=CONSOLE_RATE),
    Topic('visualization', 'visualization_msgs/msg/MarkerArray', 'state', to_robot=False, rate=MARKERS_RATE),
    Topic('task_progress', 'catheter_msgs/msg/TaskProgress', 'state', to_robot=False),
    Topic('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'diagnostics', to_robot=False),
    # the navigator's rates, which the operator's teleop relays back as bend_velocity during a handover
    Topic('navigation/bend_velocity', 'catheter_msgs/msg/BendVelocity', 'command', to_robot=False),
    Topic(f'{ACTION}/_action/feedback', f'{ACTION_TYPE}:FeedbackMessage', 'action_feedback', to_robot=False),
    Topic(f'{ACTION}/_action/status', 'action_msgs/msg/GoalStatusArray', 'action_status', to_robot=False),
)

SERVICES = (
    Service('estop', 'std_srvs/srv/Trigger', timeout=5.0),
    Service('enable', 'std_srvs/srv/SetBool', timeout=10.0),
    Service('clear_fault', 'std_srvs/srv/Trigger', timeout=30.0),
    Service('home', 'std_srvs/srv/Trigger', timeout=5.0),
    Service('plan_cannulation', 'catheter_msgs/srv/PlanCannulation', timeout=120.0),
    Service(f'{ACTION}/_action/send_goal', f'{ACTION_TYPE}:SendGoalService', timeout=10.0),
    Service(f'{ACTION}/_action/cancel_goal', 'action_msgs/srv/CancelGoal', timeout=10.0),
    Service(f'{ACTION}/_action/get_result', f'{ACTION_TYPE}:GetResultService', timeout=RESULT_TIMEOUT),
)

COMMAND_TOPICS = tuple(t for t in TOPICS if t.to_robot)
STATE_TOPICS = tuple(t for t in TOPICS if not t.to_robot)


def heartbeat_key(role):
    return f'{HEARTBEAT_KEYS}/{role}'
