#!/usr/bin/env python3
"""Command-to-motion latency, loop timing, CPU and bus bytes of the real node processes.

    .venv/bin/python -m bench.bench_graph [--quick] [--seconds S] [--json FILE]

The graph is the one a lab runs: kinematics_node + driver_node + dxl_emulator
(4 servos on a pty, through dynamixel-sdk), in a ROS domain of its own
(ROS_DOMAIN_ID 96, this machine only: catheter_common.discovery). A bench-side
node in a private context publishes one command per period on
``bend_velocity``; each changes the direction of the bending rates, so every
rack_command and every goal written on the bus can be traced to the command
that caused it (bench/matching.py says how). The commands run at 100 Hz
stretched by one part in N (N commands): their phase against
kinematics_node's timer sweeps one full period over the run, so the wait
for the next control tick is sampled evenly, not stuck at one phase.

Measured, one part after the other in this run (the machine is shared:
compare the ratios):

1. hop: bare rclpy one-hop latency, BendVelocity at 100 Hz between two
   processes (bench/bare_nodes.py hop -> this process); from the wall time
   before publish() to the middleware's receive time.
2. pipeline at 100 Hz for S s (default 60), both nodes with ``stepping: event``
   (their default): latency from publish() to the receipt of the first
   rack_command reflecting the command and to the emulator's receipt of the
   first Sync Write of goals reflecting it; late / too late / lost with
   iRobot's thresholds; loop timing of both nodes (the stamps of rack_command,
   the emulator's receive times of the driver's feedback reads); CPU of each
   process (utime + stime from /proc over the same wall time), then again
   while holding without commands; bytes on the wire per driver cycle (the
   emulator's counters over its count of feedback reads). Then the same with
   ``stepping: timer``, and with kinematics_node's traffic alone in its place
   (bench/bare_nodes.py kinematics_io): the CPU floor of rclpy there.
3. the same at 100 Hz with the three processes SCHED_FIFO (shorter): what the
   scheduling of a shared 2-core machine costs; and at 500 Hz: loop timing.
4. CPU at 100 Hz with the other executor for both nodes, and of a bare
   100 Hz timer node with each executor.

Prints a summary and, with ``--json``, writes every number.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from bench import matching, stats
from catheter_common.discovery import apply_discovery_default
from catheter_common.qos import COMMAND_QOS
from catheter_driver.dxl_emulator import send_command
from catheter_driver.units import RackConverter, pitch_radius
from catheter_harness.observer import PrivateNode
from catheter_harness.processes import ProcessGroup
from catheter_kinematics import robot as robot_description
from catheter_kinematics.model import CatheterModel
from catheter_msgs.msg import BendVelocity

DOMAIN_ID = 96
REALTIME_PRIORITY = 50
SERVOS = 4
NAMES = [f'rack_{i + 1}' for i in range(SERVOS)]
# Chosen executors (by what bench_graph measured: docs/performance.md).
CHOSEN = {'kinematics_node': 'events', 'driver_node': 'events'}
# Both nodes' ``stepping`` (their default), and the design it is compared with in the same run.
CHOSEN_STEPPING, OTHER_STEPPING = 'event', 'timer'
BEND_RATE = 0.5          # rad/s per segment: about 7 um of rack per 10 ms, under the 1 mm/s limit
PINION_TEETH = 6         # fine goal ticks (2.3 um) so consecutive goals differ; timing unchanged
ZERO_TICKS = 2048        # the emulator's initial position: the calibrated straight pose
# Deep history for what the bench itself listens to: it must not drop what it measures.
LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

_CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


def process_cpu_seconds(pid):
    """utime + stime of a process, s (Linux /proc)."""
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS


def emit_results(results, json_path=None):
    """Add the load average now and write ``results`` as JSON to ``json_path`` (None: print it); 0."""
    results['load_after'] = os.getloadavg()
    text = json.dumps(results, indent=1, default=float)
    if json_path:
        Path(json_path).write_text(text)
    else:
        print(text)
    return 0


def cpu_mark(processes):
    """(monotonic s, {name: CPU s}) of ``processes`` now: the start of a CPU window."""
    return time.monotonic(), {name: process_cpu_seconds(p.pid) for name, p in processes.items()}


def cpu_since(mark, processes):
    """({name: share of one core} since ``mark`` (cpu_mark), the window's wall s)."""
    wall, before = mark
    after, now = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}, time.monotonic()
    return {name: stats.cpu_share(before[name], after[name], wall, now) for name in processes}, now - wall


