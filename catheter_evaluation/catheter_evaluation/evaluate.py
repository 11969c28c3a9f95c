"""The navigator against the kinematic baseline on generated aortas (``make eval``). No rclpy.

For each of ``--anatomies`` seeded anatomies (``anatomies.py``; ``--seed``):

- **navigator**: the Cannulator (default CannulationSettings) cannulates the
  four targets in order (left renal, right renal, SMA, IMA) on one
  continuous physical session, as in the demo (the catheter stays where the
  last goal left it), each goal through ``offline.run_goal`` (timeout 60 s,
  the 1 N wall force limit);
- **baseline**: on the same physical catheter reset to its start (as built), the
  kinematic plan without tip feedback (``ScriptedOperator(plan_session(...))``
  stepped without a tip pose: the old kinematic operator), scored by
  TaskTracker with the lumen rule: a target is a success when the tracker
  counted it. A target no kinematic pose reaches (plan_session's ValueError)
  is out of reach for it. Its operator waits at the planned pose until the
  target is counted: a leg that is not counted once the operator has held
  there ``--baseline-settle`` s (1 s: without tip feedback nothing moves any
  more; 1, 2, 5 and 60 s gave the same outcomes on the bundled aorta), or
  within ``--baseline-leg-limit`` s (10 s, reduced from the navigator's 60 s
  timeout to fit the time budget: see BASELINE_LEG_LIMIT), fails, and the
  operator is let go on to the next.

Legs and goals: a navigator goal runs from its ``begin`` (backing out of the
last branch included) to its outcome; a baseline leg from the operator taking
up the target (backing out of the last one included) to the tracker counting
it, or the leg limit. Times are simulated seconds.

The physical catheter is the bundled one (config/physics.yaml) but for the
passive shaft's modelled length: in a wider aorta the iliac's ostium is
further out and the stage must stay inside the iliac, so the shaft is made
as long as the insertion limits need (``shaft_length_for``: 0.15 m, or up to
0.16 m for the widest aortas); each anatomy's shaft is in results.json.

Writes ``results.json`` (every goal's record, the anatomies' parameters,
seed, N, the command line) and ``figures.png`` (front views, x-z, of every
anatomy with the navigator's tip path per goal, coloured by outcome) and
``figures_baseline.png`` (the same for the baseline) to ``--output``.
"""

import os

for _name in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):   # one core per process
    os.environ.setdefault(_name, '1')

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import re  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time as wallclock  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from catheter_navigation.cannulation import Outcome  # noqa: E402
from catheter_navigation.goal_record import GoalRecord  # noqa: E402
from catheter_evaluation import anatomies  # noqa: E402

NAVIGATOR, BASELINE = 'navigator', 'baseline'
GOAL_TIMEOUT = 60.0          # s per navigator goal
MAX_WALL_FORCE = 1.0         # N: the navigator's goal limit (run_goal's default)
# s per baseline leg: reduced from the navigator's 60 s to fit make eval's 15 minutes on 2 cores (with
# 60 s and a 2 s hold the defaults took 16.8 min; the baseline's successes all came within 8.2 s of
# their leg's start, and no leg was counted later, with 60 s either)
BASELINE_LEG_LIMIT = 10.0
# s: a baseline leg whose operator holds at the planned pose this long uncounted fails (without tip
# feedback nothing moves from then on: waiting out the leg limit there only costs wall time)
BASELINE_SETTLE = 1.0
PATH_EVERY = 10              # samples (0.1 s) between the stored tip path's points
GROUPS = ('renal', 'SMA', 'IMA', 'all')


# -- one goal's record -----------------------------------------------------

def goal_record(result, anatomy, method, path=(), log=()):
    """The JSON-able record of one goal: an offline.GoalResult-like ``result`` (outcome an Outcome)."""
    def number(x):
        return None if x is None or not math.isfinite(x) else float(x)
    return {'anatomy': int(anatomy), 'method': method, 'target': result.target,
            'type': anatomies.BRANCH_TYPES.get(result.target, result.target),
            'outcome': Outcome(result.outcome).name, 'success': Outcome(result.outcome) is Outcome.NONE,
            'message': result.message, 'reason': reason_kind(Outcome(result.outcome), result.message, result.time),
            'time': number(result.time), 'path_length': number(result.path_length),
            'max_wall_force': number(result.max_wall_force), 'mean_wall_force': number(result.mean_wall_force),
            'safe_share': number(result.safe_share), 'depth_past_ostium': number(result.depth_past_ostium),
            'heading_error_deg': number(math.degrees(result.heading_error)
                                        if math.isfinite(result.heading_error) else float('nan')),
            'attempts': int(result.attempts), 'max_penetration': number(result.max_penetration),
            'path_mm': [[round(1e3 * float(c), 1) for c in p] for p in path], 'log': list(log)}


