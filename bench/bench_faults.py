#!/usr/bin/env python3
"""A latched servo shutdown: how long until torque is off on every servo, and until it is said.

    .venv/bin/python -m bench.bench_faults [--injections N] [--quick] [--json FILE]

dxl_emulator (4 servos on a pty) and driver_node at 100 Hz with its default
status (2 Hz) and diagnostics (1 Hz) rates, each a process, in a ROS domain
of their own (LOCALHOST discovery); a bench-side node in a private context
calibrates and enables the driver and listens to ``diagnostics``.

Each injection is ``hw_error ID overload`` on the emulator's control socket,
after a pause of random length (so the latch falls at a random phase of the
driver's status read and diagnostics timer). The emulator latches the
shutdown (torque off on that servo, the Alert bit in every status packet)
and records its own time of the latch, which is where both figures start:

- torque off: the emulator's receive time of the last Torque Enable(64) = 0
  write to the other servos (the latched one switched itself off);
- diagnostic: the bench node's receive time (the middleware's) of the first
  ERROR diagnostic of driver_node naming the servo and the overload.

Then ``clear_fault`` and ``enable``, as a user would. The latencies are
printed in ms and in control periods (median and max over the injections).
Before and after the injections, bytes on the wire per control cycle over a
window without faults (the emulator's byte counters over its count of Sync
Writes of goals), beside what the protocol needs for them. Nothing asserts
a time: the machine is shared.
"""

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from bench import stats
from catheter_driver.dxl_emulator import send_command
from catheter_harness.domains import hold_domain
from catheter_harness.observer import PrivateNode
from catheter_harness.processes import ProcessGroup

SERVOS = 4
IDS = list(range(1, SERVOS + 1))
RATE = 100.0                 # Hz, driver_node's control_rate
STATUS_RATE = 2.0            # Hz, driver_node's default status_rate (the slow loop)
PREFERRED_DOMAIN = 97
# s: a driver starved on a loaded machine must not trip the 0.1 s default (another fault)
WATCHDOG_TIMEOUT = 0.5
PAUSE = (0.3, 1.3)           # s of enabled driver before each injection (uniform)
LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class Listener:
    """The bench-side node: services, and driver_node's diagnostics with receive times."""

    def __init__(self, domain_id, group):
        # the default executor: the middleware's receive times (MessageInfo) are read;
        # its waits fail at once when a process of ``group`` dies
        self.private = PrivateNode('bench_faults', domain_id=domain_id, graph=group)
        self.node = self.private.node
        self.diagnostics = []   # (receive wall ns, DiagnosticArray)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics,
                                      LISTEN_QOS)

    def _on_diagnostics(self, message, info):
        received = info.get('received_timestamp', 0) if isinstance(info, dict) else 0
        self.diagnostics.append((received or time.time_ns(), message))

    def call(self, service_type, name, request, timeout=15.0):
        return self.private.call(service_type, name, request, timeout=timeout)

    def spin_for(self, seconds):
        self.private.spin_for(seconds)

    def close(self):
        self.private.close()


def start_graph(group, directory):
    link, control = str(directory / 'ttyDXL'), str(directory / 'ttyDXL.sock')
    group.start('dxl_emulator', args=['--link', link, '--control', control], name='dxl_emulator',
                ready=(link, control))
    group.start('driver_node', name='driver_node', params={
        'port': link, 'calibration_file': str(directory / 'calibration.yaml'),
        'control_rate': RATE, 'status_rate': STATUS_RATE, 'diagnostics_rate': 1.0,
        'watchdog_timeout': WATCHDOG_TIMEOUT})
    return control


def goal_cycles(goals):
    """Control cycles in a goal log: Sync Writes (one time) that reached every servo."""
    writes = {}
    for record in goals:
        writes.setdefault(record['time'], set()).add(record['id'])
    return sum(1 for ids in writes.values() if len(ids) == SERVOS)


def bytes_per_cycle(listener, control, seconds):
    """Bytes on the wire per control cycle over ``seconds`` without faults."""
    send_command(control, 'record on')
    before = send_command(control, 'stats')
    listener.spin_for(seconds)
    after = send_command(control, 'stats')
    cycles = goal_cycles(send_command(control, 'goals')['goals'])
    send_command(control, 'record off')
    wire = (after['rx_bytes'] - before['rx_bytes']) + (after['tx_bytes'] - before['tx_bytes'])
    return {'cycles': cycles, 'bytes_per_cycle': wire / cycles if cycles else float('nan'),
            'minimum': stats.cycle_minimum_bytes(SERVOS),
            'expected_with_status': stats.expected_bytes_per_cycle(SERVOS, RATE, STATUS_RATE)}


def error_diagnostic(message, dxl_id):
    """Whether a DiagnosticArray is driver_node's ERROR naming servo ``dxl_id``'s overload."""
    return any(s.level == DiagnosticStatus.ERROR and s.name.startswith('driver_node')
               and f'servo ID {dxl_id}: overload' in s.message for s in message.status)


