#!/usr/bin/env python3
"""The bare rclpy baselines the benchmarks compare our nodes with (started as processes).

    bare_nodes.py timer [--rate HZ] [--executor single|events]
        a node with one timer and an empty callback: what rclpy costs at a rate
    bare_nodes.py hop [--rate HZ] [--executor single|events]
        publishes catheter_msgs/BendVelocity (the benchmark's command message,
        same size) on ``bench_hop`` at a rate, each stamped with the wall time
        just before publish() and numbered in ``insertion_rate``: the other
        process measures the one-hop latency and counts losses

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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('kind', choices=('timer', 'hop'))
    parser.add_argument('--rate', type=float, default=100.0)
    own, rest = parser.parse_known_args()
    factory = (timer_node if own.kind == 'timer' else hop_node)(own.rate)
    return run(factory, [sys.argv[0]] + rest)


if __name__ == '__main__':
    sys.exit(main())
