"""make eval's command line (catheter_evaluation.evaluate): its flags, bad input, and one tiny run (slow)."""

import json

import pytest

from catheter_evaluation import evaluate


def test_the_command_line_defaults():
    args = evaluate.parse_args([])
    assert (args.anatomies, args.seed, args.jobs, args.output) == (30, 2026, 2, 'build/eval')
    assert (args.timeout, args.baseline_leg_limit, args.baseline_settle) == (60.0, 10.0, 1.0)


def test_no_anatomies_print_an_empty_table_and_write_the_files(tmp_path, capsys):
    assert evaluate.main(['--anatomies', '0', '--jobs', '1', '--output', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('make eval: 0 normal anatomies of seed 2026, 1 jobs;')
    assert 'access: none (straight along +z)' in out
    assert 'N             0            0' in out and 'baseline failed: none' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    assert back['command_line'] == ['python', '-m', 'catheter_evaluation.evaluate', '--anatomies', '0', '--jobs',
                                    '1', '--output', str(tmp_path)]
    assert back['goals'] == [] and back['anatomies'] == [] and back['n_anatomies'] == 0
    assert (tmp_path / 'figures.png').is_file() and (tmp_path / 'figures_baseline.png').is_file()


def test_the_family_scene_and_targets_flags_parse():
    args = evaluate.parse_args([])
    assert (args.family, args.scene, args.targets) == ('normal', None, None)
    args = evaluate.parse_args(['--family', 'fevar', '--anatomies', '2', '--seed', '5'])
    assert [t['family'] for t in evaluate.anatomy_tasks(args)] == ['fevar', 'fevar']
    assert [(t['seed'], t['index']) for t in evaluate.anatomy_tasks(args)] == [(5, 0), (5, 1)]
    args = evaluate.parse_args(['--scene', 'aaa', 'lab/phantom.yaml', '--targets', 'left_renal'])
    assert evaluate.anatomy_tasks(args) == [{'scene_file': 'aaa', 'index': 0},
                                            {'scene_file': 'lab/phantom.yaml', 'index': 1}]
    assert args.targets == ['left_renal']


def test_an_unknown_family_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        evaluate.parse_args(['--family', 'tortuous'])
    assert exc.value.code == 2 and "invalid choice: 'tortuous'" in capsys.readouterr().err


@pytest.mark.slow   # the physics of a curved scene is built and stepped: about 20-40 s
def test_a_tiny_run_of_a_lab_scene_from_each_access(tmp_path, capsys):
    """One target of the bundled aaa scene as a lab's file, from both accesses: a row group per access, and
    whatever the physics cannot do yet an outcome of its own, not a crash."""
    from catheter_evaluation import scenes
    scene_file = tmp_path / 'phantom.yaml'
    scene_file.write_text(scenes.scene_text('aaa'))
    assert evaluate.main(['--scene', str(scene_file), '--targets', 'left_renal', '--jobs', '1', '--timeout', '5',
                          '--baseline-leg-limit', '2', '--output', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('make eval: 1 scene files, 1 jobs;')
    assert 'access: left_iliac (from the groin)' in out and 'access: aorta (from above)' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    goals = back['goals']
    assert {(g['access'], g['method']) for g in goals} == {(a, m) for a in ('left_iliac', 'aorta')
                                                           for m in ('navigator', 'baseline')}
    assert all(g['target'] == 'left_renal' for g in goals)
    assert set(back['summary_by_access']) == {'left_iliac', 'aorta'}
    assert back['anatomies'][0]['accesses'] == ['left_iliac', 'aorta']
    for g in goals:   # a real outcome, or NOT_RUN with its reason
        assert g['outcome'] in ('NONE', 'GAVE_UP', 'TIMEOUT', 'WALL_FORCE_EXCEEDED', 'OUT_OF_REACH', 'NOT_RUN')
        assert g['outcome'] != 'NOT_RUN' or g['message'] and g['reason'].startswith('not run: ')


def test_a_bad_scene_file_or_target_exits_2_naming_it(tmp_path, capsys):
    assert evaluate.main(['--scene', str(tmp_path / 'missing.yaml'), '--output', str(tmp_path)]) == 2
    assert 'missing.yaml' in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: bad\nvessels:\n  - {name: aorta, centreline: [[0, 0, 0, -0.01], [0, 0, 0.2, 0.01]]}\n')
    assert evaluate.main(['--scene', str(bad), '--output', str(tmp_path)]) == 2
    assert 'vessels[0] (aorta).centreline[0]' in capsys.readouterr().err
    assert evaluate.main(['--scene', 'aaa', '--targets', 'left_kidney', '--output', str(tmp_path)]) == 2
    assert "targets: ['left_kidney'] are not targets of 'aaa'" in capsys.readouterr().err
    assert evaluate.main(['--family', 'fevar', '--targets', 'inferior_mesenteric', '--output', str(tmp_path)]) == 2
    assert 'not targets of the fevar family' in capsys.readouterr().err
    assert not (tmp_path / 'results.json').exists()
