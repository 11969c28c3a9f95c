"""What make eval prints and writes (catheter_evaluation.report), from small made-up records: no physics."""

import json
import math

import numpy as np
import pytest

from catheter_evaluation import anatomies
from catheter_evaluation.records import BASELINE, COLUMNS, PLANNER, goal_record
from catheter_evaluation.report import (draw_anatomy, draw_figures, format_reasons, format_table, format_tables,
                                        format_wall_times, results_document, tables_of, write_json)
from catheter_evaluation.statistics import GROUPS, summarize
from tests.evaluation import made_up

SEED = 1   # not the evaluation's default (2026)
ROWS = ('N', 'in reach', 'success', '  Wilson 95%', '  planner', 'out of reach', '  false', 'verdict match', 'moved',
        'time med s', 'time max s', 'Fmax max N', 'Fmax med N', 'Fmax<=0.5N', 'all <=1.0N', 'Fmean N',
        '<=2N share', 'path med mm', 'pred/meas F', 'pred/meas t')


def _cells(line, groups=4):
    """A table line's label and its cells (10 characters each after a 14 character label), three per group."""
    n = 3 * groups
    line = line.ljust(14 + n * 10)
    return line[:14].rstrip(), [line[14 + 10 * k:14 + 10 * (k + 1)].strip() for k in range(n)]


def test_the_table_has_a_column_per_branch_type_and_method_and_a_row_per_statistic():
    lines = format_table(summarize(made_up.records())).split('\n')
    assert lines[0].split() == list(GROUPS)
    assert [lines[0].index(g) for g in GROUPS] == [14, 44, 74, 104]
    assert _cells(lines[1]) == ('', ['plan', 'react', 'base'] * 4)
    assert [_cells(line)[0] for line in lines[2:]] == [r.rstrip() for r in ROWS]
    assert all(line == line.rstrip() for line in lines)
    rows = {_cells(line)[0]: _cells(line)[1] for line in lines[2:]}
    # renal plan, renal react, renal base, SMA plan, ..., all base
    assert rows['N'] == ['6', '6', '6', '3', '3', '3', '3', '3', '3', '12', '12', '12']
    assert rows['in reach'] == ['4', '4', '4', '3', '3', '3', '3', '3', '3', '10', '10', '10']
    assert rows['success'][:3] == ['3 (75%)', '3 (75%)', '2 (50%)'] and rows['success'][9:] == [
        '3 (30%)', '3 (30%)', '6 (60%)']
    assert rows['out of reach'][:3] == ['3', '3', '3'] and rows['  false'][:3] == ['1', '1', '1']
    assert rows['  planner'][:3] == ['-', '3 (75%)', '3 (75%)']   # the planner on the others' targets
    assert rows['verdict match'] == ['5/6', '-', '-', '0/3', '-', '-', '0/3', '-', '-', '5/12', '-', '-']
    assert rows['time med s'][:3] == ['10.0', '20.0', '20.0']
    assert rows['Fmax max N'][:3] == ['0.30', '0.70', '0.30'] and rows['Fmean N'][0] == '0.050'
    assert rows['Fmax<=0.5N'][:3] == ['1.00', '0.00', '1.00'] and rows['all <=1.0N'][:3] == ['yes'] * 3
    assert rows['path med mm'][0] == '100' and rows['<=2N share'][0] == '1.000'
    assert rows['pred/meas F'][:3] == ['2.00', '-', '-'] and rows['pred/meas t'][0] == '1.50'
    # the IMA's one planner goal per anatomy ended at its first sample: nothing moved
    assert rows['moved'][6] == '0' and rows['Fmax med N'][6] == '-' and rows['all <=1.0N'][6] == '-'


def test_a_group_with_no_target_in_reach_has_no_success_figure():
    records = [r for r in made_up.records() if r['target'] != 'left_renal' and r['method'] != 'control']
    rows = {_cells(line)[0]: _cells(line)[1] for line in format_table(summarize(records)).split('\n')[2:]}
    assert rows['in reach'][:3] == ['0', '0', '0'] and rows['success'][:3] == ['-', '-', '-']
    assert rows['  Wilson 95%'][:3] == ['-', '-', '-']


