"""Publishes tip_velocity on this host's graph with a marker in its frame id, for SECONDS s (a test's program).

    marker_sender.py MARKER SECONDS

The operator's link_node relays it to the robot; the test looks for the marker on the wire.
"""

import sys
import time

import rclpy
from geometry_msgs.msg import TwistStamped

from catheter_common.discovery import apply_discovery_default
from catheter_common.qos import COMMAND_QOS


def main(argv):
    marker, seconds = argv[1], float(argv[2])
    apply_discovery_default()
    rclpy.init(args=argv)
    node = rclpy.create_node('marker_sender')
    publisher = node.create_publisher(TwistStamped, 'tip_velocity', COMMAND_QOS)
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
