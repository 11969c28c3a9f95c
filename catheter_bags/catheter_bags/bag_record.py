"""bag_record: record topics of the contract into a rosbag2 bag (MCAP or sqlite3).

    bag_record -o session [-s mcap|sqlite3] [--flush-period S] [TOPIC ...] [--ros-args ...]
    bag_record --recover session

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
the MCAP summary are written then). Every ``--flush-period`` seconds of wall
time (default 0.25, also under use_sim_time) what was recorded is written
out to the file (the pending MCAP chunk closed, the sqlite3 transaction
committed), so a recorder killed with SIGKILL, or crashed, loses only what
it received since: its bag lacks the index and metadata.yaml, which
``bag_record --recover session`` rebuilds from what is on disk
(catheter_bags.recovery; the MCAP is unreadable until then, as rosbags
and the mcap library both need its summary; on a complete bag it says so
and changes nothing; a bag a live recorder holds is refused). Measured over
20 SIGKILLs at random moments of a 100 Hz recording, six runs of
tests/replay/test_bag_crash.py on a shared 2-core machine: the messages of
the last 110-170 ms before the kill lost at the median, 220-240 ms at most.
The flush is a write to the operating system, not an fsync: it survives
the process, not a power cut. Its cost, 100 Hz of sensor_msgs/JointState
(228-byte payloads): 12-50 us a flush (median; at worst a few ms), and
about 145 bytes more in the MCAP file each (chunk header, message index,
chunk index; about 25 more per further topic), 2 % of that stream at
0.25 s; a sqlite3 commit takes 1.5-14 ms (median; at worst 40 ms).
"""

import argparse
import sys
from functools import partial

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from catheter_bags.bag_format import (CLOCK_TOPIC, CLOCK_TYPE, CONTRACT_TYPES, STORAGES,
                                      BagError, BagWriter, message_class)
from catheter_bags.bag_qos import CLOCK_QOS, CONTRACT_QOS, recording_qos, to_bag_qos
from catheter_bags.command_line import add_domain_option, split_ros_args, with_domain
from catheter_bags.recovery import recover
from catheter_common.entry import run
from catheter_common.params import ConfigurationError

RECORDABLE = {**{topic: (CONTRACT_TYPES[topic], CONTRACT_QOS[topic]) for topic in CONTRACT_TYPES},
              CLOCK_TOPIC: (CLOCK_TYPE, CLOCK_QOS)}

# s of wall time between two flushes of the bag to disk: a SIGKILL loses at most
# about this much (see the module docstring for what a flush costs).
FLUSH_PERIOD = 0.25
FLUSH_PERIOD_RANGE = (0.01, 10.0)  # s


class BagRecorder(Node):
    """Writes every message of ``topics`` to a new bag at ``output``."""

    def __init__(self, output, storage='mcap', topics=tuple(CONTRACT_TYPES), flush_period=FLUSH_PERIOD,
                 **kwargs):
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
        # Wall time: a paused replayed clock (use_sim_time) must not hold messages back.
        self.flush_timer = self.create_timer(flush_period, self.on_flush,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording {sorted(self.counts)} to {output} ({storage}), '
                               f'on disk every {flush_period:g} s')

    def on_matched(self, topic, status):
        # Says when a publisher is connected: what it sends from then on is recorded.
        self.get_logger().info(f'{topic}: {status.current_count} publisher(s) matched')

    def on_message(self, topic, payload):
        self.writer.write(topic, self.get_clock().now().nanoseconds, payload)
        self.counts[topic] += 1

    def on_flush(self):
        if self.writer is not None:
            self.writer.flush()

    def destroy_node(self):
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            # The context is shut down by now (SIGINT): rosout would refuse a log line.
            print(f'[bag_record] bag closed: {self.counts}', file=sys.stderr, flush=True)
        super().destroy_node()


def parse_options(argv):
    """The recorder's own options (``argv`` without the program and ROS arguments); exits 2 on a bad one."""
    parser = argparse.ArgumentParser(
        prog='bag_record', description=__doc__.split('\n')[0],
        epilog='A recorder killed (SIGKILL, a crash) leaves its messages up to its last flush on '
               'disk, without the index and metadata.yaml: bag_record --recover PATH rebuilds them.')
    task = parser.add_mutually_exclusive_group(required=True)
    task.add_argument('-o', '--output', help='bag folder to create (must not exist)')
    task.add_argument('--recover', metavar='PATH',
                      help='rebuild the index and metadata.yaml of the bag PATH whose recorder was '
                           'killed (a complete bag is left as it is), then exit')
    parser.add_argument('-s', '--storage', choices=sorted(STORAGES), default='mcap',
                        help='storage plugin (default: mcap, as Jazzy)')
    parser.add_argument('--flush-period', type=_flush_period, default=FLUSH_PERIOD, metavar='S',
                        help=f'write what was recorded to the file every S s of wall time (default '
                             f'{FLUSH_PERIOD:g}): a killed recorder loses at most about that much')
    add_domain_option(parser)
    parser.add_argument('topics', nargs='*', default=list(CONTRACT_TYPES), metavar='TOPIC',
                        help=f'topics to record (default: {" ".join(CONTRACT_TYPES)})')
    return parser.parse_args(argv)


def _flush_period(text):
    low, high = FLUSH_PERIOD_RANGE
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise argparse.ArgumentTypeError(f'expected seconds in [{low:g}, {high:g}], got {text}')
    return value


def recover_bag(path):
    """``bag_record --recover PATH``: the exit code (0: recovered or complete already,
    1: the recovery failed to write, 2: PATH is no bag it can recover)."""
    try:
        recovery = recover(path)
    except BagError as exc:
        print(f"[bag_record] option '--recover': {exc}", file=sys.stderr, flush=True)
        return 2
    except OSError as exc:  # a read-only folder, a full disk: the old files are untouched
        print(f'[bag_record] --recover {path} failed: {exc}', file=sys.stderr, flush=True)
        return 1
    print(f'[bag_record] {recovery.summary()}', file=sys.stderr, flush=True)
    return 0


def main(args=None):
    own, ros = split_ros_args(list(sys.argv if args is None else args))
    options = parse_options(own)
    if options.recover is not None:
        return recover_bag(options.recover)

    def bag_record():  # named for run()'s error line
        return BagRecorder(options.output, options.storage, options.topics, options.flush_period)

    return run(bag_record, with_domain(ros, options.domain_id))


if __name__ == '__main__':
    raise SystemExit(main())