# Why a goal did not succeed, from its message: (substring, short reason), the first that matches.
_REASONS = (
    ('more than the bends can turn', 'take-off angle beyond the bends'),
    ("stage's travel ends", 'ostium beyond the stage'),
    ('no way in starts within', 'no start within the stage'),
    ('no pose within the bend and insertion limits', 'no kinematic pose enters it'),
    ('did not drop into the ostium', 'tip did not drop into the ostium'),
    ('fell out of the ostium', 'tip fell out while turning'),
    ('the tip left the branch', 'tip left the branch advancing'),
    ('short of the goal', 'in, but short of the entry rule'),
    ('into a wall', 'tip went into a wall'),
    (' N on a wall', 'wall force limit'),
    ('not at the planned pose', 'leg limit before the planned pose'),
    ('the lumen rule fails (backbone', 'tip in, backbone in a wall'),
    ('the lumen rule fails (contact', 'tip in, contact in a wall'),
    ('deg off (tolerance', 'tip in, heading off'),
    ('tip not in the branch', 'tip not in the branch'),
    ('not in ', 'timeout'),
)


def reason_kind(outcome, message, time=None):
    """A short reason for a goal's outcome ('' for a success); ``time``: s the goal ran."""
    if outcome is Outcome.NONE:
        return ''
    if outcome is Outcome.WALL_FORCE_EXCEEDED and time is not None and time < 0.05:
        return 'force > limit at the start (left by the last goal)'
    phase = re.search(r' N on a wall in (\w+)', message)
    if outcome is Outcome.WALL_FORCE_EXCEEDED and phase:
        return f'wall force limit in {phase.group(1)}'
    for key, short in _REASONS:
        if key in message:
            return short
    return outcome.name.lower()


# -- the physical sessions (run in the pool's processes) ----------------------

def shaft_length_for(scene, properties, step=0.01):
    """m: the bundled shaft's length, or longer (in ``step``) as ``scene``'s highest insertion needs."""
    from catheter_sim.physics.access import AccessPath
    length = properties.shaft_length
    if not scene.access:
        return length
    deficit = scene.insertion_limits[1] - AccessPath(scene, length).highest_insertion()
    if deficit > 0.0:
        length += step * math.ceil((deficit + 1e-9) / step)
    return round(length, 6)


def physical_catheter(scene):
    from catheter_kinematics.robot import default
    from catheter_sim.physics.properties import load_properties
    from catheter_sim.physics.simulation import PhysicalCatheter
    robot = default()
    properties = load_properties(robot.n_segments)
    properties = dataclasses.replace(properties, shaft_length=shaft_length_for(scene, properties))
    return PhysicalCatheter(robot, properties, scene), properties.shaft_length


def run_navigator(scene, anatomy, timeout=GOAL_TIMEOUT, physical=None):
    """The four goals on one physical session (``physical``, or a new one of ``scene``); their records."""
    from catheter_navigation.cannulation import Cannulator
    from catheter_evaluation.offline import OfflineLoop, run_goal

    class RecordingLoop(OfflineLoop):
        """OfflineLoop keeping the tip's positions."""
        def __init__(self, physical, vessel_map):
            self.steps, self.path = 0, []
            super().__init__(physical, vessel_map)

        def advance(self, bend, insertion_rate):
            super().advance(bend, insertion_rate)
            self.steps += 1
            if self.steps % PATH_EVERY == 0:
                self.path.append(self.sample.tip_pose[:3, 3].copy())

    if physical is None:
        physical, _ = physical_catheter(scene)
    loop = RecordingLoop(physical, scene)
    lines = []
    cannulator = Cannulator(loop.model, scene, log=lines.append)
    records = []
    for target in anatomies.TARGETS:
        loop.path, lines[:] = [loop.sample.tip_pose[:3, 3].copy()], []
        result = run_goal(loop, cannulator, target, timeout=timeout, max_wall_force=MAX_WALL_FORCE)
        if result.outcome is not Outcome.OUT_OF_REACH:
            loop.path.append(loop.sample.tip_pose[:3, 3].copy())
        else:
            loop.path = []
        records.append(goal_record(result, anatomy, NAVIGATOR, loop.path, lines))
    return records


