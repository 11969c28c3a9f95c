#!/usr/bin/env python3
"""Soak run: memory and loop timing of the whole graph over time (``make soak``).

    .venv/bin/python -m bench.soak [--minutes 30] [--domain-id 98] [--rate 100] [--out FILE]

The graph is the lab's, every node a process of its own, on the servo
emulator: joystick_node reading a fake pad (a FIFO this program writes
js_event records into), kinematics_node, driver_node (calibrated and enabled
through its services, as a user does at a real handle) and dxl_emulator (four
XL330 on a pty, through dynamixel-sdk). The operator moves both sticks in a
slow circle in bend mode with the deadman held, and releases and presses the
deadman again every HOLD_SECONDS, so the deadman path runs too. The circle's
phase stands still while the deadman is released, so the bend stays on one
circle well inside the bend limits for as long as the soak runs.

Every SAMPLE_SECONDS it samples each process's RSS (/proc/PID/status VmRSS)
and CPU (utime + stime from /proc/PID/stat over the interval), and the loop
timing of the interval: kinematics_node's from the stamps of rack_command
(taken as its ticks start), driver_node's from the emulator's receive times
of its feedback reads, the first packet of each bus cycle (``record on`` /
``reads`` on the emulator's control socket, as bench_graph.py does): p50 and p99 of
|period - nominal| / nominal and the share of missed ticks (a period longer
than 1.5 nominal). One line per sample; at the end a summary (growth of RSS
after the first minute, its least-squares slope, CPU share, the missed-tick
rate of the first and the last third and their difference) beside the goals:
no process grows more than 5 MB over 30 min after the first minute, no drift
of the missed-tick rate. Nothing is asserted: it exits 0 when it ran to the
end, whatever the figures. Everything goes to ``build/soak/results.json``,
the node logs to ``build/soak/logs/``.

The graph runs in a ROS domain of its own (default 98; a domain a test run
holds through the tests' lock files is skipped) with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Every process is stopped at the
end, on Ctrl-C and on SIGTERM: SIGINT first, upstream first (the driver's
safe state on exit still has its servos), SIGKILL after a grace period.
"""

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from bench import soak_stats
from bench.bench_graph import process_cpu_seconds
from bench.run_all import machine
from catheter_driver.dxl_emulator import send_command
from catheter_harness.domains import hold_domain
from catheter_harness.observer import PrivateNode
from catheter_harness.processes import ProcessGroup
from catheter_teleop.fake_pad import AXIS_FULL, FakePad

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DOMAIN = 98          # bench_graph.py runs in 96
SAMPLE_SECONDS = 10.0        # s between samples
WARMUP_SECONDS = 60.0        # s: start-up effects (imports, caches, discovery) end here
GOAL_MINUTES = 30.0          # the memory goal's span: 5 MB over 30 min after the first minute
GOAL_GROWTH_MB = 5.0         # MB (10^6 B)
START_TIMEOUT = 30.0         # s for the emulator, the driver's services, the first rack_command
DRIVER_SILENT = 2.0          # s without a goal write while enabled: the driver is in fault
# s, the emulated servos' Bus Watchdog: a driver starved on a shared machine must not trip
# the 0.1 s default, a fault that is no part of a soak (the demo uses the same)
WATCHDOG_TIMEOUT = 0.5
# The operator (xbox mapping, kernel units on the pad)
DEADMAN = 4                  # LB
LEFT_STICK, RIGHT_STICK = (0, 1), (3, 4)     # segment 1, segment 2 in bend mode
STICK_RADIUS = 0.7           # of full deflection: 0.66 after the 0.12 deadzone, 0.058 rad/s
CIRCLE_SECONDS = 20.0        # s per circle of the sticks: bend circles of 0.18 rad radius
HOLD_SECONDS = 17.0          # s with the deadman held, then ...
RELEASE_SECONDS = 1.5        # s released; 17 s is not a multiple of the circle: releases
                             # fall at every phase, so what each press loses evens out
ARMING_SECONDS = 0.3         # s after a press before the circle moves on (the teleop's press takes a
                             # command timeout, 0.2 s, and a catheter_state: catheter_common.arming)
