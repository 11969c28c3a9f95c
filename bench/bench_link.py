#!/usr/bin/env python3
"""What the operator link costs: command -> rack_command through link_node against plain DDS.

    .venv/bin/python -m bench.bench_link [--quick] [--count N] [--json FILE]

Two "hosts" on this machine: two network namespaces joined by a veth pair
(tests/reliability/netns.py TwoHosts; needs root: without, it says why and writes
a JSON saying skipped). The robot namespace runs bench_graph.py's graph
(dxl_emulator, driver_node, kinematics_node, the same parameters and executors)
and a recorder of rack_command; the operator namespace runs a sender of
bench_graph.py's coded bend_velocity commands at 100 Hz (bench/link_ends.py).
The same sender, with the same number of commands, then runs twice in this run:

1. link: a link_node in each namespace (role robot listening on the veth, role
   operator connecting; mutual TLS with a throwaway site of certificates), DDS on
   loopback only in each namespace (the stack's default), so only the link crosses;
2. dds: no link_node, plain DDS between the namespaces as the two-host tests
   configure it (discovery SUBNET with the peer in ROS_STATIC_PEERS, UDP only:
   tests/reliability/netns.py dds_environment).

Each command's latency runs from the sender's wall time just before publish() to
the middleware's receive time, at the recorder, of the first rack_command that
reflects it (bench/matching.py, as in bench_graph.py); the link's added latency is
the difference of the two runs' p50 and p99. link_node's CPU on each side (utime +
stime from /proc over the window, share of one core) while the commands stream
(moving) and then for a while with nothing sent (holding: only the heartbeats and
the state relayed robot -> operator). Beside them, from the link run: each side's
heartbeat losses (its log) and the robot link's commands dropped stale or while the
operator was lost (its diagnostic). The machine is shared: compare the two runs.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from bench import stats
from bench.bench_graph import CHOSEN, CHOSEN_STEPPING, PINION_TEETH, analyse_latency, cpu_mark, cpu_since, \
    emit_results
from bench.link_ends import ZERO_FIRST
from catheter_harness.domains import hold_domain
from catheter_harness.processes import ProcessGroup
from tests.link.linked import link_params, make_test_site
from tests.reliability.netns import OPERATOR_ADDRESS, ROBOT_ADDRESS, TwoHosts, cannot_create_namespaces, \
    dds_environment

PREFERRED_DOMAIN = 95   # the namespaces keep it off the machine's own network anyway
RATE = 100.0
PORT = 7447
ENDPOINT = f'tls/{ROBOT_ADDRESS}:{PORT}'
START_TIMEOUT = 60.0    # s for a run's graph to be up and the sender's zeros to reach kinematics_node
SETTLE = 0.3            # s after the last command: its effect on rack_command
PAST_TIMEOUT = 1.0      # s after the commands before holding is measured: past the command timeout
PAUSE = 1.5             # s the sender pauses before its commands (the link run: two of the link's reports)
VARIANTS = ('link', 'dds')
LOSS_LINE = ' lost: no heartbeat'   # link_node's log line when the peer's heartbeat stops (1.5 periods)


def _status(path):
    """What the recorder said so far (bench/link_ends.py record): its STATUS lines."""
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.endswith(']')]
    except FileNotFoundError:
        return []


def _link_counts(path):
    """The robot link_node's command counts in each of its diagnostics the recorder saw so far."""
    return [line[1] for line in _status(path) if line[0] == 'link']


def _ready(path):
    """True once the graph is calibrated, enabled and armed by the sender's zeros; raises on a refusal."""
    said = _status(path)
    for line in said:
        if line[0] == 'refused':
            raise RuntimeError(f'{line[1]}: {line[2]}')
    return {'enabled', 'armed'} <= {line[0] for line in said}