class Recorder:
    """The bench-side node: publishes commands, records what comes back."""

    def __init__(self, domain_id, group):
        # The default executor: the middleware's receive times (MessageInfo) are what
        # the bench reads, and rclpy 7.1.6's EventsExecutor fails on such callbacks.
        # Its waits fail at once when a process of ``group`` dies.
        self.private = PrivateNode('bench_graph', domain_id=domain_id, graph=group)
        node = self.private.node
        self.node = node
        self.commands = node.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self.racks = []        # (tick stamp ns, publish ns, receive ns, positions)
        self.joint_states = []  # stamp ns
        self.hops = []         # (number, publish ns, receive ns)
        node.create_subscription(JointState, 'rack_command', self._on_rack, LISTEN_QOS)
        node.create_subscription(JointState, 'joint_states', self._on_joint_states, LISTEN_QOS)
        node.create_subscription(BendVelocity, 'bench_hop', self._on_hop, LISTEN_QOS)
        self.published = []    # (number, wall ns)
        self._number = None
        self._timer = None

    @staticmethod
    def _received(info):
        received = info.get('received_timestamp', 0) if isinstance(info, dict) else 0
        return received or time.time_ns()   # the middleware's time, else ours

    def _on_rack(self, message, info):
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        self.racks.append((stamp, info.get('source_timestamp', 0), self._received(info),
                           list(message.position)))

    def _on_joint_states(self, message, info):
        self.joint_states.append(message.header.stamp.sec * 1_000_000_000
                                 + message.header.stamp.nanosec)

    def _on_hop(self, message, info):
        sent = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        self.hops.append((int(message.insertion_rate), sent, self._received(info)))

    def start_commands(self, period, segments, count, zero_first=50):
        """Publish ``zero_first`` zero commands (the deadman press), then ``count`` coded ones."""
        self._number = -zero_first
        self._count = count
        self._segments = segments

        def publish():
            number = self._number
            if number >= self._count:
                return
            direction = matching.direction_of(number) if number >= 0 else None
            u, v = matching.bend_rates(direction, BEND_RATE, segments)
            message = BendVelocity(u_rate=u, v_rate=v)
            now = time.time_ns()
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
            self.commands.publish(message)
            if number >= 0:
                self.published.append((number, now))
            self._number += 1

        self._timer = self.node.create_timer(period, publish)

    def stop_commands(self):
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None

    def commands_done(self):
        return self._number is not None and self._number >= self._count

    def call(self, service_type, name, request, timeout=10.0):
        """Call a service of the graph; returns the response (raises on a timeout)."""
        return self.private.call(service_type, name, request, timeout=timeout)

    def wait_until(self, condition, timeout, what):
        return self.private.wait_until(condition, timeout, what)

    def spin_for(self, seconds):
        self.private.spin_for(seconds)

    def close(self):
        self.private.close()


def start_graph(group, directory, rate, executors, stepping, kinematics_io=False):
    """dxl_emulator, driver_node and kinematics_node at ``rate`` Hz, both nodes with
    ``stepping`` ('event' or 'timer'); returns their processes. ``kinematics_io``: in
    kinematics_node's place, its traffic without its work (bench/bare_nodes.py)."""
    link, control = str(directory / 'ttyDXL'), str(directory / 'ttyDXL.sock')
    calibration = str(directory / 'calibration.yaml')
    emulator = group.start('dxl_emulator', args=['--link', link, '--control', control],
                           name=f'dxl_emulator-{rate:g}', ready=(link, control))
    driver = group.start('driver_node', name=f'driver_node-{rate:g}',
                         args=['--executor', executors['driver_node']],
                         params={'port': link, 'calibration_file': calibration,
                                 'pinion_teeth': PINION_TEETH, 'control_rate': float(rate),
                                 'stepping': stepping})
    if kinematics_io:
        kinematics = group.start(sys.executable, name=f'kinematics_io-{rate:g}', args=[
            '-m', 'bench.bare_nodes', 'kinematics_io', '--rate', str(rate),
            '--executor', executors['kinematics_node']])
    else:
        kinematics = group.start('kinematics_node', name=f'kinematics_node-{rate:g}',
                                 args=['--executor', executors['kinematics_node']],
                                 params={'rate': float(rate), 'stepping': stepping})
    return {'dxl_emulator': emulator, 'driver_node': driver, 'kinematics_node': kinematics}, control


