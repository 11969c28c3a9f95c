"""make eval's command line (catheter_evaluation.evaluate): its flags, bad input, and one tiny run (slow)."""

import json

import pytest

from catheter_evaluation import evaluate


def test_the_command_line_defaults():
    args = evaluate.parse_args([])
    assert (args.anatomies, args.seed, args.jobs, args.output) == (30, 2026, 2, 'build/eval')
    assert (args.timeout, args.baseline_leg_limit, args.baseline_settle) == (60.0, 10.0, 1.0)
    assert args.family == ['normal', 'aaa', 'fevar'] and not args.no_bundled and not args.quick
    assert [args.reactive_anatomies, args.control_anatomies, args.baseline_anatomies] == [
        evaluate.SUBSETS.get(m) for m in ('reactive', 'control', 'baseline')]
    quick = evaluate.parse_args(['--quick'])
    assert quick.anatomies == evaluate.QUICK_ANATOMIES and quick.control_anatomies == 0
    assert quick.reactive_anatomies is None and quick.baseline_anatomies is None


def test_no_anatomies_print_an_empty_table_and_write_the_files(tmp_path, capsys):
    assert evaluate.main(['--anatomies', '0', '--no-bundled', '--jobs', '1', '--output', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('make eval: 0 anatomies of each of normal, aaa, fevar (seed 2026), 1 jobs;')
    assert 'anatomies, access: none (straight along +z), 0 anatomies' in out
    assert 'N             0         0         0' in out and 'baseline failed: none' in out
    assert 'wall time per method, summed over the jobs (0 s): ; the run' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    assert back['command_line'] == ['python', '-m', 'catheter_evaluation.evaluate', '--anatomies', '0',
                                    '--no-bundled', '--jobs', '1', '--output', str(tmp_path)]
    assert back['goals'] == [] and back['anatomies'] == [] and back['n_anatomies'] == 0


def test_every_family_in_one_run_and_the_bundled_scenes_unless_told_not_to():
    args = evaluate.parse_args(['--family', 'fevar', 'normal', '--anatomies', '2', '--seed', '5'])
    tasks = evaluate.anatomy_tasks(args)
    assert [(t.get('family'), t['index']) for t in tasks] == [
        ('fevar', 0), ('fevar', 1), ('normal', 0), ('normal', 1), ('bundled', 0), ('bundled', 1), ('bundled', 2)]
    assert [t['scene_file'] for t in tasks[4:]] == ['cranial_phantom', 'aaa', 'aaa_fevar']
    assert all(t['seed'] == 5 for t in tasks[:4])
    args = evaluate.parse_args(['--family', 'aaa', 'aaa', '--anatomies', '1', '--no-bundled'])
    assert args.family == ['aaa'] and evaluate.anatomy_tasks(args) == [{'family': 'aaa', 'seed': 2026, 'index': 0}]


def test_the_scene_and_targets_flags_parse():
    args = evaluate.parse_args(['--scene', 'aaa', 'lab/phantom.yaml', '--targets', 'left_renal'])
    assert evaluate.anatomy_tasks(args) == [{'scene_file': 'aaa', 'index': 0, 'family': 'scenes'},
                                            {'scene_file': 'lab/phantom.yaml', 'index': 1, 'family': 'scenes'}]
    assert args.targets == ['left_renal']


def test_the_costlier_methods_run_on_the_first_anatomies_of_each_family_where_told():
    args = evaluate.parse_args(['--anatomies', '4', '--control-anatomies', '1', '--baseline-anatomies', '2',
                                '--reactive-anatomies', '4'])
    tasks = evaluate.anatomy_tasks(args)
    methods = {(t['family'], t['index']): evaluate.methods_for(args, t) for t in tasks}
    assert methods[('normal', 0)] == methods[('fevar', 0)] == ('planner', 'reactive', 'control', 'baseline')
    assert methods[('aaa', 1)] == ('planner', 'reactive', 'baseline')
    assert methods[('aaa', 3)] == ('planner', 'reactive')
    # the bundled scenes run every method
    assert {methods[('bundled', i)] for i in range(3)} == {('planner', 'reactive', 'control', 'baseline')}
    assert evaluate._subset_words(args) == ('; control on the first 1 of each family, baseline on the first 2 of '
                                            'each family only (to fit the time budget)')
    with pytest.raises(SystemExit):
        evaluate.parse_args(['--control-anatomies', '-2'])


def test_quick_is_a_few_anatomies_of_each_family_and_the_bundled_scenes_with_every_method():
    args = evaluate.parse_args(['--quick'])
    tasks = evaluate.anatomy_tasks(args)
    assert len(tasks) == 3 * evaluate.QUICK_ANATOMIES + 3
    assert {evaluate.methods_for(args, t) for t in tasks} == {('planner', 'reactive', 'baseline')}
    assert evaluate._subset_words(args) == ('; control on none of each family and the bundled scenes only (to fit '
                                            'the time budget)')
    # --quick's subsets apply to the bundled scenes too; a flag given overrides them
    args = evaluate.parse_args(['--quick', '--control-anatomies', '1'])
    with_control = [(t['family'], t['index']) for t in evaluate.anatomy_tasks(args)
                    if 'control' in evaluate.methods_for(args, t)]
    assert with_control == [('normal', 0), ('aaa', 0), ('fevar', 0), ('bundled', 0)]
    assert evaluate.parse_args(['--quick', '--anatomies', '1']).anatomies == 1


def test_a_run_prints_a_table_per_family_and_access_and_writes_every_record(tmp_path, capsys, monkeypatch):
    """main() end to end on made-up records in place of the physics: the tables, the recommended access, the
    wall time per method, and results.json with every record's new fields."""
    from catheter_evaluation import anatomies
    from tests.evaluation import made_up

    def made_up_anatomy(task):
        anatomy, options = task
        family = anatomy['family']
        params = dict(anatomies.parameters(2026, anatomy['index'], family) if family != 'bundled' else
                      {'scene_file': anatomy['scene_file'], 'index': anatomy['index'], 'family': family},
                      accesses=['left_iliac'])
        records = [dict(r, family=family, anatomy=anatomy['index']) for r in made_up.records()
                   if r['anatomy'] == 0 and r['method'] in options.methods]
        return params, {'left_iliac': 0.15}, records, 1.0, {'planner': [1.0, 0.5], 'control': [2.0, 1.5]}

    monkeypatch.setattr(evaluate, 'run_anatomy', made_up_anatomy)
    monkeypatch.setattr(evaluate, 'draw_figures', lambda path, records, params, method: path.write_text(method))
    assert evaluate.main(['--quick', '--family', 'normal', 'aaa', '--control-anatomies', '3', '--jobs', '1',
                          '--output', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('make eval --quick: 2 anatomies of each of normal, aaa (seed 2026) and the bundled '
                          'scenes cranial_phantom, aaa, aaa_fevar, 1 jobs;')
    assert [line for line in out.split('\n') if ', access: ' in line] == [
        'normal, access: left_iliac (from the groin), 2 anatomies', 'aaa, access: left_iliac (from the groin), '
        '2 anatomies', 'bundled, access: left_iliac (from the groin), 3 anatomies']
    assert out.count('recommended access: ') == 3
    assert 'wall time per method, summed over the jobs (21 s): control 14 s (cpu 10), planner 7 s (cpu 4)' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    assert len(back['goals']) == 7 * 13 and back['n_anatomies'] == 7
    assert {g['method'] for g in back['goals']} == {'planner', 'reactive', 'control', 'baseline'}
    assert all({'family', 'access', 'verdict', 'recommended', 'predicted_max_force', 'predicted_time'} <= set(g)
               for g in back['goals'])
    assert set(back['summary_by_table']) == {'normal/left_iliac', 'aaa/left_iliac', 'bundled/left_iliac'}
    assert back['method_seconds']['control'] == {'wall': 14.0, 'cpu': 10.5}
    assert back['settings']['quick'] and back['settings']['bundled_scenes'] == ['cranial_phantom', 'aaa',
                                                                                 'aaa_fevar']
    assert [(a['family'], a['index']) for a in back['anatomies']] == [
        ('normal', 0), ('normal', 1), ('aaa', 0), ('aaa', 1), ('bundled', 0), ('bundled', 1), ('bundled', 2)]
    assert sorted(p.name for p in tmp_path.glob('figures_*.png')) == [
        f'figures_{f}{s}.png' for f in ('aaa', 'bundled', 'normal') for s in ('', '_baseline')]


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
    assert 'scenes, access: left_iliac (from the groin), 1 anatomies' in out
    assert 'scenes, access: aorta (from above), 1 anatomies' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    goals = back['goals']
    assert {(g['access'], g['method']) for g in goals} >= {(a, m) for a in ('left_iliac', 'aorta')
                                                           for m in ('planner', 'reactive', 'baseline')}
    # a control for each of the planner's OUT_OF_REACH, and none else
    assert sorted(g['access'] for g in goals if g['method'] == 'control') == sorted(
        g['access'] for g in goals if g['method'] == 'planner' and g['outcome'] == 'OUT_OF_REACH')
    assert all(g['verdict'] in ('reachable', 'out_of_reach') for g in goals if g['outcome'] != 'NOT_RUN')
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


def test_targets_apply_to_the_families_and_bundled_scenes_that_have_them():
    args = evaluate.parse_args(['--family', 'normal', 'fevar', '--targets', 'inferior_mesenteric', 'left_renal'])
    chosen = [evaluate.with_targets(args, a) for a in evaluate.anatomy_tasks(args)]
    by_place = {(a['family'], a['index']): a['targets'] for a in chosen if a is not None}
    assert by_place[('normal', 0)] == ['inferior_mesenteric', 'left_renal']
    assert by_place[('fevar', 0)] == ['left_renal']                  # the fevar family has no IMA target
    assert by_place[('bundled', 2)] == ['left_renal']                # nor has aaa_fevar
    args = evaluate.parse_args(['--family', 'aaa', '--targets', 'celiac_trunk', '--anatomies', '1'])
    with pytest.raises(ValueError, match='not targets of the aaa family'):
        evaluate.check_tasks(args)
    args = evaluate.parse_args(['--targets', 'inferior_mesenteric'])
    assert evaluate.with_targets(args, {'scene_file': 'aaa_fevar', 'index': 2, 'family': 'bundled'}) is None