def inject(listener, control, group, dxl_id, offset_ns):
    """One latched overload on ``dxl_id``; returns its latencies, s."""
    send_command(control, 'events')   # forget what came before
    seen = len(listener.diagnostics)
    answer = send_command(control, f'hw_error {dxl_id} overload')
    if not answer.get('ok'):
        raise RuntimeError(f'hw_error: {answer}')
    events = []

    def diagnostic():
        for received, message in listener.diagnostics[seen:]:
            if error_diagnostic(message, dxl_id):
                return received
        return None

    received = listener.private.wait_until(diagnostic, 10.0, f'the ERROR diagnostic of servo {dxl_id}')

    def torque_off_everywhere():
        events.extend(send_command(control, 'events')['events'])
        latch = next((e['time'] for e in events
                      if e['event'] == 'hardware_error' and e['id'] == dxl_id), None)
        if latch is None:
            return None
        off = {}
        for e in events:
            if e['event'] == 'torque' and e['value'] == 0 and e['time'] >= latch:
                off.setdefault(e['id'], e['time'])
        healthy = [i for i in IDS if i != dxl_id]
        return (latch, max(off[i] for i in healthy)) if all(i in off for i in healthy) else None

    latch, torque_off = listener.private.wait_until(torque_off_everywhere, 10.0,
                                                    'the torque-off writes to every servo')
    latch_wall_ns = latch * 1e9 + offset_ns
    return {'id': dxl_id, 'to_torque_off': torque_off - latch,
            'to_diagnostic': (received - latch_wall_ns) * 1e-9}


def recover(listener, group):
    for service_type, name, request in ((Trigger, 'clear_fault', Trigger.Request()),
                                        (SetBool, 'enable', SetBool.Request(data=True))):
        response = listener.call(service_type, name, request)
        if not response.success:
            raise RuntimeError(f'{name}: {response.message}\n{group.report()}')


def summary(values, period):
    return {'median_ms': statistics.median(values) * 1e3, 'max_ms': max(values) * 1e3,
            'median_periods': statistics.median(values) / period,
            'max_periods': max(values) / period, 'n': len(values)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--injections', type=int, help='latched overloads (default 30, quick 10)')
    parser.add_argument('--quick', action='store_true', help='fewer injections, shorter windows')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--json', help='write the results to this file')
    args = parser.parse_args(argv)
    injections = args.injections or (10 if args.quick else 30)
    window = 3.0 if args.quick else 6.0
    rng = random.Random(args.seed)
    period = 1.0 / RATE
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain, lock = hold_domain(PREFERRED_DOMAIN)  # skips a domain a test run holds
    results = {'load_before': os.getloadavg(), 'rate': RATE, 'status_rate': STATUS_RATE,
               'diagnostics_rate': 1.0, 'domain_id': domain}
    with tempfile.TemporaryDirectory(prefix='bench_faults-') as tmp:
        directory = Path(tmp)
        group = ProcessGroup(domain, directory)
        listener = None
        try:
            control = start_graph(group, directory)
            listener = Listener(domain, group)
            listener.private.wait_until(lambda: listener.diagnostics, 30.0, 'diagnostics of driver_node')
            for service_type, name, request in ((Trigger, 'calibrate', Trigger.Request()),
                                                (SetBool, 'enable', SetBool.Request(data=True))):
                response = listener.call(service_type, name, request)
                if not response.success:
                    raise RuntimeError(f'{name}: {response.message}\n{group.report()}')
            print(f'bytes per cycle, {window:g} s without faults', flush=True)
            results['bus_before'] = bytes_per_cycle(listener, control, window)
            print(f'{injections} latched overloads at 100 Hz', flush=True)
            offset_ns = time.time_ns() - time.monotonic_ns()   # emulator (monotonic) -> wall
            samples = []
            for number in range(injections):
                listener.spin_for(rng.uniform(*PAUSE))
                sample = inject(listener, control, group, IDS[number % SERVOS], offset_ns)
                samples.append(sample)
                print(f"  servo {sample['id']}: torque off {sample['to_torque_off'] * 1e3:7.1f} ms, "
                      f"ERROR diagnostic {sample['to_diagnostic'] * 1e3:7.1f} ms", flush=True)
                recover(listener, group)
            listener.spin_for(0.5)
            print(f'bytes per cycle, {window:g} s without faults (after the injections)',
                  flush=True)
            results['bus_after'] = bytes_per_cycle(listener, control, window)
        finally:
            if listener is not None:
                listener.close()
            group.close()
    lock.close()
    results['samples'] = samples
    results['to_torque_off'] = summary([s['to_torque_off'] for s in samples], period)
    results['to_diagnostic'] = summary([s['to_diagnostic'] for s in samples], period)
    results['load_after'] = os.getloadavg()
    print(f"\nlatch -> {'':24} median ms   max ms   median periods   max periods  "
          f"(n = {len(samples)}, period {period * 1e3:g} ms)")
    for key, what in (('to_torque_off', 'torque off on every servo'),
                      ('to_diagnostic', 'ERROR diagnostic')):
        entry = results[key]
        print(f"         {what:<26} {entry['median_ms']:9.1f} {entry['max_ms']:8.1f} "
              f"{entry['median_periods']:16.1f} {entry['max_periods']:13.1f}")
    for key in ('bus_before', 'bus_after'):
        entry = results[key]
        print(f"bytes per cycle {key[4:]:>6} the injections: {entry['bytes_per_cycle']:.1f} B over "
              f"{entry['cycles']} cycles (protocol minimum {entry['minimum']} B, with the 2 Hz "
              f"status reads {entry['expected_with_status']:.1f} B)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == '__main__':
    sys.exit(main())
