"""The navigator against the kinematic baseline on generated aortas (``make eval``). No rclpy.

For each of ``--anatomies`` seeded anatomies of ``--family`` (``anatomies.py``:
normal, aaa or fevar; ``--seed``), or each of a lab's own scene files
(``--scene FILE...``, evaluated the same way), one pool task
(``runner.run_anatomy``): on every access the scene allows in turn (from
the groin, from above), the navigator cannulates the scene's targets on one
continuous physical session (``runner.py``), then the kinematic baseline
runs on the same physical catheter reset to its start (``baseline.py``:
``--baseline-leg-limit``, ``--baseline-settle``). Then the statistics over
every goal's record (``statistics.py``) as one table per access, the reasons
tallied, and the files (``report.py``).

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
from catheter_evaluation.report import (draw_figures, format_by_access, results_document,  # noqa: E402
                                        write_json)
from catheter_evaluation.runner import GOAL_TIMEOUT, MAX_WALL_FORCE, run_anatomy  # noqa: E402


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make eval', description=__doc__.split('\n')[0])
    parser.add_argument('--anatomies', type=int, default=30, help='how many anatomies (default 30)')
    parser.add_argument('--seed', type=int, default=anatomies.DEFAULT_SEED,
                        help=f'the anatomies\' seed (default {anatomies.DEFAULT_SEED})')
    parser.add_argument('--family', choices=anatomies.FAMILIES, default='normal',
                        help='the generated anatomies\' family (default normal)')
    parser.add_argument('--scene', nargs='+', metavar='FILE', default=None,
                        help='evaluate these scene files (or bundled names) instead of generated anatomies')
    parser.add_argument('--targets', nargs='+', metavar='NAME', default=None,
                        help='cannulate only these of each scene\'s targets (default: all of them)')
    parser.add_argument('--jobs', type=int, default=2, help='processes, one anatomy per task (default 2)')
    parser.add_argument('--output', default='build/eval', help='directory for results.json and figures.png')
    parser.add_argument('--baseline-leg-limit', type=float, default=BASELINE_LEG_LIMIT,
                        help=f's the baseline may wait at a planned pose for the target (default {BASELINE_LEG_LIMIT:.0f})')
    parser.add_argument('--baseline-settle', type=float, default=BASELINE_SETTLE,
                        help=f's held uncounted at the planned pose before a baseline leg fails '
                             f'(default {BASELINE_SETTLE:.0f})')
    parser.add_argument('--timeout', type=float, default=GOAL_TIMEOUT, help='s per navigator goal (default 60)')
    args = parser.parse_args(argv)
    if args.anatomies < 0 or args.jobs < 1:
        parser.error('--anatomies must be >= 0 and --jobs >= 1')
    return args


def anatomy_tasks(args):
    """The anatomies to run: the scene files, or ``--anatomies`` of ``--family`` and ``--seed``."""
    if args.scene:
        return [{'scene_file': path, 'index': i} for i, path in enumerate(args.scene)]
    return [{'family': args.family, 'seed': args.seed, 'index': i} for i in range(args.anatomies)]


def check_tasks(args):
    """A ValueError naming the scene file or target that cannot be run, before any anatomy runs."""
    from catheter_evaluation.runner import access_names, only_targets, scene_data
    if args.scene:
        for anatomy in anatomy_tasks(args):
            access_names(only_targets(scene_data(anatomy), args.targets))
    elif args.targets:
        known = anatomies.FAMILY_TARGETS[args.family]
        missing = [t for t in args.targets if t not in known]
        if missing:
            raise ValueError(f'--targets: {missing} are not targets of the {args.family} family {list(known)}')


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    try:
        check_tasks(args)
    except ValueError as exc:
        print(f'make eval: {exc}', file=sys.stderr)
        return 2
    started = wallclock.perf_counter()
    reduced = '' if args.baseline_leg_limit >= GOAL_TIMEOUT else \
        f' (REDUCED from {GOAL_TIMEOUT:.0f} s to fit the time budget)'
    what = (f'{len(args.scene)} scene files' if args.scene
            else f'{args.anatomies} {args.family} anatomies of seed {args.seed}')
    print(f'make eval: {what}, {args.jobs} jobs; navigator goal timeout '
          f'{args.timeout:.0f} s, wall force limit {MAX_WALL_FORCE} N; baseline leg limit '
          f'{args.baseline_leg_limit:.0f} s{reduced}, or {args.baseline_settle:.0f} s held uncounted at the '
          f'planned pose', flush=True)
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    tasks = [(dict(anatomy, targets=args.targets) if args.targets else anatomy, args.baseline_leg_limit,
              args.baseline_settle, args.timeout) for anatomy in anatomy_tasks(args)]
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
    print()
    print(format_by_access(records))
    print('times: successful goals; forces, <=2N share, path: goals that moved (not out of reach, not ended at '
          'their first sample)')
    settings = {'goal_timeout_s': args.timeout, 'max_wall_force_n': MAX_WALL_FORCE,
                'baseline_leg_limit_s': args.baseline_leg_limit, 'baseline_settle_s': args.baseline_settle,
                'jobs': args.jobs, 'family': None if args.scene else args.family, 'scene_files': args.scene,
                'anatomy_wall_s': {item[0]['index']: round(item[3], 1) for item in done}}
    draw_figures(output / 'figures.png', records, params, NAVIGATOR)
    draw_figures(output / 'figures_baseline.png', records, params, BASELINE)
    wall = wallclock.perf_counter() - started
    write_json(output / 'results.json', results_document(records, params, shafts, args.seed, len(tasks),
                                                         ['python', '-m', 'catheter_evaluation.evaluate'] + list(argv), settings, wall))
    print(f'wrote {output / "results.json"}, {output / "figures.png"}, {output / "figures_baseline.png"}')
    print(f'wall time {wall:.0f} s ({wall / 60:.1f} min)')
    return 0


def _progress(item, k, n, started):
    params, _, records, seconds = item
    parts = []
    for access in params.get('accesses', ['']):
        rs = [r for r in records if r.get('access', '') == access]
        marks = ' '.join(f'{r["target"][:5]}:{"ok" if r["success"] else r["outcome"][:4]}' for r in rs
                         if r['method'] == NAVIGATOR)
        base = [r['success'] for r in rs if r['method'] == BASELINE]
        parts.append(f'{access or "no access"}: navigator {marks}; baseline {sum(base)}/{len(base)}')
    print(f'[{k}/{n}] anatomy {params["index"]}: {"; ".join(parts)} '
          f'({seconds:.0f} s; {wallclock.perf_counter() - started:.0f} s total)', flush=True)


if __name__ == '__main__':
    sys.exit(main())