PAD_PERIOD = 0.05            # s between stick updates (20 Hz, as a slow hand)
LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
NODES = ('joystick_node', 'kinematics_node', 'driver_node', 'dxl_emulator')   # stop order
LOOPS = ('kinematics_node', 'driver_node')
SHORT = {'joystick_node': 'joy', 'kinematics_node': 'kin', 'driver_node': 'drv',
         'dxl_emulator': 'emu', 'soak': 'soak'}


def process_rss_mb(pid):
    """Resident set size of a process, MB (VmRSS of /proc/PID/status, kB of 1024 B)."""
    with open(f'/proc/{pid}/status') as stream:
        for line in stream:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024 / 1e6
    return math.nan   # a zombie has no VmRSS


class Operator:
    """The hand on the fake pad: a slow circle on both sticks, the deadman held, released
    for RELEASE_SECONDS every HOLD_SECONDS."""

    def __init__(self, pad):
        self.pad = pad
        self.held = False
        self.phase = 0.0          # rad of the circle, advanced only while moving
        self.presses = 0
        self._pressed_at = None   # monotonic s of the last press
        self._cycle_start = None
        self._last = None         # monotonic s of the last update
        self._axes = {}

    def update(self, now):
        """Write what the hand does at ``now`` (monotonic s)."""
        if self._cycle_start is None:
            self._cycle_start = now
        in_cycle = (now - self._cycle_start) % (HOLD_SECONDS + RELEASE_SECONDS)
        hold = in_cycle < HOLD_SECONDS
        if hold != self.held:
            self.held = hold
            self.pad.button(DEADMAN, hold)
            if hold:
                self.presses += 1
                self._pressed_at = now
        if self._last is not None and self.held and now - self._pressed_at >= ARMING_SECONDS:
            self.phase += 2.0 * math.pi * (now - self._last) / CIRCLE_SECONDS
        self._last = now
        deflection = STICK_RADIUS * AXIS_FULL
        # the right stick turns the other way: the two segments' bends are not one motion
        self._stick(LEFT_STICK, deflection * math.cos(self.phase), deflection * math.sin(self.phase))
        self._stick(RIGHT_STICK, deflection * math.cos(self.phase), -deflection * math.sin(self.phase))

    def _stick(self, axes, x, y):
        for axis, value in zip(axes, (int(round(x)), int(round(y)))):
            if self._axes.get(axis) != value:
                self._axes[axis] = value
                self.pad.axis(axis, value)

    def release(self):
        if self.held:
            self.pad.button(DEADMAN, False)
            self.held = False


class SoakNode:
    """The soak's own node: rack_command's stamps and positions, the driver's services."""

    def __init__(self, domain_id, group):
        self.private = PrivateNode('soak', domain_id=domain_id, graph=group)
        self.stamps = []       # s, rack_command header stamps of the interval
        self.rack_extent = 0.0   # m, largest |rack| commanded in the interval
        self.private.node.create_subscription(JointState, 'rack_command', self._on_rack,
                                              LISTEN_QOS)

    def _on_rack(self, message):
        self.stamps.append(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9)
        if message.position:
            self.rack_extent = max(self.rack_extent, max(abs(p) for p in message.position))

    def take(self):
        """The interval's stamps and rack extent (then forgotten)."""
        stamps, extent = self.stamps, self.rack_extent
        self.stamps, self.rack_extent = [], 0.0
        return stamps, extent

    def enable_handle(self):
        """What a user does at a real handle: calibrate at the straight pose, then enable."""
        for service_type, name, request in ((Trigger, 'calibrate', Trigger.Request()),
                                            (SetBool, 'enable', SetBool.Request(data=True))):
            response = self.private.call(service_type, name, request, timeout=START_TIMEOUT)
            if not response.success:
                raise RuntimeError(f'driver_node {name}: {response.message}')

    def recover(self):
        """clear_fault and enable, as a user would; returns the messages."""
        answers = []
        for service_type, name, request in ((Trigger, 'clear_fault', Trigger.Request()),
                                            (SetBool, 'enable', SetBool.Request(data=True))):
            try:
                answers.append(f'{name}: {self.private.call(service_type, name, request).message}')
            except AssertionError as error:   # no answer within the bound
                answers.append(f'{name}: {str(error).splitlines()[0]}')
        return answers

    def spin_for(self, seconds):
        self.private.spin_for(seconds)

    def close(self):
        self.private.close()


