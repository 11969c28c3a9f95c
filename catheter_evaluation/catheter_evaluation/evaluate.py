"""The navigator, its ablation and a kinematic baseline on generated and bundled aortas (``make eval``). No rclpy.

For each of ``--anatomies`` seeded anatomies of every ``--family``
(``anatomies.py``: normal, aaa and fevar by default; ``--seed``) and each
bundled scene (``BUNDLED_SCENES``; ``--no-bundled`` leaves them out), or
each of a lab's own scene files instead (``--scene FILE...``), one pool task
(``runner.run_anatomy``): the planning query, then on every access the scene
allows in turn (from the groin, from above) the planner's goals on one
continuous physical session, a control attempt of each target it calls out
of reach, the reactive entry alone (the ablation) and the kinematic baseline
(``baseline.py``: ``--baseline-leg-limit``, ``--baseline-settle``), each on
the same physical catheter reset. Then the statistics over every goal's
record (``statistics.py``) as one table per family and access, the reasons
tallied, each family's recommended access, the wall time per method, and
the files (``report.py``). ``--quick``: a few anatomies of each family and
the bundled scenes, in minutes.

Writes ``results.json`` (every goal's record, the anatomies' parameters,
seed, N, the command line, the seconds per method) and per family
``figures_<family>.png`` (front views, x-z, of every anatomy with the
planner's tip path per goal, coloured by outcome) and
``figures_<family>_baseline.png`` (the same for the baseline) to ``--output``.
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
from catheter_evaluation.records import BASELINE, CONTROL, PLANNER, REACTIVE  # noqa: E402
from catheter_evaluation.report import (draw_figures, format_tables, format_wall_times,  # noqa: E402
                                        results_document, write_json)
from catheter_evaluation.runner import (CONTROL_TIMEOUT_FACTOR, GOAL_TIMEOUT, MAX_WALL_FORCE,  # noqa: E402
                                        RunOptions, run_anatomy)

DEFAULT_ANATOMIES = 30    # of each family
# The first N anatomies of each family that a method beside the planner runs on, to bring the default run near
# 30 minutes on 2 cores (None: all). Processor seconds per anatomy and access on that machine: a control about
# 50 (each OUT_OF_REACH gets one), the reactive entry 13-25, the baseline 1-7, the planner 8-25, the physics'
# build 4-10 (the README's "The time it takes"): the planner, its builds and the query on all 30 of each
# family already take about 4000 of them.
SUBSETS = {'reactive': 5, 'control': 1, 'baseline': 5}
QUICK_SUBSETS = {'control': 0}   # --quick: every method on its anatomies and the bundled scenes, but no control
_UNSET = -1


BUNDLED_SCENES = ('cranial_phantom', 'aaa', 'aaa_fevar')   # in every run but --no-bundled and --scene
BUNDLED = 'bundled'     # their family in the tables
SCENE_FILES = 'scenes'  # a lab's files' (--scene)
# --quick: this many anatomies of each family (the first of the full run's: the same seed), every method on
# each, and the bundled scenes
QUICK_ANATOMIES = 2


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make eval', description=__doc__.split('\n')[0])
    parser.add_argument('--anatomies', type=int, default=None,
                        help=f'how many anatomies of each family (default 30; --quick {QUICK_ANATOMIES})')
    parser.add_argument('--seed', type=int, default=anatomies.DEFAULT_SEED,
                        help=f'the anatomies\' seed (default {anatomies.DEFAULT_SEED})')
    parser.add_argument('--family', nargs='+', choices=anatomies.FAMILIES, default=list(anatomies.FAMILIES),
                        help='the generated anatomies\' families (default: all of them)')
    parser.add_argument('--no-bundled', action='store_true',
                        help=f'leave out the bundled scenes {", ".join(BUNDLED_SCENES)}')
    parser.add_argument('--quick', action='store_true',
                        help=f'{QUICK_ANATOMIES} anatomies of each family and the bundled scenes, every method on each')
    parser.add_argument('--scene', nargs='+', metavar='FILE', default=None,
                        help='evaluate these scene files (or bundled names) instead of generated anatomies '
                             'and the bundled scenes')
    parser.add_argument('--targets', nargs='+', metavar='NAME', default=None,
                        help='cannulate only these of each scene\'s targets (default: all of them)')
    for method, what in (('reactive', 'the reactive entry alone (the ablation)'),
                         ('control', 'control attempts of the planner\'s OUT_OF_REACH'),
                         ('baseline', 'the kinematic baseline')):
        parser.add_argument(f'--{method}-anatomies', type=int, default=_UNSET, metavar='N',
                            help=f'{what} on the first N anatomies of each family only (default '
                                 f'{SUBSETS.get(method, "all")}, the bundled scenes all; --quick: '
                                 f'{QUICK_SUBSETS.get(method, "all")}, the bundled scenes too)')
    parser.add_argument('--jobs', type=int, default=2, help='processes, one anatomy per task (default 2)')
    parser.add_argument('--output', default='build/eval', help='directory for results.json and the figures')
    parser.add_argument('--baseline-leg-limit', type=float, default=BASELINE_LEG_LIMIT,
                        help=f's the baseline may wait at a planned pose for the target (default {BASELINE_LEG_LIMIT:.0f})')
    parser.add_argument('--baseline-settle', type=float, default=BASELINE_SETTLE,
                        help=f's held uncounted at the planned pose before a baseline leg fails '
                             f'(default {BASELINE_SETTLE:.0f})')
    parser.add_argument('--timeout', type=float, default=GOAL_TIMEOUT,
                        help=f's per navigator goal (default {GOAL_TIMEOUT:.0f}; a control\'s: twice it)')
    args = parser.parse_args(argv)
    if args.anatomies is None:
        args.anatomies = QUICK_ANATOMIES if args.quick else DEFAULT_ANATOMIES
    for method in ('reactive', 'control', 'baseline'):
        if getattr(args, f'{method}_anatomies') == _UNSET:
            setattr(args, f'{method}_anatomies', (QUICK_SUBSETS if args.quick else SUBSETS).get(method))
    subsets = [getattr(args, f'{m}_anatomies') for m in ('reactive', 'control', 'baseline')]
    if args.anatomies < 0 or args.jobs < 1 or any(n is not None and n < 0 for n in subsets):
        parser.error('--anatomies and --*-anatomies must be >= 0 and --jobs >= 1')
    args.family = list(dict.fromkeys(args.family))
    return args


def anatomy_tasks(args):
    """The anatomies to run: the scene files; or ``--anatomies`` of each ``--family`` and ``--seed``, and the
    bundled scenes."""
    if args.scene:
        return [{'scene_file': path, 'index': i, 'family': SCENE_FILES} for i, path in enumerate(args.scene)]
    tasks = [{'family': family, 'seed': args.seed, 'index': i} for family in args.family
             for i in range(args.anatomies)]
    if not args.no_bundled:
        tasks += [{'scene_file': name, 'index': i, 'family': BUNDLED} for i, name in enumerate(BUNDLED_SCENES)]
    return tasks


def methods_for(args, anatomy):
    """The methods ``anatomy`` runs: every one, but those whose --*-anatomies leave it out (a scene file's
    all of them, but with --quick)."""
    methods = [PLANNER]
    for method in (REACTIVE, CONTROL, BASELINE):
        subset = None if 'scene_file' in anatomy and not args.quick else getattr(args, f'{method}_anatomies')
        if subset is None or anatomy['index'] < subset:
            methods.append(method)
    return tuple(methods)


def targets_of(anatomy):
    """The names of the targets of ``anatomy`` (a scene file's, or its family's)."""
    if 'scene_file' in anatomy:
        from catheter_evaluation.runner import scene_data
        return [b.get('name') for b in scene_data(anatomy).get('branches') or []
                if isinstance(b, dict) and b.get('target', True)]
    return list(anatomies.FAMILY_TARGETS[anatomy['family']])


def check_tasks(args):
    """A ValueError naming the scene file or target that cannot be run, before any anatomy runs."""
    from catheter_evaluation.runner import access_names, only_targets, scene_data
    if args.scene:
        for anatomy in anatomy_tasks(args):
            access_names(only_targets(scene_data(anatomy), args.targets))
    elif args.targets:
        known = set().union(*(anatomies.FAMILY_TARGETS[f] for f in args.family))
        missing = [t for t in args.targets if t not in known]
        if missing:
            raise ValueError(f'--targets: {missing} are not targets of the {"/".join(args.family)} '
                             f'famil{"ies" if len(args.family) > 1 else "y"} {sorted(known)}')


def with_targets(args, anatomy):
    """``anatomy`` with the --targets it has (a family or bundled scene without any of them: None, not run)."""
    if not args.targets:
        return anatomy
    if args.scene:
        return dict(anatomy, targets=args.targets)
    own = [t for t in args.targets if t in targets_of(anatomy)]
    return dict(anatomy, targets=own) if own else None


def _subset_words(args):
    parts = []
    for method in ('reactive', 'control', 'baseline'):
        n = getattr(args, f'{method}_anatomies')
        if n is not None and (n < args.anatomies or args.quick) and not args.scene:
            parts.append(f'{method} on {"none" if n == 0 else f"the first {n}"} of each family'
                         + (' and the bundled scenes' if args.quick and not args.no_bundled else ''))
    return ('; ' + ', '.join(parts) + ' only (to fit the time budget)') if parts else ''


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    try:
        check_tasks(args)
    except ValueError as exc:
        print(f'make eval: {exc}', file=sys.stderr)
        return 2
    started = wallclock.perf_counter()
    reduced = '' if args.baseline_leg_limit >= args.timeout else \
        f' (REDUCED from {args.timeout:.0f} s to fit the time budget)'
    if args.scene:
        what = f'{len(args.scene)} scene files'
    else:
        what = f'{args.anatomies} anatomies of each of {", ".join(args.family)} (seed {args.seed})' + (
            '' if args.no_bundled else f' and the bundled scenes {", ".join(BUNDLED_SCENES)}')
    print(f'make eval{" --quick" if args.quick else ""}: {what}, {args.jobs} jobs; navigator goal timeout '
          f'{args.timeout:.0f} s (a control {CONTROL_TIMEOUT_FACTOR * args.timeout:.0f} s), wall force limit '
          f'{MAX_WALL_FORCE} N; baseline leg limit {args.baseline_leg_limit:.0f} s{reduced}, or '
          f'{args.baseline_settle:.0f} s held uncounted at the planned pose{_subset_words(args)}', flush=True)
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    tasks = [(chosen, RunOptions(args.timeout, args.baseline_leg_limit, args.baseline_settle,
                                 methods_for(args, anatomy)))
             for anatomy in anatomy_tasks(args) for chosen in [with_targets(args, anatomy)] if chosen is not None]
    # the costliest first (two accesses, every method), so that no long task is left for the end
    tasks.sort(key=lambda task: (-len(task[1].methods), task[0].get('family') in ('normal', BUNDLED)))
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
    done.sort(key=lambda item: _family_order(args, (item[0].get('family', ''), item[0]['index'])))
    params = [item[0] for item in done]
    shafts = {(item[0].get('family', ''), item[0]['index']): item[1] for item in done}
    records = [r for item in done for r in item[2]]
    seconds = {}
    for item in done:
        for name, (wall_s, cpu_s) in item[4].items():
            spent = seconds.setdefault(name, [0.0, 0.0])
            spent[0] += wall_s
            spent[1] += cpu_s
    print()
    print(format_tables(records))
    print('in reach: every target but a true OUT_OF_REACH (its control, and every other method, did not enter '
          'it) or an unchecked one (no control ran); success over the targets in reach; times: successful goals; '
          'forces, <=2N share, path: goals that moved (not out of reach, not ended at their first sample); '
          'pred/meas: the plan\'s predicted largest force and time over the measured, median over its entries')
    settings = {'goal_timeout_s': args.timeout, 'control_timeout_s': CONTROL_TIMEOUT_FACTOR * args.timeout,
                'max_wall_force_n': MAX_WALL_FORCE,
                'baseline_leg_limit_s': args.baseline_leg_limit, 'baseline_settle_s': args.baseline_settle,
                'jobs': args.jobs, 'quick': args.quick, 'families': None if args.scene else args.family,
                'bundled_scenes': [] if args.scene or args.no_bundled else list(BUNDLED_SCENES),
                'scene_files': args.scene,
                'subsets': {m: getattr(args, f'{m}_anatomies') for m in ('reactive', 'control', 'baseline')},
                'anatomy_wall_s': [[item[0].get('family', ''), item[0]['index'], round(item[3], 1)] for item in done]}
    figures = []
    for family in dict.fromkeys(p.get('family', '') for p in params):
        ps = [p for p in params if p.get('family', '') == family]
        rs = [r for r in records if r.get('family', '') == family]
        for method, suffix in ((PLANNER, ''), (BASELINE, '_baseline')):
            figures.append(output / f'figures_{family}{suffix}.png')
            draw_figures(figures[-1], rs, ps, method)
    wall = wallclock.perf_counter() - started
    write_json(output / 'results.json', results_document(
        records, params, shafts, args.seed, len(tasks), ['python', '-m', 'catheter_evaluation.evaluate'] + list(argv),
        settings, wall, seconds))
    print(f'wrote {output / "results.json"}' + ''.join(f', {f}' for f in figures))
    print(format_wall_times(seconds, wall))
    return 0


def _family_order(args, key):
    family, index = key
    families = list(args.family) + [BUNDLED, SCENE_FILES]
    return (families.index(family) if family in families else len(families), index)


def _progress(item, k, n, started):
    params, _, records, seconds, _ = item
    parts = []
    for access in params.get('accesses', ['']):
        rs = [r for r in records if r.get('access', '') == access]
        marks = ' '.join(f'{r["target"][:5]}:{"ok" if r["success"] else r["outcome"][:4]}' for r in rs
                         if r['method'] == PLANNER)
        others = '; '.join(f'{m} {sum(r["success"] for r in ms)}/{len(ms)}' for m in (CONTROL, REACTIVE, BASELINE)
                           for ms in [[r for r in rs if r['method'] == m]] if ms)
        parts.append(f'{access or "no access"}: planner {marks}' + (f'; {others}' if others else ''))
    label = params.get('scene_file') or params.get('family', '')
    print(f'[{k}/{n}] {label} {params["index"]}: {"; ".join(parts)} '
          f'({seconds:.0f} s; {wallclock.perf_counter() - started:.0f} s total)', flush=True)


if __name__ == '__main__':
    sys.exit(main())
