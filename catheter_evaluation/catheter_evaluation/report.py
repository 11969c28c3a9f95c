"""What ``make eval`` prints and writes: the table, the reasons, results.json and the figures. No rclpy."""

import json
import math
from pathlib import Path

import numpy as np

from catheter_evaluation.records import BASELINE, COLUMNS, PLANNER, REACTIVE
from catheter_evaluation.statistics import recommended_access, summarize
from catheter_navigation.drawing import circle, drawn_centreline, outline


# -- the table and the document ----------------------------------------------

def _f(value, spec):
    return '-' if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def _groups(summary):
    """The summary's groups in order (GROUPS, with any other branch type before 'all')."""
    return list(dict.fromkeys(g for g, _ in summary))


METHOD_LABELS = {PLANNER: 'plan', REACTIVE: 'react', BASELINE: 'base'}


def _yes_no(value):
    return '-' if value is None else ('yes' if value else 'NO')


def _planner_only(method, text):
    return text if method == PLANNER else '-'


ROWS = (
    ('N', lambda s, m: str(s['n'])),
    ('in reach', lambda s, m: str(s['in_reach'])),
    ('success', lambda s, m: f'{s["successes"]} ({100 * s["success_rate"]:.0f}%)' if s['in_reach'] else '-'),
    ('  Wilson 95%', lambda s, m: f'{100 * s["wilson95"][0]:.0f}-{100 * s["wilson95"][1]:.0f}%'
     if s['in_reach'] else '-'),
    ('  planner', lambda s, m: '-' if m == PLANNER or not s['planner_same_targets'] else
     f'{s["planner_same_successes"]} ({100 * s["planner_same_rate"]:.0f}%)'),
    ('out of reach', lambda s, m: str(s['out_of_reach'])),
    ('  false', lambda s, m: str(s['false_out_of_reach'])),
    ('verdict match', lambda s, m: _planner_only(
        m, f'{s["verdicts_matched"]}/{s["verdicts_checked"]}' if m == PLANNER and s['verdicts_checked'] else '-')),
    ('moved', lambda s, m: str(s['moved'])),
    ('time med s', lambda s, m: _f(s['time_median'], '.1f')),
    ('time max s', lambda s, m: _f(s['time_max'], '.1f')),
    ('Fmax max N', lambda s, m: _f(s['force_max'], '.2f')),
    ('Fmax med N', lambda s, m: _f(s['force_max_median'], '.2f')),
    ('Fmax<=0.5N', lambda s, m: _f(s['force_low_share'], '.2f')),
    ('all <=1.0N', lambda s, m: _yes_no(s['force_all_within_limit'])),
    ('Fmean N', lambda s, m: _f(s['force_mean'], '.3f')),
    ('<=2N share', lambda s, m: _f(s['safe_share'], '.3f')),
    ('path med mm', lambda s, m: _f(1e3 * s['path_median'], '.0f')),
    ('pred/meas F', lambda s, m: _planner_only(m, _f(s.get('predicted_force_ratio_median'), '.2f'))),
    ('pred/meas t', lambda s, m: _planner_only(m, _f(s.get('predicted_time_ratio_median'), '.2f'))),
)
ROW_LABEL, COLUMN = 14, 10   # characters


def format_table(summary):
    """The table: a row per statistic (ROWS), a column per (branch type, method: COLUMNS)."""
    groups = _groups(summary)
    columns = [(g, m) for g in groups for m in COLUMNS]
    lines = [' ' * ROW_LABEL + ''.join(f'{g:<{len(COLUMNS) * COLUMN}}' for g in groups),
             ' ' * ROW_LABEL + ''.join(f'{METHOD_LABELS[m]:<{COLUMN}}' for _, m in columns)]
    for name, cell in ROWS:
        lines.append(f'{name:<{ROW_LABEL}}' + ''.join(f'{cell(summary[c], c[1]):<{COLUMN}}' for c in columns))
    return '\n'.join(line.rstrip() for line in lines)


def _per_group(summary, method, key):
    parts = []
    for group in _groups(summary)[:-1]:
        reasons = summary[(group, method)][key]
        if reasons:
            parts.append(f'{group}: ' + ', '.join(f'{why} {n}' for why, n in reasons.items()))
    return '; '.join(parts) if parts else 'none'


