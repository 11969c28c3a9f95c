#!/usr/bin/env python3
"""The two ends of bench_link.py, each started as a process inside its network namespace.

    link_ends.py send OUT QUIET GO --count N [--rate HZ]
        the operator's side: publishes bend_velocity as bench_graph.py's bench node does
        (coded directions, bench/matching.py; stamped with the wall time just before
        publish()), one per period stretched by one part in N. Zero commands (the deadman
        held, the stick centred) until the file QUIET exists, nothing from then until the
        file GO exists (so that the robot link's counts can be read between), then 50 zeros
        (a fresh press) and the N coded ones; then it writes OUT (JSON: [number, wall ns] per
        coded command) and publishes nothing more until stopped
    link_ends.py record STATUS OUT
        the robot's side: records every rack_command (header stamp, source and receive
        times, positions) and writes them to OUT (JSON) when stopped. Once rack_command
        flows it calls ``calibrate`` (the emulator starts straight) and ``enable``, as
        bench_graph.py's bench node does. Appends to STATUS ``["enabled"]`` when both
        succeeded (``["refused", service, message]`` when one did not) and ``["armed"]``
        each time kinematics_node's diagnostics say it is armed (the sender's zeros reach it),
        and ``["link", {count: n}]`` with each diagnostic of the robot's link_node (its counts
        of commands relayed, stale and dropped while the operator was lost, since its start)

CLOCK_REALTIME is one clock for every namespace of the machine, so the wall times of the
two ends compare as bench_graph.py's do in one process. Both spin through
catheter_common.entry.run() with the single executor: the receive times (MessageInfo) are
read in the callback, which rclpy 7.1.6's EventsExecutor fails on.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from bench import matching
from bench.bench_graph import BEND_RATE, LISTEN_QOS, Recorder
from catheter_common.entry import run
from catheter_common.qos import COMMAND_QOS, DIAGNOSTICS_QOS
from catheter_msgs.msg import BendVelocity

SEGMENTS = 2
ZERO_FIRST = 50            # the fresh deadman press before the coded commands, as bench_graph's
READY_RACKS = 20           # rack_commands received before the recorder calibrates and enables
ARMED_STATUS = 'kinematics_node: controller'
LINK_STATUS = 'link_node: link'


def write_json(path, value):
    """Write ``value`` whole or not at all: the bench waits for the file to appear."""
    partial = Path(f'{path}.partial')
    partial.write_text(json.dumps(value))
    os.replace(partial, path)


class Sender(Node):
    def __init__(self, out, quiet, go, count, rate):
        super().__init__('bench_link_sender')
        self.out, self.quiet, self.go, self.count = out, quiet, go, count
        self.publisher = self.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self.number = None        # None: zeros until QUIET, then nothing until GO
        self.published = []       # [number, wall ns]
        self.create_timer((1.0 / rate) * (1.0 + 1.0 / count), self._tick)

    def _tick(self):
        if self.number is None:
            if os.path.exists(self.go):
                self.number = -ZERO_FIRST
            elif os.path.exists(self.quiet):
                return
        number = self.number
        if number is not None and number >= self.count:
            return   # done: holding, nothing sent
        direction = matching.direction_of(number) if number is not None and number >= 0 else None
        u, v = matching.bend_rates(direction, BEND_RATE, SEGMENTS)
        message = BendVelocity(u_rate=u, v_rate=v)
        now = time.time_ns()
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.publisher.publish(message)
        if number is None:
            return
        if number >= 0:
            self.published.append([number, now])
        self.number += 1
        if self.number >= self.count:
            write_json(self.out, self.published)


class RackRecorder(Node):
    def __init__(self, status, out):
        super().__init__('bench_link_recorder')
        self.out = out
        self.racks = []           # [stamp ns, source ns, receive ns, positions]
        self.status = open(status, 'a', encoding='utf-8')
        self.create_subscription(JointState, 'rack_command', self._on_rack, LISTEN_QOS)
        self.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics, DIAGNOSTICS_QOS)
        self.calls = [(self.create_client(Trigger, 'calibrate'), Trigger.Request()),
                      (self.create_client(SetBool, 'enable'), SetBool.Request(data=True))]
        self.in_flight = False

    def _say(self, *what):
        self.status.write(json.dumps(list(what)) + '\n')
        self.status.flush()

    def _call_next(self):
        """calibrate, then enable, each once its service is there (the bench's wait bounds it)."""
        client, request = self.calls[0]
        if client.service_is_ready():
            self.in_flight = True
            client.call_async(request).add_done_callback(self._called)

    def _called(self, future):
        client, _ = self.calls.pop(0)
        self.in_flight = False
        response = future.result()
        if not response.success:
            self.calls.clear()
            self._say('refused', client.srv_name, response.message)
        elif not self.calls:
            self._say('enabled')

    def _on_rack(self, message, info):
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        self.racks.append([stamp, info.get('source_timestamp', 0), Recorder._received(info),
                           list(message.position)])
        if len(self.racks) >= READY_RACKS and self.calls and not self.in_flight:
            self._call_next()

    def _on_diagnostics(self, message):
        for status in message.status:
            if status.name == LINK_STATUS:
                self._say('link', {kv.key: int(kv.value) for kv in status.values if kv.key.startswith('commands_')})
            if status.name == ARMED_STATUS and any(kv.key == 'armed' and kv.value == 'True'
                                                   for kv in status.values):
                self._say('armed')

    def on_exit(self):   # run() calls it on SIGINT, before the node goes
        write_json(self.out, self.racks)
        self.status.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest='kind', required=True)
    send = commands.add_parser('send')
    send.add_argument('out')
    send.add_argument('quiet')
    send.add_argument('go')
    send.add_argument('--count', type=int, required=True)
    send.add_argument('--rate', type=float, default=100.0)
    record = commands.add_parser('record')
    record.add_argument('status')
    record.add_argument('out')
    own, rest = parser.parse_known_args()
    if own.kind == 'send':
        return run(lambda: Sender(own.out, own.quiet, own.go, own.count, own.rate), [sys.argv[0]] + rest)
    return run(lambda: RackRecorder(own.status, own.out), [sys.argv[0]] + rest)


if __name__ == '__main__':
    sys.exit(main())