def baseline_plan(model, scene):
    """(waypoints, {target: why}): plan_session on ``scene`` less the targets no kinematic pose reaches."""
    from catheter_bringup.scripted.scripted_operator import plan_session
    planning, unreachable = scene, {}
    while True:
        try:
            return plan_session(model, planning), unreachable
        except ValueError as exc:
            name = str(exc).split(':')[0]
            if name in unreachable or name not in [b.name for b in planning.branches if b.target]:
                raise
            unreachable[name] = str(exc)
            planning = dataclasses.replace(planning, branches=tuple(
                dataclasses.replace(b, target=False) if b.name == name else b for b in planning.branches))


def run_baseline(scene, anatomy, leg_limit=BASELINE_LEG_LIMIT, settle=BASELINE_SETTLE, physical=None):
    """The kinematic plan without tip feedback on a fresh physical session; the four targets' records.

    ``physical``: a physical catheter of ``scene`` to reset to its start (straight at insertion 0, at
    rest, time 0: as built, without building its walls again), or None for a new one.
    """
    from catheter_navigation.lumen import branch_coordinates, heading_error
    from catheter_evaluation.offline import DT, GoalResult
    from catheter_bringup.scoring.tasks import TaskTracker
    from catheter_bringup.scripted.scripted_operator import Phase, ScriptedOperator

    if physical is None:
        physical, _ = physical_catheter(scene)
    else:
        physical.engine.reset(0.0)
    model = physical.kinematics
    waypoints, unreachable = baseline_plan(model, scene)
    operator = ScriptedOperator(waypoints)
    tracker = TaskTracker(scene)
    branches = {b.name: b for b in scene.branches}
    q, insertion, now = np.zeros(model.n_dof), 0.0, 0.0
    sample = physical.step(model.racks_from_configuration(q), insertion, DT)
    legs = {}              # target -> {'record', 'penetration', 'path', 'start', 'end', 'pose'}
    let_go = set()         # targets whose leg limit passed: the operator is told they were reached
    steps, current = 0, None
    while operator.phase is not Phase.DONE:
        target = operator.current.target
        if target != current:
            if current is not None:
                legs[current]['end'] = now
            legs[target] = {'record': GoalRecord(now), 'penetration': 0.0, 'path': [], 'start': now,
                            'holding_since': None}
            current = target
        leg = legs[target]
        pose, backbone = sample.tip_pose, sample.backbone_points
        force = max((c.force for c in sample.contacts if c.wall != scene.access), default=0.0)
        penetration = max((c.penetration for c in sample.contacts), default=0.0)
        leg['record'].add_tip(pose[:3, 3])
        leg['record'].add_force(force)
        leg['penetration'] = max(leg['penetration'], max((c.penetration for c in sample.contacts
                                                          if c.wall != scene.access), default=0.0))
        if steps % PATH_EVERY == 0:
            leg['path'].append(pose[:3, 3].copy())
        tracker.record_contact(force, penetration)
        tracker.update(now, pose[:3, 3], pose[:3, 2], backbone, penetration)
        if operator.phase is Phase.DWELL and leg['holding_since'] is None:
            leg['holding_since'] = now
        holding = now - leg['holding_since'] if leg['holding_since'] is not None else 0.0
        if target not in tracker.reached and target not in let_go \
                and (now - leg['start'] > leg_limit or holding > settle):
            let_go.add(target)
            leg['pose'] = pose.copy()
            leg['why'] = (f'held {holding:.0f} s at the planned pose' if leg['holding_since'] is not None
                          else f'not at the planned pose in {leg_limit:.0f} s') \
                + ', ' + _why_not_counted(scene, branches[target], pose, backbone, penetration)
        if target in tracker.reached and 'pose' not in leg:
            leg['pose'] = pose.copy()
        bend, insertion_rate = operator.step(now, q, insertion, set(tracker.reached) | let_go)
        q = model.within_bend_limits(q + bend * DT)
        insertion = float(np.clip(insertion + insertion_rate * DT, *scene.insertion_limits))
        sample = physical.step(model.racks_from_configuration(q), insertion, DT)
        now += DT
        steps += 1
    if current is not None:
        legs[current]['end'] = now
    records = []
    for target in anatomies.TARGETS:
        if target in unreachable:
            result = GoalResult(target, Outcome.OUT_OF_REACH, unreachable[target], 0.0, 0.0, 0.0, 0.0, 1.0,
                                float('nan'), float('nan'), 0, 0.0)
            records.append(goal_record(result, anatomy, BASELINE))
            continue
        leg = legs[target]
        record, branch = leg['record'], branches[target]
        pose = leg.get('pose', sample.tip_pose)
        s, _ = branch_coordinates(branch, pose[:3, 3])
        if target in tracker.reached:
            outcome, message = Outcome.NONE, ''
            elapsed = max(0.0, tracker.reached[target] - leg['start'])
            max_force, _ = tracker.wall_maxima(target)
        else:
            outcome = Outcome.TIMEOUT
            message = f'{target}: not counted by the tracker: {leg.get("why", "the session ended")}'
            elapsed = leg['end'] - leg['start']
            max_force = record.max_force
        result = GoalResult(target, outcome, message, elapsed, record.path_length, max_force, record.mean_force,
                            record.safe_share, s - branch.ostium, heading_error(pose[:3, 2], branch.direction),
                            1, leg['penetration'])
        records.append(goal_record(result, anatomy, BASELINE, leg['path']))
    return records


