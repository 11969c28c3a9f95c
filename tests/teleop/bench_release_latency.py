"""Benchmark: how soon joystick_node reacts to the pad, through a real FIFO device.

Prints the time from writing a js_event into the device file to the probe
receiving the resulting command, for a deadman press (first motion: a
command timeout after the first zero, and a catheter_state, from a stand-in
that follows at once) and a release (the zero), over several cycles. Not a
test: numbers only.

    .venv/bin/python -m tests.teleop.bench_release_latency [cycles]
"""

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from geometry_msgs.msg import TwistStamped

from catheter_teleop.fake_pad import AXIS_FULL, FakePad
from tests.harness import DomainAllocator, Graph, Probe
from tests.teleop.stand_in import KinematicsStandIn


RATE = 50.0


def main(cycles=20):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain, lock = DomainAllocator().acquire()
    with tempfile.TemporaryDirectory() as tmp:
        graph = Graph(domain, tmp)
        probe = Probe(domain, graph)
        pad = FakePad(Path(tmp) / 'js0')
        try:
            pad.plug(init_axes={2: -AXIS_FULL, 5: -AXIS_FULL})
            graph.start('joystick_node', params={'device': pad.path, 'rate': RATE, 'initial_mode': 'tip'})
            tip = probe.collect('tip_velocity', TwistStamped)
            KinematicsStandIn(probe, tip)   # a press moves once catheter_state shows it taken
            probe.wait_for_publishers('tip_velocity', timeout=30.0)
            pad.axis(0, AXIS_FULL)
            press, release = [], []
            for _ in range(cycles):
                sent = time.monotonic()
                pad.button(4, True)
                tip.wait_for(lambda m: m.twist.linear.x > 0, timeout=10.0)
                press.append(tip.arrivals[-1] - sent)
                probe.spin_for(0.1)
                sent = time.monotonic()
                pad.button(4, False)
                tip.wait_for(lambda m: m.twist.linear.x == 0.0, timeout=10.0)
                release.append(tip.arrivals[-1] - sent)
                probe.spin_for(0.1)
        finally:
            pad.unplug()
            probe.close()
            graph.close()
            lock.close()
    period_ms = 1000.0 / RATE
    for name, values in (('deadman press -> first motion', press), ('deadman release -> zero', release)):
        ms = [1000.0 * v for v in values]
        print(f'{name}: median {statistics.median(ms):.1f} ms, max {max(ms):.1f} ms '
              f'over {len(ms)} cycles (timer period {period_ms:.0f} ms)')


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