def start_graph(group, directory, rate, pad):
    """dxl_emulator, driver_node, kinematics_node and joystick_node; returns (processes, control)."""
    link, control = str(directory / 'ttyDXL'), str(directory / 'ttyDXL.sock')
    processes = {'dxl_emulator': group.start('dxl_emulator', name='dxl_emulator', ready=(link, control),
                                             args=['--link', link, '--control', control])}
    processes['driver_node'] = group.start('driver_node', name='driver_node', params={
        'port': link, 'calibration_file': str(directory / 'calibration.yaml'),
        'control_rate': float(rate), 'watchdog_timeout': WATCHDOG_TIMEOUT})
    processes['kinematics_node'] = group.start('kinematics_node', name='kinematics_node',
                                               params={'rate': float(rate)})
    processes['joystick_node'] = group.start('joystick_node', name='joystick_node', params={
        'device': pad.path, 'initial_mode': 'bend'})
    return processes, control


def stop_graph(group, processes):
    """Stop every process, upstream first, SIGINT then SIGKILL after the grace period;
    returns their exit codes (0: a clean stop)."""
    codes = {name: group.stop(processes[name]) for name in NODES if name in processes}
    group.close()   # anything else (none), and the reaping
    return codes


class Sampler:
    """RSS, CPU and loop timing per interval; the samples of the run."""

    def __init__(self, pids, rate, started):
        self.pids = pids           # {name: pid}, this process as 'soak'
        self.nominal = 1.0 / rate  # s
        self.started = started
        self.samples = []
        self._cpu = {name: process_cpu_seconds(pid) for name, pid in pids.items()}
        self._wall = started
        self._last_tick = {name: None for name in LOOPS}   # the previous interval's last tick

    def _timing(self, name, times):
        times = sorted(times)
        if self._last_tick[name] is not None:
            times = [self._last_tick[name], *times]   # the period across the boundary counts
        if times:
            self._last_tick[name] = times[-1]
        return soak_stats.interval_timing(times, self.nominal)

    def sample(self, now, rack_stamps, read_times, extra):
        cpu = {name: process_cpu_seconds(pid) for name, pid in self.pids.items()}
        wall = now - self._wall
        sample = {
            't': now - self.started,
            'load': os.getloadavg()[0],
            'rss_mb': {name: process_rss_mb(pid) for name, pid in self.pids.items()},
            'cpu': {name: (cpu[name] - self._cpu[name]) / wall for name in self.pids},
            'cpu_seconds': cpu,
            'loops': {'kinematics_node': self._timing('kinematics_node', rack_stamps),
                      'driver_node': self._timing('driver_node', read_times)},
            **extra}
        self._cpu, self._wall = cpu, now
        self.samples.append(sample)
        return sample


def _pct(value, digits=1):
    return _num(None if value is None else value * 100, digits)


def _num(value, digits=1):
    if value is None or not math.isfinite(value):
        return '-'
    text = f'{value:.{digits}f}'
    return text[1:] if text.startswith('-') and not text.strip('-0.') else text   # no '-0.00'


def sample_header(names):
    """Two header lines over sample_line's columns."""
    loops = '  '.join(f'{n:>20}' for n in LOOPS)
    rss, cpu = f'{"RSS MB":>{6 * len(names)}}', f'{"CPU % of a core":>{5 * len(names)}}'
    top = f'{"":>6}  {loops}  {rss}  {cpu}  {"rack":>6}  {"deadman":>7}  {"load":>4}'
    bottom = (f'{"t s":>6}  ' + '  '.join(f'{"p50%":>6}{"p99%":>7}{"miss%":>7}' for _ in LOOPS)
              + '  ' + ''.join(f'{SHORT[n]:>6}' for n in names)
              + '  ' + ''.join(f'{SHORT[n]:>5}' for n in names)
              + f'  {"max um":>6}  {"presses":>7}')
    return f'{top}\n{bottom}'


