"""Driving kinematics_node from a test's probe as a teleop does: a deadman press, then commands."""

from geometry_msgs.msg import TwistStamped

from catheter_common.arming import press_lost, zero_in_force
from catheter_common.stamps import stamp_seconds
from catheter_msgs.msg import CatheterState

COMMAND_TIMEOUT = 0.2  # s, kinematics_node's default


def drive(probe, publisher, make_message, seconds, period=0.05, arm=True):
    """Publish a freshly stamped command every ``period`` s for ``seconds``; returns the last stamp.

    Zeros go first, as a teleop's deadman press sends them: kinematics_node ignores
    motion after start or a timeout until a zero arrives. They go on until
    catheter_state shows a zero in force (see ``_press``); a state in hold while
    motion goes out means kinematics_node timed out (it or this process stalled
    on a loaded machine) and is waiting for a fresh press, so the zeros go again.
    ``arm=False`` sends no zeros: for commands kinematics_node refuses anyway.
    """
    states = _catheter_states(probe)
    armed_at = _press(probe, publisher, make_message, states) if arm else None
    last = None
    for _ in range(round(seconds / period)):
        if arm and press_lost(states.latest, armed_at, COMMAND_TIMEOUT):
            armed_at = _press(probe, publisher, make_message, states)
        message = make_message()
        message.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(message)
        last = stamp_seconds(message.header.stamp)
        probe.spin_for(period)
    return last


def _press(probe, publisher, make_message, states, period=0.05):
    """Zeros until kinematics_node has one in force; returns when the first zero went out (s).

    An acknowledged zero is not yet a zero taken (catheter_common.arming says why).
    """
    zero = make_message()
    if isinstance(zero, TwistStamped):
        zero.twist.linear.x = zero.twist.linear.y = zero.twist.linear.z = 0.0
    else:
        zero.u_rate, zero.v_rate, zero.insertion_rate = [0.0] * len(zero.u_rate), [0.0] * len(zero.v_rate), 0.0
    started = stamp_seconds(probe.node.get_clock().now().to_msg())

    def in_force():
        if zero_in_force(states.latest, started, COMMAND_TIMEOUT):
            return True
        zero.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(zero)
        probe.spin_for(period)
        return False

    probe.wait_until(in_force, 20.0, 'a zero in force in kinematics_node (catheter_state)')
    return started


def _catheter_states(probe):
    """The probe's catheter_state collector, created on first use."""
    if not hasattr(probe, 'driving_states'):
        probe.driving_states = probe.collect('catheter_state', CatheterState)
    return probe.driving_states