def test_the_controls_and_the_reasons_per_method_and_branch_type():
    lines = format_reasons(summarize(made_up.records())).split('\n')
    assert lines == [
        "controls (the planner's OUT_OF_REACH tried without the reach check): 3 run, 1 entered; false "
        'OUT_OF_REACH 1 (renal: turn beyond the bends 1), true 2, unchecked 0',
        'planner out of reach: renal: turn beyond the bends 3',
        'planner failed: SMA: tip did not drop into the ostium 3; '
        'IMA: force > limit at the start (left by the last goal) 3',
        'planner failed attempts (goals retry: up to 3): SMA: tip did not drop into the ostium 3',
        'reactive out of reach: renal: turn beyond the bends 3',
        'reactive failed: SMA: tip did not drop into the ostium 3; IMA: tip did not drop into the ostium 3',
        'reactive failed attempts (goals retry: up to 3): none',
        'baseline out of reach: renal: no kinematic pose enters it 3',
        'baseline failed: renal: tip not in the branch 1; SMA: tip not in the branch 1; IMA: tip not in the branch 1',
    ]


def test_a_table_per_family_and_access_and_each_familys_recommended_access():
    records = made_up.records()
    above = [dict(r, access='aorta', from_above=True) for r in records]
    fevar = [dict(r, family='fevar') for r in records if r['target'] != 'inferior_mesenteric']
    text = format_tables(records + above + fevar)
    headers = [line for line in text.split('\n') if ', access: ' in line]
    assert headers == ['normal, access: left_iliac (from the groin), 3 anatomies',
                       'normal, access: aorta (from above), 3 anatomies',
                       'fevar, access: left_iliac (from the groin), 3 anatomies']
    recommended = [line for line in text.split('\n') if 'recommended access' in line]
    assert recommended == [
        'normal: recommended access: 3 of 12 targets entered from the access the planning query recommends '
        '(25%, Wilson 9-53%); 3 (25%) from any access',
        'fevar: recommended access: 3 of 9 targets entered from the access the planning query recommends '
        '(33%, Wilson 12-65%); 3 (33%) from any access']
    assert [(f, a, len(rs)) for f, a, rs in tables_of(records + above + fevar)] == [
        ('normal', 'left_iliac', len(records)), ('normal', 'aorta', len(records)), ('fevar', 'left_iliac', len(fevar))]


def test_the_wall_time_per_method():
    line = format_wall_times({'planner': [120.0, 100.0], 'control': [300.0, 280.0], 'baseline': [10.0, 9.0]},
                             250.0)
    assert line == ('wall time per method, summed over the jobs (430 s): control 300 s (cpu 280), planner 120 s '
                    '(cpu 100), baseline 10 s (cpu 9); the run 250 s (4.2 min)')


