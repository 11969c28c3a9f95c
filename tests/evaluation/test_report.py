"""What make eval prints and writes (catheter_evaluation.report), from small made-up records: no physics."""

import json
import math

import numpy as np
import pytest

from catheter_evaluation import anatomies
from catheter_evaluation.records import BASELINE, NAVIGATOR, goal_record
from catheter_evaluation.report import (draw_anatomy, draw_figures, format_reasons, format_table, results_document,
                                        write_json)
from catheter_evaluation.statistics import GROUPS, summarize
from tests.evaluation import made_up

SEED = 1   # not the evaluation's default (2026)
ROWS = ('N', 'success', '  Wilson 95%', 'out of reach', 'moved', 'time med s', 'time max s', 'Fmax max N',
        'Fmax med N', 'Fmean N', '<=2N share', 'path med mm')


def _cells(line):
    """A table line's label and its eight cells (13 characters each after a 14 character label)."""
    line = line.ljust(14 + 8 * 13)
    return line[:14].rstrip(), [line[14 + 13 * k:14 + 13 * (k + 1)].strip() for k in range(8)]


def test_the_table_has_a_column_per_branch_type_and_method_and_a_row_per_statistic():
    lines = format_table(summarize(made_up.records())).split('\n')
    assert lines[0].split() == list(GROUPS)
    assert [lines[0].index(g) for g in GROUPS] == [14, 40, 66, 92]
    assert _cells(lines[1]) == ('', ['nav', 'base'] * 4)
    assert [_cells(line)[0] for line in lines[2:]] == [r.rstrip() for r in ROWS]
    assert all(line == line.rstrip() for line in lines)
    rows = {_cells(line)[0]: _cells(line)[1] for line in lines[2:]}
    # renal nav, renal base, SMA nav, ..., all base
    assert rows['N'] == ['6', '6', '3', '3', '3', '3', '12', '12']
    assert rows['success'] == ['3 (50%)', '4 (67%)', '0 (0%)', '2 (67%)', '0 (0%)', '2 (67%)', '3 (25%)', '8 (67%)']
    assert rows['out of reach'] == ['3', '0', '0', '0', '0', '0', '3', '0']
    assert rows['time med s'] == ['10.0', '20.0', '-', '20.0', '-', '20.0', '10.0', '20.0']
    assert rows['Fmax max N'][:3] == ['0.30', '0.30', '0.30'] and rows['Fmean N'][0] == '0.050'
    assert rows['path med mm'][0] == '100' and rows['<=2N share'][0] == '1.000'
    # the IMA's one navigator goal per anatomy ended at its first sample: nothing moved
    assert rows['moved'][4] == '0' and rows['Fmax med N'][4] == '-'


def test_the_reasons_per_method_and_branch_type():
    lines = format_reasons(summarize(made_up.records())).split('\n')
    assert lines == [
        'navigator out of reach: renal: turn beyond the bends 3',
        'navigator failed: SMA: tip did not drop into the ostium 3; '
        'IMA: force > limit at the start (left by the last goal) 3',
        'navigator failed attempts (goals retry: up to 3): SMA: tip did not drop into the ostium 3',
        'baseline out of reach: none',
        'baseline failed: renal: tip not in the branch 2; SMA: tip not in the branch 1; IMA: tip not in the branch 1',
    ]


def test_results_json_holds_the_records_the_anatomies_and_the_summary(tmp_path):
    records = made_up.records()
    params = [anatomies.parameters(SEED, i) for i in range(made_up.ANATOMIES)]
    document = results_document(records, params, {0: 0.15, 1: 0.16, 2: 0.15}, SEED, made_up.ANATOMIES,
                                ['--anatomies', '3'], {'goal_timeout_s': 60.0}, wall_time=12.0)
    write_json(tmp_path / 'results.json', document)
    back = json.loads((tmp_path / 'results.json').read_text())
    assert list(back) == ['seed', 'n_anatomies', 'command_line', 'settings', 'wall_time_s', 'anatomies',
                          'summary', 'summary_by_access', 'goals']
    assert back['seed'] == SEED and back['n_anatomies'] == 3 and len(back['goals']) == 24
    assert back['command_line'] == ['--anatomies', '3'] and back['wall_time_s'] == 12.0
    assert back['anatomies'][1]['shaft_length'] == 0.16 and back['anatomies'][1]['index'] == 1
    assert back['goals'][0]['path_mm'] == [[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]]
    assert back['goals'] == json.loads(json.dumps(records))
    assert set(back['summary']) == {f'{g}/{m}' for g in GROUPS for m in (NAVIGATOR, BASELINE)}
    nav = back['summary']['all/navigator']
    assert nav['n'] == 12 and len(nav['wilson95']) == 2
    # numbers that are not finite are null
    ima = back['summary']['IMA/navigator']
    assert ima['force_max'] is None and ima['time_median'] is None
    assert math.isnan(summarize(records)[('IMA', NAVIGATOR)]['force_max'])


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
    records = made_up.records() + [goal_record(made_up.result('celiac_trunk', Outcome.GAVE_UP,
                                                              'celiac_trunk: given up after 3 attempts: the tip did '
                                                              'not drop into the ostium'), 0, NAVIGATOR)]
    summary = summarize(records)
    lines = format_table(summary).split('\n')
    assert lines[0].split() == ['renal', 'SMA', 'IMA', 'celiac', 'all']
    assert summary[('all', NAVIGATOR)]['n'] == 13 and summary[('celiac', NAVIGATOR)]['n'] == 1
    assert 'celiac: tip did not drop into the ostium 1' in format_reasons(summary)
