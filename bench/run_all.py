"""`make bench`: run every benchmark of this folder, print one table, write one JSON file.

    .venv/bin/python -m bench.run_all [--quick] [--out build/bench/results.json] [--profile]

Benchmarks print numbers; nothing here asserts a time (the machines are
shared and noisy: compare ratios measured in one run, and read the load
average printed beside them). Each script runs as its own process with this
venv's python, one after the other, and writes its JSON into the output
folder; this script joins them, with the machine and the load, into one file
and prints the summary table (``BENCH_ARGS=--quick make bench`` for a short run).
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCRIPTS = ('bench_model.py', 'bench_bus.py', 'bench_graph.py', 'bench_faults.py', 'bench_physics.py',
           'bench_tip_accuracy.py', 'bench_console.py', 'bench_link.py')


def machine():
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'cpu': model or platform.processor(), 'cores': os.cpu_count(),
            'system': f'{platform.system()} {platform.release()}',
            'python': platform.python_version()}


def _ms(value):
    return '-' if value is None or not math.isfinite(value) else f'{value * 1e3:.1f}'


def _pct(value):
    return '-' if value is None or not math.isfinite(value) else f'{value * 100:.1f} %'


def _yes(condition):
    return 'yes' if condition else 'NO'


def table_rows(results):
    """(item, what, value, goal, met) rows of the summary table."""
    rows = []
    graph, model, bus = results.get('graph'), results.get('model'), results.get('bus')
    if graph:
        latency, hop = graph['latency'], graph['hop']
        period = 0.01
        rack, goal = latency['to_rack_command'], latency['to_bus']
        rows.append(('1 latency', f"command -> rack_command, p50 / p99 / max ms "
                     f"({rack['n']} commands at 100 Hz)",
                     f"{_ms(rack['p50'])} / {_ms(rack['p99'])} / {_ms(rack['max'])}",
                     f'p99 <= {1.2 * period * 1e3:.0f} ms', _yes(rack['p99'] <= 1.2 * period)))
        rows.append(('', '  late / too late / lost (> 2 ms / > 10 ms / never)',
                     f"{rack['late']} / {rack['too_late']} / {rack['lost']}", '0 lost',
                     _yes(rack['lost'] == 0)))
        rows.append(('', '  superseded before a tick (reflected by the next command)',
                     f"{latency['superseded']}", '', ''))
        rows.append(('', 'command -> goal written on the bus, p50 / p99 / max ms',
                     f"{_ms(goal['p50'])} / {_ms(goal['p99'])} / {_ms(goal['max'])}", '', ''))
        rows.append(('', '  late / too late / lost',
                     f"{goal['late']} / {goal['too_late']} / {goal['lost']}", '0 lost',
                     _yes(goal['lost'] == 0)))
        rows.append(('', f"bare rclpy one hop (same message), p50 / p99 / max ms ({hop['n']})",
                     f"{_ms(hop['p50'])} / {_ms(hop['p99'])} / {_ms(hop['max'])}", '', ''))
        rows.append(('', '  hop late / too late / lost',
                     f"{hop['late']} / {hop['too_late']} / {hop['lost']}", '', ''))
        ratio = rack['p50'] / hop['p50'] if hop['p50'] else math.nan
        rows.append(('', 'pipeline / one hop, p50 and p99',
                     f"{ratio:.1f} x / {rack['p99'] / hop['p99']:.1f} x", '', ''))
        realtime = graph.get('realtime')
        if realtime and realtime['applied']:
            fifo = realtime['latency']['to_rack_command']
            rows.append(('', 'the same, nodes and emulator SCHED_FIFO: p50 / p99 / max ms',
                         f"{_ms(fifo['p50'])} / {_ms(fifo['p99'])} / {_ms(fifo['max'])}",
                         f'p99 <= {1.2 * period * 1e3:.0f} ms', _yes(fifo['p99'] <= 1.2 * period)))
            rows.append(('', '  late / too late / lost',
                         f"{fifo['late']} / {fifo['too_late']} / {fifo['lost']}", '0 lost',
                         _yes(fifo['lost'] == 0)))
        rows += stepping_rows(graph, model)
        bare_timer = hop.get('publisher_timer')
        if bare_timer:
            rows.append(('2 loop timing', 'bare rclpy 100 Hz timer (the hop publisher, single executor)',
                         _pct(bare_timer['p99']), '', ''))
        for rate in (100, 500):
            timing = graph[f'loop_{rate}']
            for name in ('kinematics_node', 'driver_node'):
                entry = timing[name]
                goal_text = '<= 5 %' if rate == 100 else ''
                met = _yes(entry['p99'] <= 0.05) if rate == 100 else ''
                rows.append(('2 loop timing' if not bare_timer and rate == 100
                             and name == 'kinematics_node' else '',
                             f'{name} at {rate} Hz: p99 |period - nominal| / nominal '
                             f"(missed ticks {_pct(entry['missed'])})",
                             _pct(entry['p99']), goal_text, met))
        if realtime and realtime['applied']:
            for name in ('kinematics_node', 'driver_node'):
                entry = realtime['loop_100'][name]
                rows.append(('', f'{name} at 100 Hz, SCHED_FIFO', _pct(entry['p99']), '<= 5 %',
                             _yes(entry['p99'] <= 0.05)))
        cpu = graph['cpu_100']
        chosen, other = graph['executors']['chosen'], graph['executors']['other']
        for index, name in enumerate(('kinematics_node', 'driver_node', 'dxl_emulator')):
            if name in chosen:
                value = (f"{_pct(cpu['chosen'][name])} {chosen[name]}, "
                         f"{_pct(cpu['other'][name])} {other[name]}")
                rows.append(('3 CPU at 100 Hz' if index == 0 else '',
                             f'{name}, share of one core (chosen, other executor)', value,
                             '<= 5 %', _yes(cpu['chosen'][name] <= 0.05)))
            else:
                rows.append(('', f'{name} (the servos\' side)', _pct(cpu['chosen'][name]), '', ''))
        bare = graph['bare_timer_cpu']
        rows.append(('', 'bare rclpy 100 Hz timer node (single, events); Iron anchor 16 %',
                     f"{_pct(bare['single'])}, {_pct(bare['events'])}", '', ''))
    if model:
        steps = model['steps']
        sizes = sorted(steps, key=int)
        rows.append(('4 model cost', 'one resolved-rate step, CPU us, N = ' + ' / '.join(sizes),
                     ' / '.join(f"{steps[n]['cpu_us']:.0f}" for n in sizes), '', ''))
        rows.append(('', 'growth with N (cost ~ N^k)', f"k = {model['growth_exponent']:.2f}", '', ''))
    if graph:
        driver_bus = graph['bus_100']
        rows.append(('5 bus', 'driver_node at 100 Hz: bytes per cycle / Protocol 2.0 minimum '
                     f"({driver_bus['minimum']} B)",
                     f"{driver_bus['bytes_per_cycle']:.1f} B = {driver_bus['ratio']:.3f}",
                     '<= 1.05', _yes(driver_bus['ratio'] <= 1.05)))
    if bus:
        for baud in (1_000_000, 4_000_000):
            for wire_time in (False, True):
                entry = next((e for e in bus if e['baud'] == baud and e['fast_sync_read']
                              and e['wire_time'] == wire_time), None)
                if entry:
                    rows.append(('', f'SDK cycles/s at {baud // 1_000_000} Mbps'
                                 f"{', emulator waits the wire time' if wire_time else ''}"
                                 ' (wire alone allows)',
                                 f"{entry['cycles_per_s']:.0f} ({entry['bus_bound_cycles_per_s']:.0f})",
                                 '', ''))
    faults = results.get('faults')
    if faults:
        off, said = faults['to_torque_off'], faults['to_diagnostic']
        rows.append(('6 faults', f"latched overload -> torque off on every servo, median / max ms "
                     f"({off['n']} at 100 Hz)",
                     f"{off['median_ms']:.1f} / {off['max_ms']:.1f} "
                     f"({off['median_periods']:.1f} / {off['max_periods']:.1f} periods)",
                     '<= 2 periods', _yes(off['max_periods'] <= 2.0)))
        rows.append(('', 'latched overload -> ERROR diagnostic received, median / max ms',
                     f"{said['median_ms']:.1f} / {said['max_ms']:.1f} "
                     f"({said['median_periods']:.1f} / {said['max_periods']:.1f} periods)",
                     '<= 2 periods', _yes(said['max_periods'] <= 2.0)))
        before, after = faults['bus_before'], faults['bus_after']
        rows.append(('', 'bytes per cycle without faults, before / after the injections',
                     f"{before['bytes_per_cycle']:.1f} / {after['bytes_per_cycle']:.1f} B",
                     f"{before['expected_with_status']:.1f} B", ''))
    rows += physics_rows(results.get('physics'))
    rows += tip_accuracy_rows(results.get('tip_accuracy'))
    rows += console_rows(results.get('console'))
    rows += link_rows(results.get('link'))
    return rows


def link_rows(link):
    """command -> rack_command through the operator link and over plain DDS between two namespaces,
    the difference, and link_node's CPU on each side."""
    if not link:
        return []
    if link.get('skipped'):
        return [('10 link', f"skipped: {link['skipped']}", '', '', '')]
    rows = []
    for variant, what in (('link', 'through the link (link_node each side, DDS on loopback)'),
                          ('dds', 'plain DDS between the namespaces (SUBNET, static peer)')):
        rack = link[variant]['latency']['to_rack_command']
        rows.append(('' if rows else '10 link', f"command -> rack_command {what}, p50 / p99 / max ms "
                     f"({rack['n']} at {link['rate']:g} Hz)",
                     f"{_ms(rack['p50'])} / {_ms(rack['p99'])} / {_ms(rack['max'])}", '', ''))
        rows.append(('', '  late / too late / lost', f"{rack['late']} / {rack['too_late']} / {rack['lost']}",
                     '0 lost', _yes(rack['lost'] == 0)))
    added = link['added']
    rows.append(('', 'added by the link, p50 / p99 ms', f"{_ms(added['p50'])} / {_ms(added['p99'])}", '', ''))
    losses, counts = link['link']['peer_losses']['moving'], link['link']['robot_link_counts']
    rows.append(('', "heartbeat losses while moving, robot's / operator's side; commands the robot's "
                 'link dropped stale / while lost / never got',
                 f"{losses['link_robot']} / {losses['link_operator']}; {counts.get('commands_stale', '-')} / "
                 f"{counts.get('commands_while_lost', '-')} / {counts.get('commands_not_relayed', '-')}", '', ''))
    cpu = link['link']['cpu']
    rows.append(('', 'link_node CPU, share of one core, moving / holding: robot; operator',
                 f"{_pct(cpu['moving']['link_robot'])} / {_pct(cpu['holding']['link_robot'])}; "
                 f"{_pct(cpu['moving']['link_operator'])} / {_pct(cpu['holding']['link_operator'])}", '', ''))
    return rows