def start_profilers(processes, seconds, directory):
    """py-spy (optional: ``pip install py-spy``) on each node for ``seconds``; {name: (popen, file)}."""
    py_spy = Path(sys.executable).parent / 'py-spy'
    if not py_spy.exists():
        print('profile: py-spy is not installed (.venv/bin/python -m pip install py-spy==0.4.3)',
              flush=True)
        return {}
    profilers = {}
    for name in ('kinematics_node', 'driver_node'):
        output = directory / f'{name}.profile.txt'
        popen = subprocess.Popen([str(py_spy), 'record', '--pid', str(processes[name].pid),
                                  '--duration', str(max(1, int(seconds))), '--rate', '250',
                                  '--format', 'raw', '--nonblocking', '-o', str(output)],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        profilers[name] = (popen, output)
    return profilers


def finish_profilers(profilers):
    summaries = {}
    for name, (popen, output) in profilers.items():
        try:
            popen.wait(timeout=30)
            summaries[name] = stats.profile_summary(output.read_text().splitlines())
        except (subprocess.TimeoutExpired, OSError) as error:
            popen.kill()
            summaries[name] = {'error': str(error)}
    return summaries


def make_realtime(pid, priority=REALTIME_PRIORITY):
    """SCHED_FIFO for every thread of a process (root or CAP_SYS_NICE); False if refused."""
    try:
        for tid in os.listdir(f'/proc/{pid}/task'):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, ProcessLookupError, FileNotFoundError):
        return False
    return True


def run_pipeline(group, directory, rate, seconds, executors, domain_id, profile=False,
                 realtime=False, stepping='event', hold_seconds=0.0, kinematics_io=False):
    """One graph at ``rate`` Hz for ``seconds`` of commands; returns the raw measurements.

    ``realtime``: the three processes run SCHED_FIFO (set once they are up, on every
    thread they have then), as a lab PC dedicated to the handle could. ``hold_seconds``:
    then the CPU of each process for that long without commands (the racks holding).
    """
    processes, control = start_graph(group, directory, rate, executors, stepping, kinematics_io)
    recorder = Recorder(domain_id, group)
    try:
        recorder.wait_until(lambda: len(recorder.racks) > 20 and len(recorder.joint_states) > 20,
                            30.0, 'rack_command and joint_states')
        # the emulator starts straight (2048 ticks): that is the calibrated zero
        for service_type, name, request in ((Trigger, 'calibrate', Trigger.Request()),
                                            (SetBool, 'enable', SetBool.Request(data=True))):
            response = recorder.call(service_type, name, request)
            if not response.success:
                raise RuntimeError(f'{name}: {response.message}\n{group.report()}')
        if realtime and not all(make_realtime(p.pid) for p in processes.values()):
            realtime = None   # not allowed here
        period = 1.0 / rate
        count = int(round(seconds * rate))
        recorder.racks.clear()
        recorder.joint_states.clear()
        send_command(control, 'record on')
        goals, reads = [], []
        bytes_before = send_command(control, 'stats')
        offset_ns = time.time_ns() - time.monotonic_ns()
        moving = cpu_mark(processes)
        profilers = start_profilers(processes, seconds - 1.0, directory) if profile else {}
        # zeros first (the deadman press), then the coded commands, stretched by one part
        # in ``count``: their phase against the control timer sweeps one period over the run
        recorder.start_commands(period * (1.0 + 1.0 / count), 2, count)
        while not recorder.commands_done():
            recorder.spin_for(0.5)
            goals += send_command(control, 'goals')['goals']
            reads += send_command(control, 'reads')['reads']
            group.check_alive()
        recorder.spin_for(0.3)   # the last commands' effects
        cpu, wall = cpu_since(moving, processes)
        profiles = finish_profilers(profilers)
        goals += send_command(control, 'goals')['goals']
        reads += send_command(control, 'reads')['reads']
        bytes_after = send_command(control, 'stats')
        recorder.stop_commands()
        hold_cpu = {}
        if hold_seconds:
            recorder.spin_for(1.0)   # past the command timeout: holding
            holding = cpu_mark(processes)
            recorder.spin_for(hold_seconds)
            hold_cpu, _ = cpu_since(holding, processes)
    finally:
        recorder.close()
        group.close()
        group.processes.clear()
    wire = (bytes_after['rx_bytes'] - bytes_before['rx_bytes']
            + bytes_after['tx_bytes'] - bytes_before['tx_bytes'])
    return {'rate': rate, 'period': 1.0 / rate, 'published': recorder.published,
            'racks': recorder.racks, 'joint_states': recorder.joint_states, 'goals': goals,
            'reads': reads, 'cpu': cpu, 'hold_cpu': hold_cpu, 'wire_bytes': wire,
            'offset_ns': offset_ns,
            'wall': wall, 'profiles': profiles, 'realtime': realtime}


