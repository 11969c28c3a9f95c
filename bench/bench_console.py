"""The console's cost: its CPU at 20 Hz with a client, and the demo graph's real-time factor with and without it.

    .venv/bin/python -m bench.bench_console [--quick] [--seconds 40] [--json out.json]

Runs the demo's graph (``catheter_bringup.demo.graph_processes``: bag_record,
sim_node on the physics backend in the aorta, kinematics_node, task_node,
navigator_node and the cannulation session) for the same time without the
console and with it, in turns (``--pairs``, 2 by default: the machine's
load drifts), with one websocket client attached that
reads every snapshot as a browser's page does (the page's drawing is the
browser's CPU, not the console's). Each run reports sim_node's real-time
factor (its ``physics`` diagnostic, about once a second: median and
lowest) and, with the console, the console process's CPU (utime + stime
from /proc over the wall time: s of CPU per s) and the snapshots per second
the client got. Prints numbers; asserts nothing.
"""

import argparse
import math
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench.bench_graph import cpu_mark, cpu_since, emit_results
from catheter_common.discovery import apply_discovery_default
from catheter_harness.domains import hold_domain
from catheter_harness.processes import ProcessGroup
from catheter_navigation.vessel_map import load_scene
from catheter_bringup import demo, graph

DOMAIN_ID = 96
WARM_UP = 5.0      # s after the start before the window: start-up (the walls' check, the first goal)
LOWEST_RTF_GOAL = 1.0   # the demo's physics must keep up with real time


class Client:
    """One websocket client reading every message, in a thread: what a page open on the console costs it."""

    def __init__(self, url):
        self.url = url.split('?')[0].replace('http://', 'ws://') + 'ws'
        self.messages = 0
        self.bytes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        from websockets.sync.client import connect
        with connect(self.url, proxy=None, open_timeout=20, max_size=None) as socket:
            while not self._stop.is_set():
                try:
                    text = socket.recv(timeout=0.5)
                except TimeoutError:
                    continue
                self.messages += 1
                self.bytes += len(text)

    def close(self):
        self._stop.set()
        self._thread.join(5)


def summary(factors):
    finite = [f for f in factors if math.isfinite(f)]
    if not finite:
        return {'median': math.nan, 'lowest': math.nan, 'reports': 0}
    return {'median': float(np.median(finite)), 'lowest': float(min(finite)), 'reports': len(finite)}


def one_run(domain_id, directory, seconds, console):
    args = demo.parse_args(['--console-port', '0'] if console else ['--no-console'])
    scene = load_scene(args.scene)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / graph.LOG_DIR).mkdir(exist_ok=True)
    group = ProcessGroup(domain_id, directory / graph.LOG_DIR)
    observer = client = None
    try:
        graph.start_processes(group, demo.graph_processes(args, scene, directory))
        processes = {p.name: p for p in group.processes}
        if console:
            client = Client(graph.console_url(group, processes[graph.CONSOLE]))
        observer = demo.Observer(domain_id, group)
        observer.wait_until(lambda: observer.real_time_factors, 60.0, "sim_node's first real-time factor")
        observer.spin_for(WARM_UP)
        first_report = len(observer.real_time_factors)
        watched = {'sim_node': processes['sim_node']}
        if console:
            watched['catheter_console'] = processes[graph.CONSOLE]
        messages = client.messages if client else 0
        mark = cpu_mark(watched)
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            group.check_alive()
            observer.spin_for(0.2)
        cpu, wall = cpu_since(mark, watched)
        reports = observer.real_time_factors[first_report:]
        result = {'console': console, 'seconds': wall, 'rtf': summary(reports), 'rtf_reports': reports,
                  'cpu': cpu, 'targets_reached': len(demo.reached_targets(observer.progress))}
        if client:
            result['client_snapshots_per_s'] = (client.messages - messages) / wall
            result['client_kb_per_snapshot'] = client.bytes / max(1, client.messages) / 1e3
        return result
    finally:
        if client is not None:
            client.close()
        if observer is not None:
            observer.close()
        group.close()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='20 s per run instead of 40')
    parser.add_argument('--seconds', type=float, default=None, help='s per run (default 40, --quick 20)')
    parser.add_argument('--pairs', type=int, default=None, help='runs without and with, in turns (default 2, '
                        '--quick 1)')
    parser.add_argument('--json', help='write the results to this file')
    parser.add_argument('--domain-id', type=int, default=DOMAIN_ID)
    args = parser.parse_args(argv)
    seconds = args.seconds or (20.0 if args.quick else 40.0)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    apply_discovery_default()
    pairs = args.pairs or (1 if args.quick else 2)
    # a domain nobody else holds (a test run or another bench on this machine would mix its graph in)
    domain_id, lock = hold_domain(args.domain_id)
    results = {'load_before': os.getloadavg(), 'lowest_rtf_goal': LOWEST_RTF_GOAL, 'runs': []}
    with tempfile.TemporaryDirectory(prefix='bench_console-') as tmp:
        for index, console in enumerate([False, True] * pairs):
            print(f'the demo graph {"with" if console else "without"} the console, {seconds:.0f} s', flush=True)
            run = one_run(domain_id, Path(tmp) / str(index), seconds, console)
            rtf = run['rtf']
            line = f"  sim_node real-time factor median {rtf['median']:.2f}x, lowest {rtf['lowest']:.2f}x " \
                   f"({rtf['reports']} reports); sim_node CPU {run['cpu']['sim_node']:.2f}"
            if console:
                line += f"; console CPU {run['cpu']['catheter_console']:.3f} s/s at " \
                        f"{run['client_snapshots_per_s']:.1f} snapshots/s " \
                        f"({run['client_kb_per_snapshot']:.1f} kB each)"
            print(line, flush=True)
            results['runs'].append(run)
    lock.close()
    results['pooled'] = pooled(results['runs'])
    return emit_results(results, args.json)


def pooled(runs):
    """Per condition (without, with the console): the real-time factor over every run's reports, the
    console's CPU as the mean of its runs, and the snapshots a client got per second."""
    out = {}
    for console in (False, True):
        chosen = [r for r in runs if r['console'] == console]
        if not chosen:
            continue
        factors = [f for r in chosen for f in r['rtf_reports']]
        entry = {'console': console, 'runs': len(chosen), 'rtf': summary(factors),
                 'cpu': {name: float(np.mean([r['cpu'][name] for r in chosen])) for name in chosen[0]['cpu']}}
        if console:
            entry['client_snapshots_per_s'] = float(np.mean([r['client_snapshots_per_s'] for r in chosen]))
        out['with' if console else 'without'] = entry
    return out


if __name__ == '__main__':
    raise SystemExit(main())
