"""Cost of one resolved-rate step for 2, 4, 8 and 16 segments (prints numbers; not a test).

    .venv/bin/python -m bench.bench_model [--steps N] [--repeats R] [--quick] [--json FILE]

Each robot has N segments of 120/N mm, two racks per segment at 0 / 90 deg
and the 45 deg offset between segments. The steps run a closed loop: a tip
velocity that turns slowly and pushes the tip out to the bend limits, the
configuration carried from step to step, the following window on
(measured = commanded racks), so limits become active (mostly the rack
speed, and the bend limits with the active set). Reported per step: the
median of the thread's CPU time (steadier than elapsed time when other
processes share the cores), over all steps and split into steps no limit
touched ("free") and steps a limit clipped ("limited": the active set and
the back-off run), the median and 95th percentile of elapsed time,
the CPU time of forward kinematics + Jacobian alone, and the share of steps
that some limit clipped; of the repeats of each size, the one with the
lowest CPU median (the least disturbed by other load).
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from bench import stats
from catheter_kinematics import robot as robot_module
from catheter_kinematics.control import ResolvedRateController
from catheter_kinematics.model import CatheterModel


def robot(n):
    return robot_module.from_dict({
        'segment_lengths': [0.12 / n] * n,
        'segment_offsets': [0.0] + [math.radians(45.0)] * (n - 1),
        'pitch_radii': [0.00078] * n, 'bend_limits': [math.radians(38.0)] * n,
        'actuator_names': [f'rack_{i + 1}' for i in range(2 * n)],
        'actuator_segments': [k + 1 for k in range(n) for _ in range(2)],
        'actuator_angles': [0.0, math.pi / 2] * n, 'actuator_directions': [1] * (2 * n),
        'transmission_gains': 1.0, 'backlash': 0.0, 'rack_travel': 0.03,
        'rack_speed_limit': 0.001})


def bench(n, steps, rng):
    model = CatheterModel(robot(n))
    controller = ResolvedRateController(model)
    q = np.zeros(model.n_dof)
    times = np.empty(steps)  # wall clock, ns
    cpu = np.empty(steps)  # this thread's CPU time, ns: steadier on a shared machine
    limited = np.zeros(steps, dtype=bool)
    for i in range(steps):
        # a slowly turning lateral push, fast enough to reach the bend limits
        # and slide along them (so the active set works), plus axial noise
        angle = 2 * math.pi * i / 1000
        velocity = 0.05 * np.array([math.cos(angle), math.sin(angle), 0.2 * rng.normal()])
        racks = model.racks_from_configuration(q)
        start, start_cpu = time.perf_counter_ns(), time.thread_time_ns()
        result = controller.tip_velocity_step(q, velocity, 0.01, measured_racks=racks)
        cpu[i] = time.thread_time_ns() - start_cpu
        times[i] = time.perf_counter_ns() - start
        q = result.configuration
        limited[i] = bool(result.active_limits)
    start = time.thread_time_ns()
    for _ in range(steps):
        model.tip_position_and_jacobian(q)
    jacobian = (time.thread_time_ns() - start) / steps
    free = np.median(cpu[~limited]) / 1e3 if np.any(~limited) else math.nan
    clipped = np.median(cpu[limited]) / 1e3 if np.any(limited) else math.nan
    return (np.median(cpu) / 1e3, free, clipped, np.median(times) / 1e3,
            np.percentile(times, 95) / 1e3, jacobian / 1e3, np.mean(limited))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=1000)
    parser.add_argument('--repeats', type=int, default=3,
                        help='runs per size; the one with the lowest CPU median is shown')
    parser.add_argument('--quick', action='store_true', help='300 steps, 2 repeats')
    parser.add_argument('--json', help='also write the results to this file')
    args = parser.parse_args()
    if args.quick:
        args.steps, args.repeats = 300, 2
    results = {}
    print('one resolved-rate step, microseconds (CPU = this thread, wall = elapsed)')
    print(f'{"segments":>8} {"CPU median":>10} {"free":>6} {"limited":>8} {"wall median":>11} '
          f'{"wall p95":>9} {"FK+J CPU":>9} {"steps limited":>14}')
    for n in (2, 4, 8, 16):
        runs = [bench(n, args.steps, np.random.default_rng(0)) for _ in range(args.repeats)]
        cpu, free, clipped, wall, p95, jacobian, limited = min(runs)
        print(f'{n:>8} {cpu:>10.1f} {free:>6.1f} {clipped:>8.1f} {wall:>11.1f} {p95:>9.1f} '
              f'{jacobian:>9.1f} {limited:>13.0%}')
        results[n] = {'cpu_us': cpu, 'free_us': free, 'limited_us': clipped, 'wall_us': wall,
                      'wall_p95_us': p95, 'fk_jacobian_us': jacobian, 'limited_share': limited}
    sizes = sorted(results)
    growth = stats.growth_exponent(sizes, [results[n]['cpu_us'] for n in sizes])
    print(f'cost grows as N^{growth:.2f} (least squares in log-log over N = {sizes})')
    if args.json:
        Path(args.json).write_text(json.dumps({'steps': results, 'growth_exponent': growth},
                                              indent=1, default=float))


if __name__ == '__main__':
    main()
