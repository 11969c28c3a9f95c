"""bag_play: publish a rosbag2 bag at its recorded timing, with /clock.

    bag_play BAG [-r RATE] [--topics T ...] [--remap FROM:=TO ...] [-l]
             [--clock-rate HZ] [--start-offset S] [--playback-duration S]
             [--wait-for TOPIC=N ...] [--wait-timeout S] [--start-paused]
             [--exit-when-done]

Reads MCAP and sqlite3 bags in the standard rosbag2 layout (ours, or
``ros2 bag record``'s). Messages are published as their stored CDR bytes,
each topic with the contract's QoS (a topic outside the contract: the QoS
the bag says its publisher offered), under its recorded name or its remap.
A recorded /clock is never replayed: the player publishes its own
(rosgraph_msgs/Clock, the QoS rclpy's time source subscribes with), so
nodes started with ``-p use_sim_time:=true`` follow the bag's time.

The clock runs over the whole bag (first to last log time of any topic,
even with ``--topics``), or from ``--start-offset`` for
``--playback-duration`` seconds of bag time, which may reach past the last
message so that a graph can settle. It advances in steps of
1/``--clock-rate`` bag seconds (default 100 Hz, the stack's control rate:
choose a rate at least that of the nodes that follow, ideally a multiple);
see catheter_bags.playback for what is released when. Precision: a message
is published on the clock step grid (up to one step early, half a step
late, in bag time), plus the lateness of a wall timer of period step/rate;
lateness does not accumulate. Measured on a shared 2-core machine at a load
average of 6.5, grid error aside: 90 % of messages within -0.7..+4.7 ms of
their recorded offsets at 100 Hz (worst +10 ms), -0.8..+3.8 ms at 1 kHz
(worst +6.8 ms). Nodes on use_sim_time see exact bag times regardless.

``--wait-for TOPIC=N`` holds playback until N subscribers matched TOPIC
(a published name, or /clock), at most ``--wait-timeout`` s (exit code 1
then); ``--start-paused`` holds it until the service ``~/resume``
(std_srvs/Trigger, ``/bag_play/resume`` by default) is called, and the
wait-for conditions hold (their timeout runs from then). While held, /clock
is published at the start time, so that nodes with use_sim_time start up.
After the end /clock is held there for 0.1 s (END_CLOCK_HOLD), then the node keeps its latched
topics up until SIGINT, unless ``--exit-when-done`` (exit code 0).
"""

import argparse
import sys
import time
from functools import partial

from builtin_interfaces.msg import Time as TimeMessage
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from std_srvs.srv import Trigger

from catheter_bags.bag_format import (CLOCK_TOPIC, BagError, absolute_topic, bag_info,
                                      message_class, read_messages)
from catheter_bags.bag_qos import CLOCK_QOS, DEFAULT_QOS, contract_qos, from_bag_qos
from catheter_bags.command_line import add_domain_option, split_ros_args, with_domain
from catheter_bags.playback import Playback
from catheter_common.entry import run
from catheter_common.params import ConfigurationError

NS = 1_000_000_000


# s of wall time /clock is held at the bag's end, republished every step, before the timer stops
# (and --exit-when-done exits): a best-effort sample has no acknowledgment to wait for, and the
# last one, published just before the process ended, was lost now and then on a busy machine
END_CLOCK_HOLD = 0.1


