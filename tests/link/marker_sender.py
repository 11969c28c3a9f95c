"""Publishes tip_velocity on this host's graph with a marker in its frame id, for SECONDS s (a test's program).

    marker_sender.py MARKER SECONDS

It starts once the operator's link_node subscribes (at most MATCH_TIMEOUT s; exit 1 if it never
does), which relays it to the robot; the test looks for the marker on the wire.
"""

import sys
import time

import rclpy
from geometry_msgs.msg import TwistStamped

from catheter_common.discovery import apply_discovery_default
from catheter_common.qos import COMMAND_QOS

MATCH_TIMEOUT = 30.0   # s for DDS to match the link_node (well under 1 s on a quiet machine)


def main(argv):
    marker, seconds = argv[1], float(argv[2])
    apply_discovery_default()
    rclpy.init(args=argv)
    node = rclpy.create_node('marker_sender')
    publisher = node.create_publisher(TwistStamped, 'tip_velocity', COMMAND_QOS)
    deadline = time.monotonic() + MATCH_TIMEOUT
    while publisher.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print(f'no tip_velocity subscriber within {MATCH_TIMEOUT:g} s', file=sys.stderr)
            return 1
        time.sleep(0.05)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        message = TwistStamped()
        message.header.stamp = node.get_clock().now().to_msg()
        message.header.frame_id = marker
        publisher.publish(message)
        time.sleep(0.02)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