def test_results_json_holds_the_records_the_anatomies_and_the_summaries(tmp_path):
    records = made_up.records()
    params = [anatomies.parameters(SEED, i) for i in range(made_up.ANATOMIES)]
    shafts = {('normal', 0): {'left_iliac': 0.15}, ('normal', 1): {'left_iliac': 0.16},
              ('normal', 2): {'left_iliac': 0.15}}
    document = results_document(records, params, shafts, SEED, made_up.ANATOMIES, ['--anatomies', '3'],
                                {'goal_timeout_s': 60.0}, wall_time=12.0,
                                method_seconds={'planner': [5.0, 4.0]})
    write_json(tmp_path / 'results.json', document)
    back = json.loads((tmp_path / 'results.json').read_text())
    assert list(back) == ['seed', 'n_anatomies', 'command_line', 'settings', 'wall_time_s', 'method_seconds',
                          'anatomies', 'summary', 'summary_by_access', 'summary_by_table', 'recommended_access',
                          'goals']
    assert back['seed'] == SEED and back['n_anatomies'] == 3 and len(back['goals']) == 39
    assert back['command_line'] == ['--anatomies', '3'] and back['wall_time_s'] == 12.0
    assert back['method_seconds'] == {'planner': {'wall': 5.0, 'cpu': 4.0}}
    assert back['anatomies'][1]['shaft_length'] == {'left_iliac': 0.16} and back['anatomies'][1]['index'] == 1
    assert back['goals'][0]['path_mm'] == [[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]]
    assert back['goals'] == json.loads(json.dumps(records))
    # every record says its method, verdict and whether its access is the recommended one
    assert {g['method'] for g in back['goals']} == {'planner', 'reactive', 'control', 'baseline'}
    assert all(g['verdict'] in ('reachable', 'out_of_reach') and isinstance(g['recommended'], bool)
               for g in back['goals'])
    assert set(back['summary']) == {f'{g}/{m}' for g in GROUPS for m in COLUMNS}
    assert set(back['summary_by_table']) == {'normal/left_iliac'}
    assert back['recommended_access']['normal']['entered'] == 3
    nav = back['summary']['all/planner']
    assert nav['n'] == 12 and nav['in_reach'] == 10 and len(nav['wilson95']) == 2 and nav['controls'] == 3
    # numbers that are not finite are null
    ima = back['summary']['IMA/planner']
    assert ima['force_max'] is None and ima['time_median'] is None
    assert math.isnan(summarize(records)[('IMA', PLANNER)]['force_max'])


def test_the_figures_from_made_up_goals(tmp_path):
    params = [anatomies.parameters(SEED, i) for i in range(made_up.ANATOMIES)]
    draw_figures(tmp_path / 'figures.png', made_up.records(), params)
    draw_figures(tmp_path / 'figures_baseline.png', made_up.records(), params, BASELINE)
    assert (tmp_path / 'figures.png').stat().st_size > 10000
    assert (tmp_path / 'figures_baseline.png').stat().st_size > 10000


def test_the_anatomy_outline_follows_the_curves_and_draws_the_graft_and_its_fenestrations():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from tests.console.curved_scene import BOW_X, aorta_point, curved_scene

    scene = curved_scene()
    fig, ax = plt.subplots()
    try:
        draw_anatomy(ax, scene, color='0.35', lw=0.6)
        lines = [np.column_stack(line.get_data()) for line in ax.lines]
        holes = scene.grafts[0].fenestrations
        assert len(lines) == 2 * (len(scene.vessels) + len(scene.branches) + len(scene.grafts)) + len(holes)
        left_wall = lines[0] if lines[0][:, 0].max() > lines[1][:, 0].max() else lines[1]
        middle = np.argmin(np.abs(left_wall[:, 1] - 150.0))   # mm: half-way up the bowed aorta
        point, radius = aorta_point(0.15)
        assert left_wall[middle, 0] == pytest.approx(1e3 * (point[0] + radius), abs=0.5) and 1e3 * BOW_X > 15
        for line, hole in zip(lines[-len(holes):], holes):   # each ring about its fenestration's centre
            assert np.linalg.norm(line.mean(axis=0) - 1e3 * hole.centre[[0, 2]]) < 0.1
    finally:
        plt.close(fig)


def test_a_branch_type_beyond_the_groups_gets_columns_of_its_own_before_all():
    """The bundled aaa's celiac trunk (or a lab's own branch): its own columns and reasons, counted in 'all'."""
    from catheter_navigation.cannulation import Outcome
    records = made_up.records() + [made_up.placed(goal_record(made_up.result(
        'celiac_trunk', Outcome.GAVE_UP, 'celiac_trunk: given up after 3 attempts: the tip did not drop into the '
        'ostium'), 0, PLANNER))]
    summary = summarize(records)
    lines = format_table(summary).split('\n')
    assert lines[0].split() == ['renal', 'SMA', 'IMA', 'celiac', 'all']
    assert summary[('all', PLANNER)]['n'] == 13 and summary[('celiac', PLANNER)]['n'] == 1
    assert 'celiac: tip did not drop into the ostium 1' in format_reasons(summary)