class BagPlayer(Node):
    """Plays one bag; ``exit_code`` becomes the process exit code when playback is over."""

    def __init__(self, options, **kwargs):
        super().__init__('bag_play', **kwargs)
        self.options = options
        try:
            info = bag_info(options.bag)
        except BagError as exc:
            raise ConfigurationError(f"argument 'bag': {exc}") from None
        topics = self._selected_topics(info)
        remaps = _parse_remaps(options.remap, topics)
        self.publishers_by_topic = {}
        for topic in topics:
            name = remaps.get(topic, topic)
            qos = contract_qos(name) or from_bag_qos(info.topics[topic].qos) or DEFAULT_QOS
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(info.topics[topic].msgtype), name, qos)
        self.clock_publisher = self.create_publisher(ClockMessage, CLOCK_TOPIC, CLOCK_QOS)

        start = info.start + int(options.start_offset * NS)
        end = info.end if options.playback_duration is None else start + int(
            options.playback_duration * NS)
        if start > end:
            raise ConfigurationError(f"option '--start-offset': {options.start_offset} s is past "
                                     f"the bag's end ({(info.end - info.start) / NS:.3f} s)")
        step = int(round(NS / options.clock_rate))
        self.playback = Playback(partial(read_messages, options.bag, topics, start, end),
                                 start, end, step, options.rate, options.loop)
        self.waiting = self._wait_conditions(options.wait_for)
        self.wait_deadline = time.monotonic() + options.wait_timeout
        self.paused = options.start_paused
        self.create_service(Trigger, '~/resume', self.on_resume)
        self.exit_code = None  # set at the end: run() then stops the process in order
        self.end_held_until = None   # monotonic s: /clock is held at the end until then
        self.published = 0
        # Wall time drives playback even when this node has use_sim_time set.
        self.timer = self.create_timer(step / NS / options.rate, self.on_timer,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{options.bag}: {len(topics)} topics, {(end - start) / NS:.3f} s of bag time at '
            f'rate {options.rate:g}, /clock at {options.clock_rate:g} Hz'
            + (', looping' if options.loop else ''))

    def _selected_topics(self, info):
        recorded = [t for t in info.topics if t != CLOCK_TOPIC]
        if self.options.topics:
            wanted = [absolute_topic(t) for t in self.options.topics]
            missing = [t for t in wanted if t not in recorded]
            if missing:
                raise ConfigurationError(f"option '--topics': {missing} not in the bag, "
                                         f'which has {recorded}')
            for topic in wanted:
                try:
                    message_class(info.topics[topic].msgtype)
                except BagError as exc:
                    raise ConfigurationError(f"option '--topics': {topic}: {exc}") from None
            return wanted
        playable = []
        for topic in recorded:
            try:
                message_class(info.topics[topic].msgtype)
                playable.append(topic)
            except BagError as exc:
                self.get_logger().warning(f'not playing {topic}: {exc}')
        return playable

    def _wait_conditions(self, specs):
        published = {p.topic_name: p for p in [*self.publishers_by_topic.values(), self.clock_publisher]}
        conditions = {}
        for spec in specs:
            topic, _, count = spec.partition('=')
            topic = absolute_topic(topic)
            if topic not in published or not count.isdigit():
                raise ConfigurationError(f"option '--wait-for' {spec!r}: expected TOPIC=N with "
                                         f'TOPIC one of {sorted(published)}')
            conditions[published[topic]] = int(count)
        return conditions

    def on_resume(self, request, response):
        was_paused, self.paused = self.paused, False
        if was_paused:
            self.wait_deadline = time.monotonic() + self.options.wait_timeout
        response.success = True
        response.message = 'playing' if was_paused else 'was not paused'
        return response

    def on_timer(self):
        if self.exit_code is not None:
            return
        if self.paused or self.waiting:
            # Held at the start, as a paused `ros2 bag play` holds its clock:
            # nodes with use_sim_time start up (and latch their state) at that time.
            self._publish_clock(self.playback.start)
            if not self.paused:
                self._check_subscribers()
            return
        messages, clock = self.playback.advance(time.monotonic())
        for message in messages:
            self.publishers_by_topic[message.topic].publish(message.payload)
        self.published += len(messages)
        if clock is not None:
            self._publish_clock(clock)
        if not self.playback.done:
            return
        if self.end_held_until is None:
            self.end_held_until = time.monotonic() + END_CLOCK_HOLD
            self.get_logger().info(f'done: {self.published} messages published'
                                   + (' (exiting)' if self.options.exit_when_done else ''))
        elif time.monotonic() < self.end_held_until:
            self._publish_clock(self.playback.end)
        else:
            self.timer.cancel()
            if self.options.exit_when_done:
                self.exit_code = 0

    def _check_subscribers(self):
        self.waiting = {p: n for p, n in self.waiting.items() if p.get_subscription_count() < n}
        if not self.waiting:
            self.get_logger().info('subscribers matched: playing')
        elif time.monotonic() > self.wait_deadline:
            self.get_logger().error('gave up waiting for subscribers: ' + ', '.join(
                f'{p.topic_name} has {p.get_subscription_count()} of {n}'
                for p, n in self.waiting.items()))
            self.exit_code = 1

    def _publish_clock(self, bag_time):
        self.clock_publisher.publish(ClockMessage(clock=TimeMessage(
            sec=bag_time // NS, nanosec=bag_time % NS)))


def _parse_remaps(specs, topics):
    remaps = {}
    for spec in specs:
        source, separator, target = spec.partition(':=')
        if not separator or not target or absolute_topic(source) not in topics:
            raise ConfigurationError(f"option '--remap' {spec!r}: expected FROM:=TO with FROM one "
                                     f'of the played topics {topics}')
        remaps[absolute_topic(source)] = target
    return remaps


def _positive(text):
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text}')
    return value


def _non_negative(text):
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text}')
    return value


def parse_options(argv):
    """The player's own options (``argv`` without the program and ROS arguments); exits 2 on a bad one."""
    parser = argparse.ArgumentParser(prog='bag_play', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='rosbag2 bag folder (metadata.yaml + .mcap or .db3)')
    parser.add_argument('-r', '--rate', type=_positive, default=1.0, help='bag seconds per wall second')
    parser.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO', help='publish FROM as TO')
    parser.add_argument('-l', '--loop', action='store_true', help='start over at the end')
    parser.add_argument('--clock-rate', type=_positive, default=100.0,
                        help='/clock steps per bag second (default 100)')
    parser.add_argument('--start-offset', type=_non_negative, default=0.0,
                        help='start this many bag seconds after the first message')
    parser.add_argument('--playback-duration', type=_non_negative, default=None,
                        help='play this many bag seconds (may reach past the last message)')
    parser.add_argument('--wait-for', action='append', default=[], metavar='TOPIC=N',
                        help='hold playback until TOPIC has N subscribers')
    parser.add_argument('--wait-timeout', type=_positive, default=30.0, help='for --wait-for, s')
    parser.add_argument('--start-paused', action='store_true',
                        help='wait for a call of the ~/resume service (std_srvs/Trigger)')
    parser.add_argument('--exit-when-done', action='store_true', help='exit 0 at the end')
    add_domain_option(parser)
    return parser.parse_args(argv)


def main(args=None):
    own, ros = split_ros_args(list(sys.argv if args is None else args))
    options = parse_options(own)

    def bag_play():  # named for run()'s error line
        return BagPlayer(options)

    # run() waits, at the end, until the last messages are acknowledged (/clock is best effort:
    # the player holds it at the end instead, END_CLOCK_HOLD)
    return run(bag_play, with_domain(ros, options.domain_id))


if __name__ == '__main__':
    raise SystemExit(main())