def sample_line(sample, names):
    loops = '  '.join(f"{_pct(sample['loops'][n]['p50']):>6}{_pct(sample['loops'][n]['p99']):>7}"
                      f"{_pct(sample['loops'][n]['missed_share'], 2):>7}" for n in LOOPS)
    rss = ''.join(f"{_num(sample['rss_mb'][n]):>6}" for n in names)
    cpu = ''.join(f"{_pct(sample['cpu'][n], 0):>5}" for n in names)
    faults = f"  driver recovered {sample['recoveries']}x" if sample['recoveries'] else ''
    return (f"{sample['t']:>6.0f}  {loops}  {rss}  {cpu}  {sample['rack_extent'] * 1e6:>6.0f}"
            f"  {sample['presses']:>7}  {sample['load']:>4.2f}{faults}")


def summarise(samples, names, minutes):
    """The figures of the run beside the goals."""
    times = [s['t'] for s in samples]
    warmup = WARMUP_SECONDS
    memory, cpu, loops = {}, {}, {}
    for name in names:
        rss = [s['rss_mb'][name] for s in samples]
        _, kept = soak_stats.after_warmup(times, rss, warmup)
        per_10 = soak_stats.slope_per_10_minutes(times, rss, warmup)
        projected = per_10 * (GOAL_MINUTES - warmup / 60.0) / 10.0
        memory[name] = {'after_warmup_mb': float(kept[0]) if kept.size else math.nan,
                        'end_mb': float(kept[-1]) if kept.size else math.nan,
                        'growth_mb': soak_stats.growth_after_warmup(times, rss, warmup),
                        'slope_mb_per_10_min': per_10,
                        'projected_growth_mb_over_goal_span': projected,
                        'goal_met': (bool(projected <= GOAL_GROWTH_MB)
                                     if name in NODES and math.isfinite(projected) else None)}
        cpu[name] = soak_stats.cpu_share_after_warmup(
            times, [s['cpu_seconds'][name] for s in samples], warmup)
    for name in LOOPS:
        entries = [s['loops'][name] for s in samples]
        drift = soak_stats.missed_drift(times, [e['missed'] for e in entries],
                                        [e['periods'] for e in entries], warmup)
        drift['no_drift'] = soak_stats.within_noise(drift['drift'], drift['noise'])
        kept = [e for t, e in zip(times, entries) if t >= warmup]
        # a shared machine: a drift that follows the load is the neighbours', not ours
        load = [s['load'] for s in samples if s['t'] >= warmup]
        first, last = soak_stats.thirds(len(load))
        drift['load_first'] = float(np.mean(load[first])) if load[first] else math.nan
        drift['load_last'] = float(np.mean(load[last])) if load[last] else math.nan
        drift['overall'] = soak_stats.missed_rate([e['missed'] for e in kept],
                                                  [e['periods'] for e in kept])
        loops[name] = drift
    return {'minutes': minutes, 'warmup_s': warmup, 'memory': memory, 'cpu_share': cpu,
            'loops': loops,
            'goals': {'memory': f'no process grows more than {GOAL_GROWTH_MB:g} MB over '
                                f'{GOAL_MINUTES:g} min after the first minute (least-squares '
                                'slope after the warm-up, projected over that span)',
                      'loops': 'no drift: last third - first third of the missed-tick rate '
                               'within 2 standard errors'}}


def _yes(value):
    return '-' if value is None else ('yes' if value else 'NO')