def _why_not_counted(scene, branch, pose, backbone, penetration):
    """Why TaskTracker does not count ``branch`` with the tip at ``pose``: which of its rules fails."""
    from catheter_navigation.lumen import branch_coordinates, branch_entered, heading_error
    from catheter_bringup.scoring.tasks import WALL_TOLERANCE, backbone_wall_depth
    tip, heading = pose[:3, 3], pose[:3, 2]
    if branch_entered(branch, tip, heading, scene.heading_tolerance):
        depth = backbone_wall_depth(scene, backbone)
        if depth > WALL_TOLERANCE:
            return f'tip in, the lumen rule fails (backbone {depth * 1e3:.1f} mm into a wall)'
        return f'tip in, the lumen rule fails (contact {penetration * 1e3:.1f} mm into a wall)'
    s, radial = branch_coordinates(branch, tip)
    if branch.ostium <= s <= branch.ostium + branch.length and radial <= branch.radius:
        return (f'tip in the lumen, heading {math.degrees(heading_error(heading, branch.direction)):.0f} deg '
                f'off (tolerance {math.degrees(scene.heading_tolerance):.0f})')
    return f'tip not in the branch ({(s - branch.ostium) * 1e3:.0f} mm past the ostium, {radial * 1e3:.1f} mm off axis)'


def run_anatomy(task):
    """One anatomy (a pool task): (parameters, shaft length, records, wall seconds)."""
    seed, index, leg_limit, settle, timeout = task
    start = wallclock.perf_counter()
    params = anatomies.parameters(seed, index)
    scene = anatomies.generate(seed, index)
    physical, shaft = physical_catheter(scene)
    records = run_navigator(scene, index, timeout, physical) + run_baseline(scene, index, leg_limit, settle, physical)
    return params, shaft, records, wallclock.perf_counter() - start


# -- the statistics ----------------------------------------------------------

def wilson(successes, n, z=1.96):
    """(low, high) of the Wilson score interval of a proportion ((nan, nan) for n = 0)."""
    if n == 0:
        return float('nan'), float('nan')
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def _median(values):
    return statistics.median(values) if values else float('nan')


def _max(values):
    return max(values) if values else float('nan')


def _mean(values):
    return statistics.fmean(values) if values else float('nan')


