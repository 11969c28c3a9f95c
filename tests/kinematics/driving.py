"""Driving kinematics_node from a test's probe as a teleop does: a deadman press, then commands."""

import time

from geometry_msgs.msg import TwistStamped
from rclpy.duration import Duration

# s of zeros before motion, at least: kinematics_node re-arms on one of them.
ARMING_SECONDS = 0.1
STALL = 0.15           # s between two commands past which kinematics_node may have timed out (0.2 s)


def drive(probe, publisher, make_message, seconds, period=0.05):
    """Publish a freshly stamped command every ``period`` s for ``seconds``; returns the last stamp.

    Zeros go first, as a teleop's deadman press sends them: kinematics_node ignores
    motion after start or a timeout until a zero arrives. For at least ARMING_SECONDS,
    and until one of them is acknowledged: on a loaded machine the subscription may
    take samples a while after this publisher matched it.
    """
    zero = make_message()
    if isinstance(zero, TwistStamped):
        zero.twist.linear.x = zero.twist.linear.y = zero.twist.linear.z = 0.0
    else:
        zero.u_rate, zero.v_rate, zero.insertion_rate = [0.0] * len(zero.u_rate), [0.0] * len(zero.v_rate), 0.0
    armed_at = time.monotonic() + ARMING_SECONDS
    heard = False

    def armed():
        nonlocal heard
        if heard and time.monotonic() >= armed_at:
            return True
        matched = publisher.get_subscription_count() > 0
        zero.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(zero)
        probe.spin_for(period)
        heard = matched and publisher.wait_for_all_acked(Duration(seconds=0))
        return False

    probe.wait_until(armed, 20.0, 'a zero acknowledged by kinematics_node')
    last = None
    published = time.monotonic()
    for _ in range(round(seconds / period)):
        if time.monotonic() - published > STALL:
            # this process stalled past kinematics_node's command timeout (a loaded machine): it
            # holds and ignores motion until a fresh zero, as after a deadman release; press again
            zero.header.stamp = probe.node.get_clock().now().to_msg()
            publisher.publish(zero)
        message = make_message()
        message.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(message)
        published = time.monotonic()
        last = seconds_of(message.header.stamp)
        probe.spin_for(period)
    return last


def seconds_of(stamp):
    """A header stamp in s."""
    return stamp.sec + 1e-9 * stamp.nanosec