def format_reasons(summary):
    """The controls, then out-of-reach and failure reasons tallied, per method and branch type."""
    every = summary[('all', PLANNER)]
    lines = [f'controls (the planner\'s OUT_OF_REACH tried without the reach check): {every["controls"]} run, '
             f'{every["controls_entered"]} entered; false OUT_OF_REACH {every["false_out_of_reach"]} '
             f'({_per_group(summary, PLANNER, "false_out_of_reach_reasons")}), true '
             f'{every["true_out_of_reach"]}, unchecked {every["unchecked_out_of_reach"]}']
    for method in COLUMNS:
        for key, title in (('out_of_reach_reasons', 'out of reach'), ('failure_reasons', 'failed'),
                           ('failed_attempts', 'failed attempts (goals retry: up to 3)')):
            if method == BASELINE and key == 'failed_attempts':
                continue
            lines.append(f'{method} {title}: {_per_group(summary, method, key)}')
    return '\n'.join(lines)


def accesses_of(records):
    """The accesses of ``records`` in the order they first appear ('' for records without one)."""
    return list(dict.fromkeys(r.get('access', '') for r in records))


def families_of(records):
    """The families of ``records`` (the tables' first key) in the order they first appear."""
    return list(dict.fromkeys(r.get('family', '') for r in records))


def tables_of(records):
    """[(family, access, its records)] in the order they first appear: one table each."""
    return [(family, access, [r for r in records if r.get('family', '') == family and r.get('access', '') == access])
            for family in families_of(records)
            for access in accesses_of([r for r in records if r.get('family', '') == family])]


def format_recommended(family, checked):
    """The line of a family's recommended access (statistics.recommended_access)."""
    if not checked['n']:
        return f'{family or "all"}: recommended access: no target has one (the planning query did not run)'
    low, high = checked['wilson95']
    return (f'{family or "all"}: recommended access: {checked["entered"]} of {checked["n"]} targets entered from the '
            f'access the planning query recommends ({_f(100 * checked["share"], ".0f")}%, Wilson '
            f'{_f(100 * low, ".0f")}-{_f(100 * high, ".0f")}%); {checked["entered_any_access"]} '
            f'({_f(100 * checked["share_any_access"], ".0f")}%) from any access')


def format_tables(records):
    """One table and its reasons per family and access, then each family's recommended access."""
    blocks = []
    for family in families_of(records) or ['']:
        rs = [r for r in records if r.get('family', '') == family]
        for _, access, table in tables_of(rs) or [(family, '', [])]:
            above = any(r.get('from_above') for r in table)
            where = 'from above' if above else ('from the groin' if access else 'straight along +z')
            anatomies = len({r['anatomy'] for r in table})
            summary = summarize(table)
            blocks.append(f'{family or "anatomies"}, access: {access or "none"} ({where}), {anatomies} anatomies\n'
                          f'{format_table(summary)}\n{format_reasons(summary)}')
        blocks.append(format_recommended(family, recommended_access(rs)))
    return '\n\n'.join(blocks)


def format_wall_times(seconds, wall=None):
    """The wall (and processor) seconds per method, summed over the jobs: where the run's time went."""
    total = sum(wall_s for wall_s, _ in seconds.values())
    parts = [f'{name} {wall_s:.0f} s (cpu {cpu_s:.0f})' for name, (wall_s, cpu_s) in
             sorted(seconds.items(), key=lambda item: -item[1][0])]
    return (f'wall time per method, summed over the jobs ({total:.0f} s): ' + ', '.join(parts)
            + ('' if wall is None else f'; the run {wall:.0f} s ({wall / 60:.1f} min)'))


def results_document(records, params, shafts, seed, n, argv, settings, wall_time=None, method_seconds=None):
    """What results.json holds: the summaries (over every goal, per access, per family and access), each
    family's recommended access, the seconds per method, and every record."""
    def keyed(summary):
        return {f'{g}/{m}': s for (g, m), s in summary.items()}
    by_access = {access: keyed(summarize([r for r in records if r.get('access', '') == access]))
                 for access in accesses_of(records)}
    by_table = {f'{family}/{access}': keyed(summarize(table)) for family, access, table in tables_of(records)}
    recommended = {family: recommended_access([r for r in records if r.get('family', '') == family])
                   for family in families_of(records)}
    return {'seed': seed, 'n_anatomies': n, 'command_line': list(argv), 'settings': settings,
            'wall_time_s': wall_time, 'method_seconds': {k: {'wall': w, 'cpu': c}
                                                         for k, (w, c) in (method_seconds or {}).items()},
            'anatomies': [dict(p, shaft_length=shafts.get((p.get('family', ''), p['index']), shafts.get(p['index'])))
                          for p in params],
            'summary': keyed(summarize(records)), 'summary_by_access': by_access, 'summary_by_table': by_table,
            'recommended_access': recommended, 'goals': records}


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
                   'WALL_FORCE_EXCEEDED': 'tab:purple', 'OUT_OF_REACH': '0.6', 'NOT_RUN': 'k'}
