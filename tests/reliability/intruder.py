"""A node without keys on another host, trying to steer the catheter and read its state.

    intruder.py OUTPUT

Publishes tip_velocity at 50 Hz (zeros until a subscriber matched and 10 more, as a
deadman press sends one, then 3 mm/s in catheter_base x) and subscribes joint_states. Appends JSON lines to OUTPUT:
``[monotonic s, 'joint_states', positions]`` per message received and, every 0.25 s,
``[t, 'reach', {'tip_velocity_subscribers': matched, 'joint_states_publishers': seen}]``.
It takes the environment as given (no discovery default): the test gives it the most
open one.
"""

import json
import sys
import time

import rclpy
from geometry_msgs.msg import TwistStamped
from observer import QOS
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState

from catheter_common.qos import COMMAND_QOS


def main(argv):
    output = argv[1]
    rclpy.init(args=argv)
    node = rclpy.create_node('intruder')
    zeros_after_match = [10]
    with open(output, 'a', encoding='utf-8') as stream:
        def write(record):
            stream.write(json.dumps(record) + '\n')
            stream.flush()

        tip = node.create_publisher(TwistStamped, 'tip_velocity', COMMAND_QOS)
        node.create_subscription(JointState, 'joint_states',
                                 lambda m: write([time.monotonic(), 'joint_states', list(m.position)]), QOS)

        def steer():
            message = TwistStamped()
            message.header.stamp = node.get_clock().now().to_msg()
            message.header.frame_id = 'catheter_base'
            if tip.get_subscription_count() and zeros_after_match[0]:
                zeros_after_match[0] -= 1
            message.twist.linear.x = 0.0 if zeros_after_match[0] else 0.003
            tip.publish(message)

        def reach():
            write([time.monotonic(), 'reach', {'tip_velocity_subscribers': tip.get_subscription_count(),
                                               'joint_states_publishers': node.count_publishers('joint_states')}])

        node.create_timer(0.02, steer)
        node.create_timer(0.25, reach)
        try:
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
