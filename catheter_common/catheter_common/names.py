"""The names of the topic contract, one spelling each: frames, modes, handle states, joints.

No rclpy here: the pure modules of every package use them too.
"""

import enum

#: The catheter's base frame, fixed to the handle (the root of the TF tree): origin at the
#: base of the first bending segment with the stage at zero, z along the straight catheter
#: pointing distally, x/y where segment 1's +u/+v bend (right-handed, metres: REP 103).
#: Every pose, scene and marker is in it (docs/design.md, "Frames").
FRAME_BASE = 'catheter_base'
#: The tip frame: z along the tip's tangent, x/y lateral as the operator sees the tip.
FRAME_TIP = 'catheter_tip'
#: With an insertion stage: ``catheter_base`` moved along its z by the stage position.
FRAME_INSERTION = 'catheter_insertion'


def segment_tip_frame(segment):
    """The frame at the tip of segment ``segment`` (1-based, base to tip)."""
    return f'catheter_segment_{segment}_tip'


# The modes of catheter_msgs/CatheterState.MODE_* (a test checks they agree). A teleop's
# modes are the command kinds: MODE_TIP (tip_velocity) and MODE_BEND (bend_velocity).
MODE_WAITING = 'waiting'
MODE_HOLD = 'hold'
MODE_TIP = 'tip'
MODE_BEND = 'bend'
MODE_HOMING = 'homing'
MODE_ESTOP = 'estop'


class HandleState(str, enum.Enum):
    """The handle's states, driver_node's and sim_node's alike: the ``state`` of their summary
    diagnostic (``bus``, ``axes``), which a console compares. Each reads as its value."""

    UNCONFIGURED = 'unconfigured'   # the driver without its servos (sim_node never is)
    CONFIGURED = 'configured'       # torque off (sim: disabled): rack_command is ignored
    ENABLED = 'enabled'             # following rack_command
    ESTOP = 'estop'                 # stopped until enable (true)
    FAULT = 'fault'                 # stopped until clear_fault

    def __str__(self) -> str:
        return self.value


#: The racks of the default two-segment handle, as named in rack_command and joint_states.
DEFAULT_ACTUATORS = ('rack_1', 'rack_2', 'rack_3', 'rack_4')
#: The joint name of the insertion stage, where one is fitted (every node's
#: ``insertion_joint`` parameter; empty there means no stage).
INSERTION_JOINT = 'insertion'
