"""The navigator against the kinematic baseline on generated aortas (``make eval``). No rclpy.

For each of ``--anatomies`` seeded anatomies (``anatomies.py``; ``--seed``),
one pool task (``runner.run_anatomy``): the navigator cannulates the four
targets on one continuous physical session (``runner.py``), then the
kinematic baseline runs on the same physical catheter reset to its start
(``baseline.py``: ``--baseline-leg-limit``, ``--baseline-settle``). Then the
statistics over every goal's record (``statistics.py``) as a table, the
reasons tallied, and the files (``report.py``).

Writes ``results.json`` (every goal's record, the anatomies' parameters,
seed, N, the command line) and ``figures.png`` (front views, x-z, of every
anatomy with the navigator's tip path per goal, coloured by outcome) and
``figures_baseline.png`` (the same for the baseline) to ``--output``.
"""

import os

for _name in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):   # one core per process
    os.environ.setdefault(_name, '1')

import argparse  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time as wallclock  # noqa: E402
from pathlib import Path  # noqa: E402

from catheter_evaluation import anatomies  # noqa: E402
from catheter_evaluation.baseline import BASELINE_LEG_LIMIT, BASELINE_SETTLE  # noqa: E402
from catheter_evaluation.records import BASELINE, NAVIGATOR  # noqa: E402
from catheter_evaluation.report import (draw_figures, format_reasons, format_table, results_document,  # noqa: E402
                                        write_json)
from catheter_evaluation.runner import GOAL_TIMEOUT, MAX_WALL_FORCE, run_anatomy  # noqa: E402
from catheter_evaluation.statistics import summarize  # noqa: E402


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make eval', description=__doc__.split('\n')[0])
    parser.add_argument('--anatomies', type=int, default=30, help='how many anatomies (default 30)')
    parser.add_argument('--seed', type=int, default=anatomies.DEFAULT_SEED,
                        help=f'the anatomies\' seed (default {anatomies.DEFAULT_SEED})')
    parser.add_argument('--jobs', type=int, default=2, help='processes, one anatomy per task (default 2)')
    parser.add_argument('--output', default='build/eval', help='directory for results.json and figures.png')
    parser.add_argument('--baseline-leg-limit', type=float, default=BASELINE_LEG_LIMIT,
                        help=f's the baseline may wait at a planned pose for the target (default {BASELINE_LEG_LIMIT:.0f})')
    parser.add_argument('--baseline-settle', type=float, default=BASELINE_SETTLE,
                        help=f's held uncounted at the planned pose before a baseline leg fails '
                             f'(default {BASELINE_SETTLE:.0f})')
    parser.add_argument('--timeout', type=float, default=GOAL_TIMEOUT, help='s per navigator goal (default 60)')
    return parser.parse_args(argv)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    started = wallclock.perf_counter()
    reduced = '' if args.baseline_leg_limit >= GOAL_TIMEOUT else \
        f' (REDUCED from {GOAL_TIMEOUT:.0f} s to fit the time budget)'
    print(f'make eval: {args.anatomies} anatomies of seed {args.seed}, {args.jobs} jobs; navigator goal timeout '
          f'{args.timeout:.0f} s, wall force limit {MAX_WALL_FORCE} N; baseline leg limit '
          f'{args.baseline_leg_limit:.0f} s{reduced}, or {args.baseline_settle:.0f} s held uncounted at the '
          f'planned pose', flush=True)
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    tasks = [(args.seed, i, args.baseline_leg_limit, args.baseline_settle, args.timeout) for i in range(args.anatomies)]
    done = []
    if args.jobs > 1:
        with multiprocessing.get_context('spawn').Pool(args.jobs) as pool:
            for item in pool.imap_unordered(run_anatomy, tasks, chunksize=1):
                done.append(item)
                _progress(item, len(done), len(tasks), started)
    else:
        for task in tasks:
            done.append(run_anatomy(task))
            _progress(done[-1], len(done), len(tasks), started)
    done.sort(key=lambda item: item[0]['index'])
    params = [item[0] for item in done]
    shafts = {item[0]['index']: item[1] for item in done}
    records = [r for item in done for r in item[2]]
    summary = summarize(records)
    print()
    print(format_table(summary))
    print(format_reasons(summary))
    print('times: successful goals; forces, <=2N share, path: goals that moved (not out of reach, not ended at '
          'their first sample)')
    settings = {'goal_timeout_s': args.timeout, 'max_wall_force_n': MAX_WALL_FORCE,
                'baseline_leg_limit_s': args.baseline_leg_limit, 'baseline_settle_s': args.baseline_settle,
                'jobs': args.jobs,
                'anatomy_wall_s': {item[0]['index']: round(item[3], 1) for item in done}}
    draw_figures(output / 'figures.png', records, params, NAVIGATOR)
    draw_figures(output / 'figures_baseline.png', records, params, BASELINE)
    wall = wallclock.perf_counter() - started
    write_json(output / 'results.json', results_document(records, params, shafts, args.seed, args.anatomies,
                                                         ['python', '-m', 'catheter_evaluation.evaluate'] + list(argv), settings, wall))
    print(f'wrote {output / "results.json"}, {output / "figures.png"}, {output / "figures_baseline.png"}')
    print(f'wall time {wall:.0f} s ({wall / 60:.1f} min)')
    return 0


def _progress(item, k, n, started):
    params, _, records, seconds = item
    marks = ' '.join(f'{r["target"][:5]}:{"ok" if r["success"] else r["outcome"][:4]}' for r in records
                     if r['method'] == NAVIGATOR)
    base = sum(r['success'] for r in records if r['method'] == BASELINE)
    print(f'[{k}/{n}] anatomy {params["index"]}: navigator {marks}; baseline {base}/4 '
          f'({seconds:.0f} s; {wallclock.perf_counter() - started:.0f} s total)', flush=True)


if __name__ == '__main__':
    sys.exit(main())
