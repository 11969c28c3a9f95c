#!/usr/bin/env python3
"""The bare rclpy baselines the benchmarks compare our nodes with (started as processes).

    bare_nodes.py timer [--rate HZ] [--executor single|events]
        a node with one timer and an empty callback: what rclpy costs at a rate
    bare_nodes.py hop [--rate HZ] [--executor single|events]
        publishes catheter_msgs/BendVelocity (the benchmark's command message,
        same size) on ``bench_hop`` at a rate, each stamped with the wall time
        just before publish() and numbered in ``insertion_rate``: the other
        process measures the one-hop latency and counts losses
    bare_nodes.py kinematics_io [--rate HZ] [--executor single|events]
        kinematics_node's traffic without its work: subscribes joint_states,
        bend_velocity and tip_velocity with its QoS, and at each command
        (its timer EVENT_TIMER_PERIODS periods later, as there, then at rate) publishes rack_command
        (the racks held where they are), catheter_state and /tf, built once
        and restamped: what rclpy and the middleware cost at that node's
        place in the graph

Both spin through catheter_common.entry.run(), as our nodes do.
"""

import argparse
import sys
import time

from rclpy.node import Node

from catheter_common.entry import run
from catheter_common.qos import COMMAND_QOS
from catheter_msgs.msg import BendVelocity


def timer_node(rate):
    def factory():
        node = Node('bare_timer')
        node.create_timer(1.0 / rate, lambda: None)
        return node
    return factory


def hop_node(rate):
    def factory():
        node = Node('bare_hop')
        publisher = node.create_publisher(BendVelocity, 'bench_hop', COMMAND_QOS)
        count = [0]

        def publish():
            message = BendVelocity(u_rate=[0.0, 0.0], v_rate=[0.0, 0.0])
            message.insertion_rate = float(count[0])
            now = time.time_ns()
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
            publisher.publish(message)
            count[0] += 1

        node.create_timer(1.0 / rate, publish)
        return node
    return factory


def kinematics_io_node(rate):
    from geometry_msgs.msg import TransformStamped, TwistStamped
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from catheter_common.names import DEFAULT_ACTUATORS
    from catheter_common.qos import JOINT_FEEDBACK_QOS, STATE_QOS, TF_QOS
    from catheter_kinematics.kinematics_node import EVENT_TIMER_PERIODS
    from catheter_msgs.msg import CatheterState, SegmentState

    def factory():
        node = Node('kinematics_io')
        period_ns = int(1e9 / rate)
        racks = JointState(name=list(DEFAULT_ACTUATORS), position=[0.0] * len(DEFAULT_ACTUATORS))
        state = CatheterState(commanded=[SegmentState()] * 2, measured=[SegmentState()] * 2)
        frames = TFMessage(transforms=[TransformStamped() for _ in range(4)])
        outputs = [(node.create_publisher(JointState, 'rack_command', COMMAND_QOS), racks, [racks]),
                   (node.create_publisher(CatheterState, 'catheter_state', STATE_QOS), state, [state]),
                   (node.create_publisher(TFMessage, '/tf', TF_QOS), frames, frames.transforms)]

        def publish():
            stamp = node.get_clock().now().to_msg()
            for publisher, message, stamped in outputs:
                for part in stamped:
                    part.header.stamp = stamp
                publisher.publish(message)

        def on_timer():
            if timer.timer_period_ns != period_ns:
                timer.timer_period_ns = period_ns
                timer.reset()
            publish()

        def on_command(message):
            timer.timer_period_ns = int(period_ns * EVENT_TIMER_PERIODS)
            timer.reset()
            publish()

        timer = node.create_timer(1.0 / rate, on_timer)
        node.create_subscription(JointState, 'joint_states', lambda message: None, JOINT_FEEDBACK_QOS)
        node.create_subscription(BendVelocity, 'bend_velocity', on_command, COMMAND_QOS)
        node.create_subscription(TwistStamped, 'tip_velocity', on_command, COMMAND_QOS)
        return node
    return factory


NODES = {'timer': timer_node, 'hop': hop_node, 'kinematics_io': kinematics_io_node}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('kind', choices=tuple(NODES))
    parser.add_argument('--rate', type=float, default=100.0)
    own, rest = parser.parse_known_args()
    factory = NODES[own.kind](own.rate)
    return run(factory, [sys.argv[0]] + rest)


if __name__ == '__main__':
    sys.exit(main())