def start_robot(group, hosts, directory, env):
    """bench_graph.py's graph in the robot namespace (the recorder calibrates and enables it,
    as bench_graph's bench node does); {name: process}."""
    prefix = hosts.prefix(hosts.robot)
    link, control = str(directory / 'ttyDXL'), str(directory / 'ttyDXL.sock')
    calibration = directory / 'calibration.yaml'
    group.start('dxl_emulator', args=['--link', link, '--control', control], name='dxl_emulator',
                prefix=prefix, ready=(link, control), env=env)
    driver = group.start('driver_node', name='driver_node', prefix=prefix, env=env,
                         args=['--executor', CHOSEN['driver_node']],
                         params={'port': link, 'calibration_file': str(calibration), 'pinion_teeth': PINION_TEETH,
                                 'control_rate': RATE, 'stepping': CHOSEN_STEPPING})
    kinematics = group.start('kinematics_node', name='kinematics_node', prefix=prefix, env=env,
                             args=['--executor', CHOSEN['kinematics_node']],
                             params={'rate': RATE, 'stepping': CHOSEN_STEPPING})
    return {'driver_node': driver, 'kinematics_node': kinematics}


def run_variant(variant, hosts, directory, domain, count, hold_seconds, site):
    """One run: the graph, the link_nodes for 'link', the sender and the recorder; raw numbers."""
    directory = directory / variant
    directory.mkdir()
    group = ProcessGroup(domain, directory)
    robot_env = dds_environment(OPERATOR_ADDRESS) if variant == 'dds' else None
    operator_env = dds_environment(ROBOT_ADDRESS) if variant == 'dds' else None
    robot_ns, operator_ns = hosts.prefix(hosts.robot), hosts.prefix(hosts.operator)
    status, racks_file = directory / 'recorder.jsonl', directory / 'racks.json'
    quiet, go, published_file = directory / 'quiet', directory / 'go', directory / 'published.json'
    try:
        timed = start_robot(group, hosts, directory, robot_env)
        if variant == 'link':
            timed['link_robot'] = group.start('link_node', name='link_robot', prefix=robot_ns, params=link_params(
                'robot', site.hosts['robot'], ENDPOINT))
            timed['link_operator'] = group.start('link_node', name='link_operator', prefix=operator_ns,
                                                 params=link_params('operator', site.hosts['operator'], ENDPOINT))
        recorder = group.start(sys.executable, name='recorder', prefix=robot_ns, env=robot_env,
                               args=['-m', 'bench.link_ends', 'record', str(status), str(racks_file)])
        group.start(sys.executable, name='sender', prefix=operator_ns, env=operator_env,
                    args=['-m', 'bench.link_ends', 'send', str(published_file), str(quiet), str(go),
                          '--count', str(count), '--rate', str(RATE)])
        started = time.monotonic()
        group.wait_until(lambda: _ready(status), START_TIMEOUT,
                         "the racks calibrated and enabled, and the sender's zeros arming kinematics_node")
        ready = time.monotonic() - started
        links = {name: timed[name] for name in ('link_robot', 'link_operator') if name in timed}
        # the sender pauses: the robot link's counts (its diagnostic, 1 Hz) taken two reports later
        # hold every zero it sent before, and then count this run's commands alone
        quiet.touch()
        seen = len(_link_counts(status))
        if links:
            group.wait_until(lambda: len(_link_counts(status)) > seen + 1, 10.0, "two reports of the robot link_node")
        else:
            time.sleep(PAUSE)
        counts_before = _link_counts(status)[-1] if links else {}
        logs = [{name: len(process.output()) for name, process in links.items()}]
        moving = cpu_mark(timed)
        go.touch()
        expected = count / RATE * 1.5 + 30.0   # the stream's length with room for a loaded machine
        group.wait_until(published_file.exists, expected, 'the sender to finish its commands')
        time.sleep(SETTLE)
        moving_cpu, moving_wall = cpu_since(moving, timed)
        logs.append({name: len(process.output()) for name, process in links.items()})
        time.sleep(PAST_TIMEOUT)
        holding = cpu_mark(timed)
        time.sleep(hold_seconds)
        holding_cpu, holding_wall = cpu_since(holding, timed)
        outputs = {name: process.output() for name, process in links.items()}
        counts_after = _link_counts(status)[-1] if links else {}
        group.stop(recorder)
        group.wait_until(racks_file.exists, 10.0, "the recorder's rack_commands")
    finally:
        group.close()
    published = [tuple(entry) for entry in json.loads(published_file.read_text())]
    racks = [tuple(entry) for entry in json.loads(racks_file.read_text())]
    latency = analyse_latency({'period': 1.0 / RATE, 'published': published, 'racks': racks,
                               'goals': [], 'offset_ns': 0})
    # each side's peer losses (its heartbeat silent 1.5 periods) while moving and after
    losses = {window: {name: outputs[name][start[name]:end.get(name)].count(LOSS_LINE) for name in links}
              for window, start, end in (('moving', logs[0], logs[1]), ('after', logs[1], {}))}
    counts = {key: value - counts_before[key] for key, value in counts_after.items()}
    if counts:   # replaced in the operator link's depth-1 reader, or dropped by its Zenoh publisher
        counts['commands_not_relayed'] = count + ZERO_FIRST - sum(counts.values())
    return {'ready_s': ready, 'peer_losses': losses, 'robot_link_counts': counts,
            'latency': {key: latency[key] for key in ('commands', 'timed_commands', 'counted', 'superseded',
                                                      'rack_commands', 'rack_commands_decoded', 'to_rack_command')},
            'cpu': {'moving': moving_cpu, 'holding': holding_cpu},
            'windows_s': {'moving': moving_wall, 'holding': holding_wall}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer commands, a shorter hold')
    parser.add_argument('--count', type=int, help='commands at 100 Hz per run (default 6000, quick 1500)')
    parser.add_argument('--json', help='write the results to this file')
    args = parser.parse_args(argv)
    count = args.count or (1500 if args.quick else 6000)
    hold_seconds = 5.0 if args.quick else 10.0
    # the link run's DDS: loopback only in each namespace, whatever this shell says (the dds run
    # sets its own); each node applies the stack's default itself
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    results = {'load_before': os.getloadavg(), 'rate': RATE, 'count': count, 'hold_s': hold_seconds}
    reason = cannot_create_namespaces()
    hosts = None
    if reason is None:
        try:
            hosts = TwoHosts().create()
        except RuntimeError as error:   # root, but namespaces refused (a container without CAP_NET_ADMIN)
            reason = f'network namespaces cannot be created here: {error}'
    if hosts is None:
        print(f'bench_link skipped: {reason}', flush=True)
        return emit_results({**results, 'skipped': reason}, args.json)
    domain, lock = hold_domain(PREFERRED_DOMAIN)
    try:
        with tempfile.TemporaryDirectory(prefix='bench_link-') as tmp:
            directory = Path(tmp)
            site, _ = make_test_site(directory / 'certificates', ROBOT_ADDRESS)
            for variant in VARIANTS:
                print(f'{variant}: {count} commands at {RATE:g} Hz operator -> robot namespace, '
                      f'then {hold_seconds:g} s holding', flush=True)
                results[variant] = run_variant(variant, hosts, directory, domain, count, hold_seconds, site)
                rack = results[variant]['latency']['to_rack_command']
                print(f"  command -> rack_command p50 / p99 / max {rack['p50'] * 1e3:.1f} / "
                      f"{rack['p99'] * 1e3:.1f} / {rack['max'] * 1e3:.1f} ms, lost {rack['lost']}"
                      + (f"; peer losses {results[variant]['peer_losses']}, robot link "
                         f"{results[variant]['robot_link_counts']}" if variant == 'link' else ''), flush=True)
    finally:
        hosts.delete()
        lock.close()
    results['added'] = stats.added_latency(results['link']['latency']['to_rack_command'],
                                           results['dds']['latency']['to_rack_command'])
    return emit_results(results, args.json)


if __name__ == '__main__':
    sys.exit(main())
