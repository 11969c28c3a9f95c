"""A test-side observer that runs where the test's own probe cannot: inside a network namespace.

    observer.py OUTPUT TOPIC...   (TOPIC: joint_states, rack_command, bend_velocity, tip_velocity,
                                   diagnostics)

Appends one JSON line per message to OUTPUT, flushed at once: ``[monotonic s, topic, values,
header stamp ns]`` (positions for JointState, u/v rates for BendVelocity, the linear velocity
for TwistStamped, ``[name, level, message, {key: value}]`` per status for DiagnosticArray),
and every 0.25 s ``[time, 'publishers', {topic: count}]``: what discovery has found.
CLOCK_MONOTONIC is shared across network namespaces, so the test compares these times
with its own. Stops on SIGINT/SIGTERM.
"""

import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from catheter_common.discovery import apply_discovery_default
from catheter_msgs.msg import BendVelocity

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
TOPICS = {
    'joint_states': (JointState, lambda m: list(m.position)),
    'rack_command': (JointState, lambda m: list(m.position)),
    'bend_velocity': (BendVelocity, lambda m: list(m.u_rate) + list(m.v_rate) + [m.insertion_rate]),
    'tip_velocity': (TwistStamped, lambda m: [m.twist.linear.x, m.twist.linear.y, m.twist.linear.z]),
    'diagnostics': (DiagnosticArray, lambda m: [[s.name, int.from_bytes(s.level, 'little'), s.message,
                                                 {kv.key: kv.value for kv in s.values}] for s in m.status]),
}


def main(argv):
    output, topics = argv[1], argv[2:]
    apply_discovery_default()  # as every node of the stack: this machine only unless told otherwise
    rclpy.init(args=argv)
    node = rclpy.create_node('reliability_observer')
    with open(output, 'a', encoding='utf-8') as stream:
        def writer(topic, values_of):
            def on_message(message):
                stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
                stream.write(json.dumps([time.monotonic(), topic, values_of(message), stamp]) + '\n')
                stream.flush()
            return on_message

        for topic in topics:
            message_type, values_of = TOPICS[topic]
            node.create_subscription(message_type, topic, writer(topic, values_of), QOS)

        def count_publishers():
            counts = {topic: node.count_publishers(topic) for topic in topics}
            stream.write(json.dumps([time.monotonic(), 'publishers', counts]) + '\n')
            stream.flush()
        node.create_timer(0.25, count_publishers)
        try:
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


def read(path, stamps=False):
    """The lines written so far, as (time, topic, values), with ``stamps`` (time, topic, values,
    header stamp ns or None); a half-written last line is left out."""
    records = []
    try:
        with open(path, encoding='utf-8') as stream:
            for line in stream:
                if line.endswith('\n'):
                    record = json.loads(line)
                    records.append(tuple((record + [None])[:4]) if stamps else tuple(record[:3]))
    except FileNotFoundError:
        pass
    return records


if __name__ == '__main__':
    sys.exit(main(sys.argv))