def print_summary(summary, names):
    span = GOAL_MINUTES - summary['warmup_s'] / 60.0
    print(f"\nmemory: RSS after the warm-up ({summary['warmup_s']:g} s), MB")
    print(f"{'process':<16}{'at 1 min':>9}{'end':>8}{'growth':>8}{'MB/10 min':>11}"
          f"{f'over {span:g} min':>13}  goal")
    for name in names:
        m = summary['memory'][name]
        print(f"{name:<16}{_num(m['after_warmup_mb']):>9}{_num(m['end_mb']):>8}"
              f"{_num(m['growth_mb'], 2):>8}{_num(m['slope_mb_per_10_min'], 2):>11}"
              f"{_num(m['projected_growth_mb_over_goal_span'], 2):>13}  "
              + (f"<= {GOAL_GROWTH_MB:g} MB: {_yes(m['goal_met'])}" if name in NODES
                 else '(this program: not judged)'))
    print('\nCPU after the warm-up, share of one core: ' + ', '.join(
        f"{name} {_pct(summary['cpu_share'][name])} %" for name in names))
    print('\nmissed ticks (period > 1.5 nominal), after the warm-up, by thirds')
    print(f"{'loop':<16}{'all':>8}{'first':>8}{'last':>8}{'drift':>9}{'+-1 se':>9}  goal")
    for name in LOOPS:
        d = summary['loops'][name]
        print(f"{name:<16}{_pct(d['overall'], 2):>7}%{_pct(d['first'], 2):>7}%"
              f"{_pct(d['last'], 2):>7}%{_pct(d['drift'], 2):>8}%{_pct(d['noise'], 2):>8}%"
              f"  no drift (|drift| <= 2 se): {_yes(d['no_drift'])}")
    d = summary['loops'][LOOPS[0]]
    print(f"load average over the first and the last third: {_num(d['load_first'], 2)} and "
          f"{_num(d['load_last'], 2)} (a drift that follows the load is the machine's)")


def run(args, domain_id, out_dir):
    log_dir = out_dir / 'logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    group = ProcessGroup(domain_id, log_dir)
    processes, node, pad, operator, sampler = {}, None, None, None, None
    events = []                     # (t s, text): what happened besides the samples
    ending = 'completed'            # or 'interrupted', or 'failed'
    with tempfile.TemporaryDirectory(prefix='soak-') as tmp:
        directory = Path(tmp)
        try:
            node = SoakNode(domain_id, group)
            _own_signals()          # after rclpy.init: Ctrl-C and SIGTERM end the run in order
            pad = FakePad(directory / 'js0')
            pad.plug(init_axes={2: -AXIS_FULL, 5: -AXIS_FULL})   # triggers at rest
            processes, control = start_graph(group, directory, args.rate, pad)
            node.private.wait_until(lambda: len(node.stamps) > 20, START_TIMEOUT,
                                    'rack_command from kinematics_node')
            node.enable_handle()
            send_command(control, 'record on')
            send_command(control, 'goals')        # forget what enabling wrote
            send_command(control, 'reads')
            operator = Operator(pad)
            pids = {name: p.pid for name, p in processes.items()}
            pids['soak'] = os.getpid()
            names = [*NODES, 'soak']
            print(f'soak: {args.minutes:g} min in ROS domain {domain_id}, kinematics_node and '
                  f'driver_node at {args.rate:g} Hz, a sample every {SAMPLE_SECONDS:g} s; '
                  f'warm-up {WARMUP_SECONDS:g} s; logs in {log_dir}', flush=True)
            print(sample_header(names), flush=True)
            node.take()
            started = time.monotonic()
            sampler = Sampler(pids, args.rate, started)
            duration = args.minutes * 60.0
            next_sample, next_pad, next_drain = started + SAMPLE_SECONDS, started, started
            read_times, last_goal, recoveries, presses_before = [], started, 0, 0
            while True:
                now = time.monotonic()
                if now >= next_pad:
                    operator.update(now)
                    next_pad = max(next_pad + PAD_PERIOD, now)   # a stall: no catching up
                if now >= next_drain:
                    read_times += send_command(control, 'reads')['reads']
                    if send_command(control, 'goals')['goals']:   # written at least every cycle
                        last_goal = now
                    elif now - last_goal > DRIVER_SILENT:
                        answers = node.recover()
                        recoveries += 1
                        last_goal = time.monotonic()
                        events.append((now - started, 'driver silent: ' + '; '.join(answers)))
                    next_drain = max(next_drain + 1.0, now)
                if now >= next_sample:
                    stamps, extent = node.take()
                    sample = sampler.sample(now, stamps, read_times, {
                        'rack_extent': extent, 'presses': operator.presses - presses_before,
                        'recoveries': recoveries})
                    read_times, recoveries, presses_before = [], 0, operator.presses
                    print(sample_line(sample, names), flush=True)
                    next_sample += SAMPLE_SECONDS
                    if sample['t'] >= duration - 1e-6:
                        break
                group.check_alive()
                node.spin_for(max(0.0, min(next_pad, next_drain, next_sample) - time.monotonic()))
        except KeyboardInterrupt:
            ending = 'interrupted'
            print('\nsoak: interrupted; stopping the graph', flush=True)
        except (AssertionError, RuntimeError, OSError) as error:
            # a process died, a wait timed out, the emulator's control socket did not answer
            ending = 'failed'
            # the processes' output is in the logs and was printed once
            events.append((time.monotonic() - started if sampler else 0.0,
                           str(error).splitlines()[0]))
            print(f'\nsoak failed: {error}', file=sys.stderr, flush=True)
        finally:
            signal.signal(signal.SIGINT, signal.SIG_IGN)   # the stop itself is bounded
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            if operator is not None:
                operator.release()
            if node is not None:
                try:
                    node.close()
                except Exception as error:   # interrupted mid-spin: the processes matter more
                    print(f'soak: closing its node: {error}', file=sys.stderr)
            exit_codes = stop_graph(group, processes)
            if pad is not None:
                pad.unplug()
    return (sampler.samples if sampler else []), events, ending, exit_codes


