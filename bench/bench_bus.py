#!/usr/bin/env python3
"""Control cycles per second and bytes on the wire, through dynamixel-sdk, against the emulator.

One control cycle is what driver_node does at its rate: one Sync Write of
Goal Position(116) to every servo and one (Fast) Sync Read of Present
Current(126) .. Present Position(132). The emulator runs as its own process
(dxl_emulator) on a pty; it counts the bytes it receives and sends, which
are compared with the protocol minimum for N servos:

    Sync Write 14 + 5 N  +  Fast Sync Read request 14 + N  +  reply 8 + 14 N
    = 116 B for 4 servos   (Sync Read instead: reply N x (11 + 10), 136 B in all)

A pty moves bytes at memory speed whatever baud the SDK sets, so each
setting is also run with ``--wire-time``, where the emulator waits the time
its replies would take on a real wire (10 bits per byte); the driver's own
packets are not slowed. Real USB adds the FTDI latency timer on top (16 ms
by default: see catheter_driver/README.md).

Usage: .venv/bin/python -m bench.bench_bus [--servos 4] [--seconds 2] [--quick] [--json FILE]
(prints a table; no assertions)
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.stats import bus_bound_cycle_rate, cycle_minimum_bytes as minimum_bytes
from catheter_driver.bus import BusConfig, CommunicationError, DynamixelBus
from catheter_driver.dxl_emulator import send_command


def run(servos, baud, seconds, wire_time, firmware, directory):
    link, control = os.path.join(directory, f'tty{baud}'), os.path.join(directory, f'sock{baud}')
    ids = list(range(1, servos + 1))
    command = [sys.executable, '-m', 'catheter_driver.dxl_emulator', '--ids', *map(str, ids),
               '--baud', str(baud), '--firmware', str(firmware), '--link', link,
               '--control', control] + (['--wire-time'] if wire_time else [])
    emulator = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10.0
        while not os.path.exists(control):
            if time.monotonic() > deadline:
                raise RuntimeError('the emulator did not start')
            time.sleep(0.02)
        bus = DynamixelBus(link, baud, ids)
        bus.open()
        bus.identify()
        bus.configure(BusConfig(bus_watchdog=0))
        bus.set_torque(True)
        goals = [2048] * servos
        before = send_command(control, 'stats')
        rates, total, failed = [], 0, 0
        for _ in range(3):   # the median of three windows: the machine is shared
            cycles, start = 0, time.perf_counter()
            while time.perf_counter() - start < seconds / 3:
                bus.write_goals(goals)
                try:
                    bus.read_feedback()
                except CommunicationError:
                    failed += 1   # a timeout when the loaded machine starves the emulator
                cycles += 1
            rates.append(cycles / (time.perf_counter() - start))
            total += cycles
        after = send_command(control, 'stats')
        bus.close()
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
    wire = (after['rx_bytes'] - before['rx_bytes'] + after['tx_bytes'] - before['tx_bytes']) / total
    return sorted(rates)[1], wire, bus.fast_sync_read, failed


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--servos', type=int, default=4)
    parser.add_argument('--seconds', type=float, default=2.0, help='per setting (median of three windows)')
    parser.add_argument('--quick', action='store_true', help='0.6 s per setting')
    parser.add_argument('--json', help='also write the results to this file')
    args = parser.parse_args()
    if args.quick:
        args.seconds = 0.6
    results = []
    print(f'{args.servos} servos, {args.seconds:g} s per setting; one cycle = Sync Write of goals '
          '+ read of current/velocity/position')
    print(f'{"baud":>9} {"read":>14} {"wire time":>9} {"cycles/s":>9} {"B/cycle":>8} '
          f'{"minimum B":>9} {"bus-bound cycles/s":>18} {"failed reads":>12}')
    with tempfile.TemporaryDirectory(prefix='bench_bus-') as directory:
        for firmware in (52, 45):
            for baud in (1_000_000, 4_000_000):
                for wire_time in (False, True):
                    rate, wire, fast, failed = run(args.servos, baud, args.seconds, wire_time, firmware,
                                           directory)
                    minimum = minimum_bytes(args.servos, fast)
                    bound = bus_bound_cycle_rate(baud, minimum)
                    print(f'{baud:>9} {"Fast Sync Read" if fast else "Sync Read":>14} '
                          f'{"yes" if wire_time else "no":>9} {rate:>9.0f} {wire:>8.1f} '
                          f'{minimum:>9} {bound:>18.0f} {failed:>12}')
                    results.append({'baud': baud, 'fast_sync_read': fast, 'wire_time': wire_time,
                                    'cycles_per_s': rate, 'bytes_per_cycle': wire,
                                    'minimum_bytes': minimum, 'bus_bound_cycles_per_s': bound,
                                    'failed_reads': failed})
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == '__main__':
    main()
