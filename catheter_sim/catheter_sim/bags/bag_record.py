"""bag_record: record topics of the contract into a rosbag2 bag (MCAP or sqlite3).

    bag_record -o session [-s mcap|sqlite3] [TOPIC ...] [--ros-args ...]

TOPIC: any of the contract's topics (names relative to the node's namespace,
so ``--ros-args -r __ns:=/left`` records ``/left/...``) or ``/clock``;
default: every topic of the contract. Each message is stored as the CDR
bytes it arrived in (a raw subscription: nothing is decoded), logged at its
receive time on the node's clock, so with ``-p use_sim_time:=true`` log
times are the replayed clock's. Each topic is subscribed with the QoS the
contract gives its publishers (latched state arrives at once) and a deep
history, and that profile is written into the metadata for players.

A line ``<topic>: N publisher(s) matched`` is logged whenever the number of
publishers connected to a recorded topic changes: samples published before
the first such line of a (volatile) topic are not in the bag.

SIGINT or SIGTERM ends the recording and closes the bag (metadata.yaml and
the MCAP summary are written then); a bag of a process killed with SIGKILL
lacks them.
"""

import argparse
import sys
from functools import partial

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from catheter_common.entry import run
from catheter_common.params import ConfigurationError
from catheter_sim.bags.bag_format import (CLOCK_TOPIC, CLOCK_TYPE, CONTRACT_TYPES, STORAGES, BagError,
                                     BagWriter, message_class)
from catheter_sim.bags.command_line import add_domain_option, split_ros_args, with_domain
from catheter_sim.bags.bag_qos import CLOCK_QOS, CONTRACT_QOS, recording_qos, to_bag_qos

RECORDABLE = {**{topic: (CONTRACT_TYPES[topic], CONTRACT_QOS[topic]) for topic in CONTRACT_TYPES},
              CLOCK_TOPIC: (CLOCK_TYPE, CLOCK_QOS)}


class BagRecorder(Node):
    """Writes every message of ``topics`` to a new bag at ``output``."""

    def __init__(self, output, storage='mcap', topics=tuple(CONTRACT_TYPES), **kwargs):
        super().__init__('bag_record', **kwargs)
        unknown = [t for t in topics if t not in RECORDABLE]
        if unknown:
            raise ConfigurationError(f'topics {unknown} are not in the contract: '
                                     f'choose from {sorted(RECORDABLE)}')
        try:
            self.writer = BagWriter(output, storage)
        except BagError as exc:
            raise ConfigurationError(f"option '--output': {exc}") from None
        self.counts = {}
        for topic in dict.fromkeys(topics):
            msgtype, profile = RECORDABLE[topic]
            name = self.resolve_topic_name(topic)
            self.writer.add_topic(name, msgtype, [to_bag_qos(profile)])
            self.counts[name] = 0
            self.create_subscription(
                message_class(msgtype), topic, partial(self.on_message, name), recording_qos(profile),
                raw=True, event_callbacks=SubscriptionEventCallbacks(
                    matched=partial(self.on_matched, name)))
        self.get_logger().info(f'recording {sorted(self.counts)} to {output} ({storage})')

    def on_matched(self, topic, status):
        # Says when a publisher is connected: what it sends from then on is recorded.
        self.get_logger().info(f'{topic}: {status.current_count} publisher(s) matched')

    def on_message(self, topic, payload):
        self.writer.write(topic, self.get_clock().now().nanoseconds, payload)
        self.counts[topic] += 1

    def destroy_node(self):
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            # The context is shut down by now (SIGINT): rosout would refuse a log line.
            print(f'[bag_record] bag closed: {self.counts}', file=sys.stderr, flush=True)
        super().destroy_node()


def parse_options(argv):
    """The recorder's own options (``argv`` without the program and ROS arguments); exits 2 on a bad one."""
    parser = argparse.ArgumentParser(prog='bag_record', description=__doc__.split('\n')[0])
    parser.add_argument('-o', '--output', required=True, help='bag folder to create (must not exist)')
    parser.add_argument('-s', '--storage', choices=sorted(STORAGES), default='mcap',
                        help='storage plugin (default: mcap, as Jazzy)')
    add_domain_option(parser)
    parser.add_argument('topics', nargs='*', default=list(CONTRACT_TYPES), metavar='TOPIC',
                        help=f'topics to record (default: {" ".join(CONTRACT_TYPES)})')
    return parser.parse_args(argv)


def main(args=None):
    own, ros = split_ros_args(list(sys.argv if args is None else args))
    options = parse_options(own)

    def BagRecorderNode():  # noqa: N802 - named for run()'s error line
        return BagRecorder(options.output, options.storage, options.topics)

    return run(BagRecorderNode, with_domain(ros, options.domain_id))


if __name__ == '__main__':
    raise SystemExit(main())
