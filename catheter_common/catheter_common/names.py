"""The names of the topic contract, one spelling each: frames, modes, joints.

No rclpy here: the pure modules of every package use them too.
"""

#: The catheter's base frame: the handle's exit, z along the straight catheter (REP 103:
#: x forward, y left, z up of the straight pose; every pose and tip_velocity in it).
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

#: The racks of the default two-segment handle, as named in rack_command and joint_states.
DEFAULT_ACTUATORS = ('rack_1', 'rack_2', 'rack_3', 'rack_4')
#: The joint name of the insertion stage, where one is fitted (every node's
#: ``insertion_joint`` parameter; empty there means no stage).
INSERTION_JOINT = 'insertion'