def goal_writes(goals, offset_ns):
    """Group the emulator's per-servo goal records into Sync Writes: (wall ns, ticks by ID)."""
    writes = {}
    for record in goals:
        writes.setdefault(record['time'], {})[record['id']] = record['goal']
    times = sorted(writes)
    complete = [t for t in times if len(writes[t]) == SERVOS]
    return (np.array([t * 1e9 + offset_ns for t in complete]),
            [[writes[t][i + 1] for i in range(SERVOS)] for t in complete])


def analyse_latency(raw):
    """Per-command latencies to rack_command and to the bus, with their classes."""
    period = raw['period']
    model = CatheterModel(robot_description.from_dict(dict(robot_description.DEFAULTS)))
    decoder = matching.DirectionDecoder(model)
    publish_ns = np.array([t for _, t in raw['published']], dtype=float)
    racks = raw['racks']
    rack_numbers, decoded, cosines = [], 0, []
    for j, (stamp, _, _, positions) in enumerate(racks):
        if j == 0:
            rack_numbers.append(-1)
            continue
        direction, cosine = decoder.decode(racks[j - 1][3], positions)
        cosines.append(cosine)
        rack_numbers.append(matching.command_in_force(direction, stamp, publish_ns))
        decoded += direction is not None
    received_ns = np.array([r[2] for r in racks], dtype=float)
    # the run ends 0.3 s after the last command: anything published later than
    # ``margin`` before the last rack_command is left out (none, unless the graph stalled)
    margin = 0.2e9
    to_rack, exact = matching.first_reflections(rack_numbers, received_ns, publish_ns)
    # the bus: goal writes matched to rack_commands by their ticks
    converter = RackConverter(pitch_radius(0.0005, PINION_TEETH), [1] * SERVOS,
                              [ZERO_TICKS] * SERVOS)
    rack_ticks = [converter.rack_to_ticks(np.clip(r[3], -0.03, 0.03)) for r in racks]
    goal_ns, goal_ticks = goal_writes(raw['goals'], raw['offset_ns'])
    # a goal can reach the bus before the bench receives the rack_command it writes (the
    # driver writes on arrival): what counts is that it was published before the goal
    rack_published_ns = np.array([r[1] or r[0] for r in racks], dtype=float)
    goal_numbers = matching.goal_commands(goal_ns, goal_ticks, rack_published_ns, rack_ticks,
                                          rack_numbers, window=0.1e9)
    to_bus, _ = matching.first_reflections(goal_numbers, goal_ns, publish_ns)
    numbers = np.array([n for n, _ in raw['published']])
    moving = matching.timed(numbers)
    tail = publish_ns > (received_ns[-1] if received_ns.size else 0) - margin
    measured = moving & ~tail        # the commands that count
    counted = measured & np.isfinite(to_rack)
    to_rack_s, to_bus_s = to_rack * 1e-9, to_bus * 1e-9
    tick_to_publish = [(r[1] - r[0]) * 1e-9 for r in racks if r[1]]
    return {
        'commands': int(publish_ns.size), 'timed_commands': int(measured.sum()),
        'counted': int(counted.sum()),
        'superseded': int(np.sum(counted & ~exact)),
        'rack_commands': len(racks), 'rack_commands_decoded': int(decoded),
        'goal_writes': int(len(goal_ns)), 'goal_writes_matched': int(np.sum(goal_numbers >= 0)),
        'to_rack_command': {**stats.percentiles(to_rack_s[counted]),
                            **stats.classify_latencies(to_rack_s[counted], period,
                                                       lost=int(np.sum(measured & ~counted)))},
        'to_bus': {**stats.percentiles(to_bus_s[measured]),
                   **stats.classify_latencies(to_bus_s[measured], period)},
        'tick_to_rack_publish': stats.percentiles(tick_to_publish),
    }