def console_rows(console):
    """The console's CPU at 20 Hz with a client, and the demo graph's real-time factor without and with it."""
    if not console:
        return []
    pooled = console['pooled']
    without, with_console = pooled.get('without'), pooled.get('with')
    rows = []
    if with_console:
        rows.append(('9 console', f"catheter_console CPU, s per s, with one client "
                     f"({with_console['client_snapshots_per_s']:.1f} snapshots/s received)",
                     f"{with_console['cpu']['catheter_console']:.3f}", '', ''))
    goal = console['lowest_rtf_goal']
    for run, what in ((without, 'without'), (with_console, 'with')):
        if run:
            rtf = run['rtf']
            rows.append(('' if rows else '9 console', f"demo graph {what} the console: sim_node real-time factor "
                         f"median / lowest ({run['runs']} runs, {rtf['reports']} reports)",
                         f"{rtf['median']:.2f} / {rtf['lowest']:.2f} x", f'lowest >= {goal:g} x',
                         _yes(rtf['lowest'] >= goal)))
    return rows


def tip_accuracy_rows(accuracy):
    """The physical catheter's tip: calibration, the paper's bench, the square and the hold."""
    if not accuracy:
        return []
    rows = []
    for i, c in enumerate(accuracy['calibration']):   # the two passes of calibrate_transmission
        rows += [('8 tip accuracy' if i == 0 else '',
                  f"calibration pass {i + 1} ({c['holds']} holds): held-out tip error max / RMS mm, before -> after",
                  f"{c['before']['position_max_mm']:.1f} / {c['before']['position_rms_mm']:.1f} -> "
                  f"{c['after']['position_max_mm']:.2f} / {c['after']['position_rms_mm']:.2f}", '', ''),
                 ('', 'fitted: gains / play mm / carryover / pretension stretch mm',
                  f"{' '.join(f'{g:.3f}' for g in c['transmission_gains'])} / "
                  f"{' '.join(f'{b * 1e3:.3f}' for b in c['backlash'])} / {c['bend_carryover'][0]:.3f} / "
                  f"{c['pretension_stretch'][0] * 1e3:.3f}", '', '')]
    bench = accuracy['paper_bench_deg']
    for name, goal, tolerance in (('segment 2 alone', 35.0, 3.0), ('both in one plane', 72.0, 4.0)):
        rows.append(('', f'paper bench, calibrated: {name}, deg', f'{bench[name]:.1f}',
                     f'{goal:.0f} +- {tolerance:.0f}', _yes(abs(bench[name] - goal) <= tolerance)))
    goals = {'calibrated open loop': lambda r: (r['path_max_mm'] <= 5.0, '<= 5 mm max'),
             'calibrated closed loop': lambda r: (r['path_rms_mm'] <= 1.0 and r['path_max_mm'] <= 2.0
                                                  and r['hold_drift_mm'] <= 0.5, '<= 1 / 2 mm, drift <= 0.5')}
    for run in accuracy['square']:
        met, goal = goals.get(run['variant'], lambda r: (None, ''))(run)
        free = run['where'] == 'free space'
        rows.append(('', f"square {run['square']}, {run['where']}, {run['variant']}: path RMS / max, "
                     f"hold drift mm, wall N",
                     f"{run['path_rms_mm']:.2f} / {run['path_max_mm']:.2f}, {run['hold_drift_mm']:.2f}, "
                     f"{run['max_contact_force_n']:.2f}",
                     goal if free else '', _yes(met) if free and met is not None else ''))
    return rows


