"""Driving kinematics_node from a test's probe as a teleop does: a deadman press, then commands."""

from geometry_msgs.msg import TwistStamped

# s of zeros before motion. Longer than a teleop's 0.1 s: on a loaded machine the
# subscription may match the probe's publisher a while after the publisher matched it.
ARMING_SECONDS = 0.3


def drive(probe, publisher, make_message, seconds, period=0.05):
    """Publish a freshly stamped command every ``period`` s for ``seconds``; returns the last stamp.

    Zeros go first, as a teleop's deadman press sends them: kinematics_node ignores
    motion after start or a timeout until a zero arrives. For ARMING_SECONDS, longer
    than a teleop's 0.1 s: on a loaded machine the subscription may match this
    publisher a while after the publisher matched it.
    """
    zero = make_message()
    if isinstance(zero, TwistStamped):
        zero.twist.linear.x = zero.twist.linear.y = zero.twist.linear.z = 0.0
    else:
        zero.u_rate, zero.v_rate, zero.insertion_rate = [0.0] * len(zero.u_rate), [0.0] * len(zero.v_rate), 0.0
    # matched by the middleware, not only seen in the graph: else the zero is lost
    probe.wait_until(lambda: publisher.get_subscription_count() > 0, 20.0, 'the publisher matched')
    for _ in range(round(ARMING_SECONDS / period)):
        zero.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(zero)
        probe.spin_for(period)
    last = None
    for _ in range(round(seconds / period)):
        message = make_message()
        message.header.stamp = probe.node.get_clock().now().to_msg()
        publisher.publish(message)
        last = seconds_of(message.header.stamp)
        probe.spin_for(period)
    return last


def seconds_of(stamp):
    """A header stamp in s."""
    return stamp.sec + 1e-9 * stamp.nanosec