def _raise_interrupt(_signum, _frame):
    raise KeyboardInterrupt


def _own_signals():
    """SIGINT and SIGTERM raise KeyboardInterrupt here (rclpy.init installed its own)."""
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=30.0, help='length of the run (default 30)')
    parser.add_argument('--domain-id', type=int, default=DEFAULT_DOMAIN,
                        help=f'ROS domain of the graph (default {DEFAULT_DOMAIN}; the next free '
                             'one if a test run holds it)')
    parser.add_argument('--rate', type=float, default=100.0,
                        help="kinematics_node's and driver_node's rate, Hz (default 100)")
    parser.add_argument('--out', type=Path, default=ROOT / 'build' / 'soak' / 'results.json',
                        help='results file; the node logs go to logs/ beside it '
                             '(default build/soak/results.json)')
    args = parser.parse_args(argv)
    if args.minutes <= 0:
        parser.error('--minutes must be positive')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    signal.signal(signal.SIGTERM, _raise_interrupt)
    domain_id, lock = hold_domain(args.domain_id)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    started = time.time()
    try:
        samples, events, ending, exit_codes = run(args, domain_id, args.out.parent)
    finally:
        lock.close()
    names = [*NODES, 'soak']
    results = {'command': 'python -m bench.soak ' + ' '.join(sys.argv[1:] if argv is None else argv),
               'machine': machine(), 'domain_id': domain_id, 'rate_hz': args.rate,
               'started': time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(started)),
               'load_before': load_before, 'load_after': os.getloadavg(),
               'ending': ending, 'exit_codes': exit_codes, 'events': events,
               'samples': samples}
    if samples:
        results['summary'] = summarise(samples, names, args.minutes)
        print(f"\nsoak: {samples[-1]['t']:.0f} s, {len(samples)} samples; load average "
              f"{load_before[0]:.2f} before, {results['load_after'][0]:.2f} after"
              f"{'' if ending == 'completed' else '; ' + ending}")
        if samples[-1]['t'] >= WARMUP_SECONDS:
            print_summary(results['summary'], names)
        else:
            print(f'no summary: no sample after the warm-up ({WARMUP_SECONDS:g} s)')
    for when, text in events:
        print(f'at {when:.0f} s: {text}')
    print('\nstopped (SIGINT, upstream first), exit codes: '
          + ', '.join(f'{name} {code}' for name, code in exit_codes.items()))
    args.out.write_text(json.dumps(results, indent=1, default=float))
    print(f'\nresults: {args.out}')
    return {'completed': 0, 'interrupted': 130}.get(ending, 1)


if __name__ == '__main__':
    sys.exit(main())