def physics_rows(physics):
    """sim_node's physics backend: a MuJoCo step, the real-time factor and sim_node's CPU."""
    rows = []
    for index, run in enumerate(physics['runs'] if physics else []):
        where = f"{run.get('walls_scene') or 'walls'}, {run['walls']} pieces" if run['walls'] else 'free space'
        node = run['sim_node']
        rows.append(('7 physics' if index == 0 else '',
                     f"{run['links']} links, {where}: step CPU us / real-time factor "
                     f"(in process; sim_node reports) / sim_node CPU at 100 Hz",
                     f"{run['step_cpu_us']:.0f} us / {run['rtf_wall']:.1f} x ({node['reported_rtf']:.1f} x) / "
                     f"{_pct(node['cpu'])}", 'RTF >= 2', _yes(run['rtf_wall'] >= 2.0)))
    return rows


def stepping_rows(graph, model):
    """Event against timer stepping, measured in the same run, against the goals of each."""
    other = graph.get('other_stepping')
    if not other:
        return []
    chosen, timer = graph['chosen_stepping'], other['stepping']
    hop, latency = graph['hop'], graph['latency']
    step = model['steps']['2']['cpu_us'] * 1e-6 if model else 0.0   # one resolved-rate step
    rack_goal = 3 * hop['p99'] + step
    bus, bus_timer = latency['to_bus'], other['latency']['to_bus']
    rack, rack_timer = latency['to_rack_command'], other['latency']['to_rack_command']
    cpu, hold = graph['cpu_100']['chosen'], graph['cpu_100'].get('holding', {})
    rows = [('1b stepping', f'{chosen} / {timer}: command -> goal on the bus, p50 / p99 ms',
             f"{_ms(bus['p50'])} / {_ms(bus['p99'])}  vs  {_ms(bus_timer['p50'])} / "
             f"{_ms(bus_timer['p99'])}", '<= 2 / 5 ms, 0 lost',
             _yes(bus['p50'] <= 0.002 and bus['p99'] <= 0.005 and bus['lost'] == 0)),
            ('', f'{chosen} / {timer}: command -> rack_command p99 ms (goal: 3 x hop p99 + a step)',
             f"{_ms(rack['p99'])}  vs  {_ms(rack_timer['p99'])}", f'<= {_ms(rack_goal)} ms',
             _yes(rack['p99'] <= rack_goal))]
    for name in ('kinematics_node', 'driver_node'):
        rows.append(('', f'{name} CPU, moving / holding ({chosen}; {timer})',
                     f"{_pct(cpu[name])} / {_pct(hold.get(name))}; {_pct(other['cpu_100'][name])} / "
                     f"{_pct(other['cpu_holding'].get(name))}", '<= 5 % / 2 %',
                     _yes(cpu[name] <= 0.05 and hold.get(name, 1.0) <= 0.02)))
    floor = graph.get('kinematics_io_cpu')
    if floor:
        rows.append(('', "  kinematics_node's traffic alone (bare_nodes.py kinematics_io), moving / holding",
                     f"{_pct(floor['moving'])} / {_pct(floor['holding'])}", '', ''))
    jitter, jitter_timer = graph['loop_100']['driver_node'], other['loop_100']['driver_node']
    rows.append(('', f'driver_node bus cycle jitter p99 ({chosen}; {timer})',
                 f"{_pct(jitter['p99'])}; {_pct(jitter_timer['p99'])}", '<= 5 %',
                 _yes(jitter['p99'] <= 0.05)))
    rows.append(('', f'bus bytes per cycle / minimum ({chosen}; {timer})',
                 f"{graph['bus_100']['ratio']:.3f}; {other['bus_100']['ratio']:.3f}", '<= 1.05',
                 _yes(graph['bus_100']['ratio'] <= 1.05)))
    return rows