def tally(records):
    """{reason: count} of ``records``, most frequent first."""
    counts = {}
    for r in records:
        counts[r['reason']] = counts.get(r['reason'], 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def summarize(records):
    """{(group, method): statistics} over the goal records; groups GROUPS, methods navigator and baseline.

    Success is over every goal (out of reach counts as a failure). Times are over the successful
    goals; forces, safe share and path length over the goals that moved (``moved``: not out of
    reach, and not ended at their first sample, as a navigator goal does that starts with the last
    one's wall force over the limit): the largest per-goal maximum, the median of per-goal maxima,
    the mean of per-goal means, the mean of per-goal safe shares.
    """
    summary = {}
    for group in GROUPS:
        for method in (NAVIGATOR, BASELINE):
            rs = [r for r in records if r['method'] == method and (group == 'all' or r['type'] == group)]
            ran = [r for r in rs if r['outcome'] != 'OUT_OF_REACH' and (r['time'] or 0.0) > 0.0]
            ok = [r for r in rs if r['success']]
            out = [r for r in rs if r['outcome'] == 'OUT_OF_REACH']
            low, high = wilson(len(ok), len(rs))
            summary[(group, method)] = {
                'n': len(rs), 'successes': len(ok), 'success_rate': len(ok) / len(rs) if rs else float('nan'),
                'wilson95': (low, high), 'out_of_reach': len(out), 'out_of_reach_reasons': tally(out),
                'moved': len(ran),
                'failure_reasons': tally([r for r in rs if r['outcome'] != 'OUT_OF_REACH' and not r['success']]),
                'failed_attempts': tally([{'reason': reason_kind(Outcome.GAVE_UP, line)}
                                          for r in rs for line in r.get('log', ()) if 'failed:' in line]),
                'time_median': _median([r['time'] for r in ok]), 'time_max': _max([r['time'] for r in ok]),
                'force_max': _max([r['max_wall_force'] for r in ran]),
                'force_max_median': _median([r['max_wall_force'] for r in ran]),
                'force_mean': _mean([r['mean_wall_force'] for r in ran]),
                'safe_share': _mean([r['safe_share'] for r in ran]),
                'path_median': _median([r['path_length'] for r in ran]),
            }
    return summary


def _f(value, spec):
    return '-' if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def format_table(summary):
    """The table: a row per statistic, a column per (branch type, method)."""
    columns = [(g, m) for g in GROUPS for m in (NAVIGATOR, BASELINE)]
    width = 13
    rows = [
        ('N', lambda s: str(s['n'])),
        ('success', lambda s: f'{s["successes"]} ({_f(100 * s["success_rate"], ".0f")}%)'),
        ('  Wilson 95%', lambda s: f'{_f(100 * s["wilson95"][0], ".0f")}-{_f(100 * s["wilson95"][1], ".0f")}%'),
        ('out of reach', lambda s: str(s['out_of_reach'])),
        ('moved', lambda s: str(s['moved'])),
        ('time med s', lambda s: _f(s['time_median'], '.1f')),
        ('time max s', lambda s: _f(s['time_max'], '.1f')),
        ('Fmax max N', lambda s: _f(s['force_max'], '.2f')),
        ('Fmax med N', lambda s: _f(s['force_max_median'], '.2f')),
        ('Fmean N', lambda s: _f(s['force_mean'], '.3f')),
        ('<=2N share', lambda s: _f(s['safe_share'], '.3f')),
        ('path med mm', lambda s: _f(1e3 * s['path_median'], '.0f')),
    ]
    label = 14
    lines = [' ' * label + ''.join(f'{g:<{2 * width}}' for g in GROUPS),
             ' ' * label + ''.join(f'{"nav" if m == NAVIGATOR else "base":<{width}}' for _, m in columns)]
    for name, cell in rows:
        lines.append(f'{name:<{label}}' + ''.join(f'{cell(summary[c]):<{width}}' for c in columns))
    return '\n'.join(line.rstrip() for line in lines)


def format_reasons(summary):
    """Out-of-reach and failure reasons tallied, per method and branch type."""
    lines = []
    for method in (NAVIGATOR, BASELINE):
        for key, title in (('out_of_reach_reasons', 'out of reach'), ('failure_reasons', 'failed'),
                           ('failed_attempts', 'failed attempts (goals retry: up to 3)')):
            if method == BASELINE and key == 'failed_attempts':
                continue
            parts = []
            for group in GROUPS[:-1]:
                reasons = summary[(group, method)][key]
                if reasons:
                    parts.append(f'{group}: ' + ', '.join(f'{why} {n}' for why, n in reasons.items()))
            lines.append(f'{method} {title}: ' + ('; '.join(parts) if parts else 'none'))
    return '\n'.join(lines)


def results_document(records, params, shafts, seed, n, argv, settings, wall_time=None):
    """What results.json holds."""
    summary = summarize(records)
    return {'seed': seed, 'n_anatomies': n, 'command_line': list(argv), 'settings': settings,
            'wall_time_s': wall_time, 'anatomies': [dict(p, shaft_length=shafts.get(p['index'])) for p in params],
            'summary': {f'{g}/{m}': s for (g, m), s in summary.items()}, 'goals': records}


def write_json(path, document):
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {str(k): clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    Path(path).write_text(json.dumps(clean(document), indent=1))


# -- the figures -------------------------------------------------------------

OUTCOME_COLOURS = {'NONE': 'tab:green', 'GAVE_UP': 'tab:red', 'TIMEOUT': 'tab:orange',
                   'WALL_FORCE_EXCEEDED': 'tab:purple', 'OUT_OF_REACH': '0.6'}
OUTCOME_LABELS = {'NONE': 'entered', 'GAVE_UP': 'gave up', 'TIMEOUT': 'timeout',
                  'WALL_FORCE_EXCEEDED': 'wall force > 1 N', 'OUT_OF_REACH': 'out of reach (no path)'}


def _outline(ax, start, direction, length, radius, **style):
    """A tube's outline projected on x-z (mm)."""
    d = np.array([direction[0], direction[2]])
    norm = np.linalg.norm(d)
    p0 = 1e3 * np.array([start[0], start[2]])
    p1 = p0 + 1e3 * length * d
    side = np.array([-d[1], d[0]]) / norm if norm > 1e-9 else np.array([1.0, 0.0])
    for sign in (-1, 1):
        a, b = p0 + sign * 1e3 * radius * side, p1 + sign * 1e3 * radius * side
        ax.plot([a[0], b[0]], [a[1], b[1]], **style)


def draw_figures(path, records, params, method=NAVIGATOR):
    """A grid of front views (x-z), one per anatomy: the lumens and the tip path of every goal."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    n = len(params)
    cols = min(6, max(1, n))
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 3.3 * rows + 0.6), squeeze=False)
    wall = {'color': '0.35', 'lw': 0.6}
    for ax in axes.flat:
        ax.axis('off')
    for k, p in enumerate(params):
        ax = axes.flat[k]
        ax.axis('on')
        scene = anatomies.generate(p['seed'], p['index'])
        aorta = scene.vessels[0]
        r = 1e3 * aorta.radius
        top = 1e3 * aorta.end[2]
        ax.plot([-r, -r], [0, top], **wall)
        ax.plot([r, r], [0, top], **wall)
        goals = {g['target']: g for g in records if g['anatomy'] == p['index'] and g['method'] == method}
        for b in scene.branches:
            _outline(ax, b.origin + b.ostium * b.direction, b.direction, b.length, b.radius, **wall)
            goal = goals.get(b.name)
            if goal is not None:
                end = 1e3 * (b.origin + (b.ostium + 0.5 * b.length) * b.direction)
                ax.text(end[0], end[2], {'renal': 'R', 'SMA': 'S', 'IMA': 'I'}[goal['type']], fontsize=6,
                        color=OUTCOME_COLOURS.get(goal['outcome'], 'k'), ha='center', va='center',
                        fontweight='bold')
        for target in anatomies.TARGETS:
            goal = goals.get(target)
            if goal and goal['path_mm']:
                xyz = np.array(goal['path_mm'])
                ax.plot(xyz[:, 0], xyz[:, 2], color=OUTCOME_COLOURS.get(goal['outcome'], 'k'), lw=0.8, alpha=0.85)
        wins = sum(g['success'] for g in goals.values())
        ax.set_title(f'#{p["index"]}  R{p["aorta_radius"] * 1e3:.0f} mm  {wins}/{len(goals)}', fontsize=7)
        ax.set_xlim(-95, 95)
        ax.set_ylim(-70, 230)
        ax.set_aspect('equal')
        ax.tick_params(labelsize=5, length=2)
    handles = [Line2D([], [], color=c, lw=1.5, label=OUTCOME_LABELS[o]) for o, c in OUTCOME_COLOURS.items()]
    fig.legend(handles=handles, loc='lower center', ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f'{method}: tip paths per goal (front view x-z, mm; R/S/I: renal/SMA/IMA coloured by outcome)',
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 0.98))
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the command -------------------------------------------------------------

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