def analyse_hop(hops, period):
    numbers = np.array([h[0] for h in hops])
    latency = np.array([(h[2] - h[1]) * 1e-9 for h in hops])
    expected = int(numbers.max() - numbers.min() + 1) if numbers.size else 0
    lost = expected - len(set(numbers.tolist()))
    # the publisher is a bare rclpy 100 Hz timer: its stamps give the baseline timer jitter
    stamps = np.sort(np.array([h[1] for h in hops], dtype=float)) * 1e-9
    return {**stats.percentiles(latency), **stats.classify_latencies(latency, period, lost),
            'publisher_timer': stats.period_jitter(stamps, period)}


def run_hop(group, seconds, domain_id, executor='single'):
    recorder = Recorder(domain_id, group)
    try:
        group.start(sys.executable, args=['-m', 'bench.bare_nodes', 'hop', '--executor', executor],
                    name='bare_hop')
        recorder.wait_until(lambda: len(recorder.hops) > 20, 30.0, 'bench_hop')
        recorder.hops.clear()
        recorder.spin_for(seconds)
    finally:
        recorder.close()
        group.close()
        group.processes.clear()
    return analyse_hop(recorder.hops, 0.01)


def run_bare_timer(group, seconds, executor):
    process = group.start(sys.executable, args=['-m', 'bench.bare_nodes', 'timer', '--executor', executor],
                          name=f'bare_timer-{executor}')
    timed = {'bare_timer': process}
    try:
        time.sleep(2.0)   # start-up (imports, discovery) is not the steady state
        mark = cpu_mark(timed)
        time.sleep(seconds)
        shares, _ = cpu_since(mark, timed)
    finally:
        group.close()
        group.processes.clear()
    return shares['bare_timer']


def loop_timing(raw):
    """Timer periods: kinematics_node's from the stamps of rack_command (taken as the tick
    starts; with event stepping, the steps of commands are ticks too), driver_node's bus
    cycle from the arrival of its feedback reads at the emulator (the first packet of a
    cycle; joint_states is stamped after the slow loop's status reads too)."""
    period = raw['period']
    return {'kinematics_node': stats.period_jitter(np.array([r[0] for r in raw['racks']]) * 1e-9,
                                                   period),
            'driver_node': stats.period_jitter(np.array(raw['reads'], dtype=float), period),
            'driver_node_joint_states': stats.period_jitter(np.array(raw['joint_states']) * 1e-9,
                                                            period)}