OUTCOME_LABELS = {'NONE': 'entered', 'GAVE_UP': 'gave up', 'TIMEOUT': 'timeout',
                  'WALL_FORCE_EXCEEDED': 'wall force > 1 N', 'OUT_OF_REACH': 'out of reach (no path)',
                  'NOT_RUN': 'not run on this access'}
ACCESS_STYLES = ('-', '--', ':', '-.')


FRONT = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))   # the front view's right and up axes
GRAFT = {'color': 'tab:purple', 'lw': 0.5}
FENESTRATION = {'color': 'tab:cyan', 'lw': 0.7}


def _walls(ax, rows, **style):
    """A lumen's two walls in the front view (mm): +-r(s) off its projected centreline."""
    walls = outline(rows, *FRONT)
    for wall in walls or ():
        ax.plot(1e3 * wall[:, 0], 1e3 * wall[:, 1], **style)


def draw_anatomy(ax, scene, **style):
    """A scene's outline in the front view (x-z, mm): every vessel's walls along its centreline, each
    branch's from its ostium, a graft's walls and its fenestrations (rings, seen as ellipses)."""
    for vessel in scene.vessels:
        _walls(ax, drawn_centreline(vessel.centreline), **style)
    for branch in scene.branches:
        _walls(ax, drawn_centreline(branch.centreline, start=branch.ostium), **style)
    for graft in scene.grafts:
        _walls(ax, drawn_centreline(graft.centreline), **GRAFT)
        for hole in graft.fenestrations:
            ring = 1e3 * circle(hole.centre, hole.normal, hole.radius)
            ax.plot(ring[:, 0], ring[:, 2], **FENESTRATION)


def anatomy_scene(p):
    """The scene of an anatomy's description in results.json, in its file's frame (its first access)."""
    from catheter_navigation.vessel_map import scene_from_dict
    from catheter_evaluation.runner import scene_data
    return scene_from_dict(scene_data(p))


def draw_figures(path, records, params, method=PLANNER):
    """A grid of front views (x-z), one per anatomy: the lumens and the tip path of every goal."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    n = len(params)
    cols = min(6, max(1, n))
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(max(2.6 * cols, 8.0), 4.0 * rows + 0.6), squeeze=False)
    wall = {'color': '0.35', 'lw': 0.6}
    for ax in axes.flat:
        ax.axis('off')
    for k, p in enumerate(params):
        ax = axes.flat[k]
        ax.axis('on')
        try:
            scene = anatomy_scene(p)
        except ValueError:
            scene = None
        if scene is not None:
            draw_anatomy(ax, scene, **wall)
        goals = [g for g in records if g['anatomy'] == p['index'] and g['method'] == method
                 and g.get('family', '') == p.get('family', '')]
        branches = {b.name: b for b in scene.branches} if scene is not None else {}
        for goal in goals:
            b = branches.get(goal['target'])
            if b is not None:
                end = 1e3 * b.point(b.ostium + 0.5 * b.length)
                ax.text(end[0], end[2], {'renal': 'R', 'SMA': 'S', 'IMA': 'I'}.get(goal['type'], 'C'), fontsize=6,
                        color=OUTCOME_COLOURS.get(goal['outcome'], 'k'), ha='center', va='center',
                        fontweight='bold')
        accesses = list(dict.fromkeys(g.get('access', '') for g in goals))
        for goal in goals:
            if goal['path_mm']:
                xyz = np.array(goal['path_mm'])
                style = ACCESS_STYLES[accesses.index(goal.get('access', '')) % len(ACCESS_STYLES)]
                ax.plot(xyz[:, 0], xyz[:, 2], color=OUTCOME_COLOURS.get(goal['outcome'], 'k'), lw=0.8, alpha=0.85,
                        ls=style)
        wins = sum(g['success'] for g in goals)
        label = p.get('scene_file') or p.get('family', '')
        ax.set_title(f'#{p["index"]} {label}  {wins}/{len(goals)}', fontsize=7)
        ax.set_xlim(-95, 95)
        ax.set_ylim(-90, 300)
        ax.set_aspect('equal')
        ax.tick_params(labelsize=5, length=2)
    handles = [Line2D([], [], color=c, lw=1.5, label=OUTCOME_LABELS[o]) for o, c in OUTCOME_COLOURS.items()]
    fig.legend(handles=handles, loc='lower center', ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f'{method}: tip paths per goal (front view x-z of the file frame, mm; R/S/I/C: renal/SMA/IMA/other '
                 f'coloured by outcome; one line style per access)', fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 0.98))
    fig.savefig(path, dpi=110)
    plt.close(fig)
