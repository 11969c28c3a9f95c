"""Whether kinematics_node has taken a press, read off its catheter_state; no rclpy.

A client that presses as a teleop does (zeros, then motion) cannot count an
acknowledged zero as taken: kinematics_node's subscription keeps one sample,
and motion published before its executor took the zero replaces it. What it
can read is catheter_state: one stamped a command timeout after the first
zero, in a following mode, can only follow one of those zeros.
"""

from catheter_common.names import MODE_BEND, MODE_HOLD, MODE_TIP
from catheter_common.stamps import stamp_seconds

FOLLOWING_MODES = (MODE_BEND, MODE_TIP)


def zero_in_force(state, pressed_at: float, command_timeout: float) -> bool:
    """Whether catheter_state ``state`` (or None) shows a zero sent since ``pressed_at`` (s) in force."""
    return (state is not None and state.mode in FOLLOWING_MODES
            and stamp_seconds(state.header.stamp) >= pressed_at + command_timeout)


def press_lost(state, since: float, command_timeout: float) -> bool:
    """Whether ``state`` shows kinematics_node holding, stamped more than a command timeout after
    ``since`` (s, when the press or the motion began): it timed out (it or the client stalled)
    and waits for a fresh press."""
    return (state is not None and state.mode == MODE_HOLD
            and stamp_seconds(state.header.stamp) > since + command_timeout)