def bus_bytes(raw):
    cycles = len(raw['reads'])   # one feedback read per cycle
    per_cycle = raw['wire_bytes'] / cycles if cycles else math.nan
    minimum = stats.cycle_minimum_bytes(SERVOS)
    return {'cycles': cycles, 'bytes_per_cycle': per_cycle, 'minimum': minimum,
            'ratio': per_cycle / minimum,
            'expected_with_status': stats.expected_bytes_per_cycle(SERVOS, raw['rate'], 2.0)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='short runs (about a minute in all)')
    parser.add_argument('--seconds', type=float, help='pipeline at 100 Hz, s (default 60, quick 20)')
    parser.add_argument('--json', help='write the results to this file')
    parser.add_argument('--domain-id', type=int, default=DOMAIN_ID)
    parser.add_argument('--profile', action='store_true',
                        help='py-spy the nodes during the 100 Hz run (py-spy is optional)')
    args = parser.parse_args(argv)
    seconds = args.seconds or (20.0 if args.quick else 60.0)
    short = 5.0 if args.quick else 10.0
    other = {name: 'single' if kind == 'events' else 'events' for name, kind in CHOSEN.items()}
    # this machine only, the bench's own node as the graph's (loopback UDP, no shared memory)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    apply_discovery_default()
    results = {'load_before': os.getloadavg(), 'chosen_executors': CHOSEN,
               'chosen_stepping': CHOSEN_STEPPING}
    with tempfile.TemporaryDirectory(prefix='bench_graph-') as tmp:
        directory = Path(tmp)
        group = ProcessGroup(args.domain_id, directory)
        print(f'hop: bare rclpy BendVelocity at 100 Hz, {short * 2:g} s', flush=True)
        results['hop'] = run_hop(group, short * 2, args.domain_id)
        print(f'pipeline at 100 Hz, {seconds:g} s of commands, then {short:g} s holding, '
              f'stepping {CHOSEN_STEPPING}, executors {CHOSEN}', flush=True)
        main_run = run_pipeline(group, directory, 100.0, seconds, CHOSEN, args.domain_id,
                                profile=args.profile, stepping=CHOSEN_STEPPING, hold_seconds=short)
        if main_run['profiles']:
            results['profiles'] = main_run['profiles']
        results['latency'] = analyse_latency(main_run)
        results['loop_100'] = loop_timing(main_run)
        results['cpu_100'] = {'chosen': main_run['cpu'], 'holding': main_run['hold_cpu']}
        results['bus_100'] = bus_bytes(main_run)
        print(f'pipeline at 100 Hz, the same with stepping {OTHER_STEPPING}', flush=True)
        timer_run = run_pipeline(group, directory, 100.0, seconds, CHOSEN, args.domain_id,
                                 stepping=OTHER_STEPPING, hold_seconds=short)
        results['other_stepping'] = {
            'stepping': OTHER_STEPPING, 'latency': analyse_latency(timer_run),
            'loop_100': loop_timing(timer_run), 'cpu_100': timer_run['cpu'],
            'cpu_holding': timer_run['hold_cpu'], 'bus_100': bus_bytes(timer_run)}
        print(f"pipeline at 100 Hz with kinematics_node's traffic alone (bare_nodes.py "
              f'kinematics_io), {short:g} s, then {short:g} s holding', flush=True)
        io_run = run_pipeline(group, directory, 100.0, short, CHOSEN, args.domain_id,
                              hold_seconds=short, kinematics_io=True)
        results['kinematics_io_cpu'] = {'moving': io_run['cpu']['kinematics_node'],
                                        'holding': io_run['hold_cpu']['kinematics_node']}
        print(f'pipeline at 100 Hz, SCHED_FIFO, {short * 2:g} s', flush=True)
        realtime_run = run_pipeline(group, directory, 100.0, short * 2, CHOSEN, args.domain_id,
                                    realtime=True)
        results['realtime'] = {'applied': realtime_run['realtime'],
                               'latency': analyse_latency(realtime_run),
                               'loop_100': loop_timing(realtime_run), 'cpu': realtime_run['cpu']}
        print(f'pipeline at 500 Hz, {short:g} s', flush=True)
        fast_run = run_pipeline(group, directory, 500.0, short, CHOSEN, args.domain_id)
        results['loop_500'] = loop_timing(fast_run)
        results['cpu_500'] = fast_run['cpu']
        cpu_seconds = seconds if not args.quick else short * 2
        print(f'pipeline at 100 Hz with executors {other}, {cpu_seconds:g} s', flush=True)
        other_run = run_pipeline(group, directory, 100.0, cpu_seconds, other, args.domain_id)
        results['cpu_100']['other'] = other_run['cpu']
        results['cpu_100']['other_loop'] = loop_timing(other_run)
        results['executors'] = {'chosen': CHOSEN, 'other': other}
        bare_seconds = short * 2
        print(f'bare 100 Hz timer node, {bare_seconds:g} s per executor', flush=True)
        results['bare_timer_cpu'] = {kind: run_bare_timer(group, bare_seconds, kind)
                                     for kind in ('single', 'events')}
    return emit_results(results, args.json)


if __name__ == '__main__':
    sys.exit(main())