def print_table(rows):
    widths = [max(len(str(row[i])) for row in rows + [('item', 'measure', 'value', 'goal', 'met')])
              for i in range(5)]
    header = ('item', 'measure', 'value', 'goal', 'met')
    line = ' | '.join(h.ljust(w) for h, w in zip(header, widths))
    print(line)
    print('-+-'.join('-' * w for w in widths))
    for row in rows:
        print(' | '.join(str(c).ljust(w) for c, w in zip(row, widths)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='short runs (about ten minutes in all on 2 cores)')
    parser.add_argument('--profile', action='store_true',
                        help='py-spy the nodes during the 100 Hz run (optional dependency)')
    parser.add_argument('--out', default=str(ROOT / 'build' / 'bench' / 'results.json'))
    args = parser.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.time()
    results = {'command': 'make bench' + (' BENCH_ARGS=--quick' if args.quick else ''),
               'machine': machine(), 'load_before': os.getloadavg(),
               'started': time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(started))}
    failed = []
    for script in SCRIPTS:
        key = script[len('bench_'):-len('.py')]
        part = out.parent / f'{key}.json'
        command = [sys.executable, '-m', f'bench.{script[:-len(".py")]}', '--json', str(part)]
        command += ['--quick'] if args.quick else []
        command += ['--profile'] if args.profile and script == 'bench_graph.py' else []
        print(f'=== {script}', flush=True)
        if subprocess.run(command, cwd=ROOT).returncode != 0 or not part.exists():
            failed.append(script)
            continue
        results[key] = json.loads(part.read_text())
    results['load_after'] = os.getloadavg()
    results['seconds'] = time.time() - started
    out.write_text(json.dumps(results, indent=1))
    print()
    print(f"=== summary ({results['machine']['cpu']}, {results['machine']['cores']} cores; "
          f"load average {results['load_before'][0]:.2f} before, "
          f"{results['load_after'][0]:.2f} after; {results['seconds']:.0f} s)")
    print_table(table_rows(results))
    print(f'\nresults: {out}')
    if failed:
        print(f'failed: {", ".join(failed)}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
