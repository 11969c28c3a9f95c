"""The demo's graph per option, without starting it: the scripted clinician on every backend, navigator_node
beside it only when it has branches to enter on the physics, ``--input replay`` as scripted's old name, and
``--access recommended``: a session per access with its targets (the graph faked), one summary, the exit code."""

import pytest

from catheter_harness import domains
from catheter_msgs.msg import TaskProgress
from catheter_navigation.vessel_map import load_scene
from catheter_bringup import demo
from catheter_bringup.access_plan import AccessSession, only_targets
from catheter_bringup.demo import Session, graph_processes, main, parse_args


def executables(argv, tmp_path):
    args = parse_args(argv)
    return [p.executable for p in graph_processes(args, load_scene(args.scene), tmp_path)]


@pytest.mark.parametrize('argv, navigator', [([], True), (['--backend', 'kinematic'], False),
                                             (['--hardware', 'emulator'], False), (['--scene', 'rings'], False)])
def test_the_scripted_clinician_runs_and_the_navigator_only_for_branches_on_the_physics(tmp_path, argv, navigator):
    processes = executables(argv + ['--no-console'], tmp_path)
    assert processes.count('scripted_operator') == 1
    assert ('navigator_node' in processes) == navigator
    if navigator:   # it serves before its client asks
        assert processes.index('navigator_node') < processes.index('scripted_operator')


def test_the_navigator_goes_unsupervised_on_the_scenes_map(tmp_path):
    args = parse_args(['--no-console'])
    (navigator,) = [p for p in graph_processes(args, load_scene(args.scene), tmp_path)
                    if p.executable == 'navigator_node']
    assert navigator.params == {'scene': 'cranial_phantom', 'access': '', 'require_supervision': False}


def test_input_replay_is_scripted_for_one_release_with_a_warning(capsys):
    args = parse_args(['--input', 'replay'])
    assert args.input == 'scripted' and args.timeout is None
    assert '--input scripted' in capsys.readouterr().err
    assert parse_args([]).input == 'scripted'
    assert parse_args(['--input', 'keyboard']).timeout == float('inf')


def test_the_access_goes_to_every_node_that_loads_the_scene_and_a_bad_one_exits_2(tmp_path, capsys):
    args = parse_args(['--access', 'left_iliac'])
    loading = [p for p in graph_processes(args, load_scene(args.scene), tmp_path) if 'scene' in p.params]
    assert {p.executable for p in loading} >= {'sim_node', 'task_node', 'navigator_node', 'scripted_operator'}
    assert all(p.params['access'] == 'left_iliac' for p in loading)
    assert main(['--access', 'aorta', '--no-console']) == 2     # the bundled aorta: from the groin only
    error = capsys.readouterr().err
    assert error.startswith('--access:') and "['left_iliac']" in error


def test_a_sessions_targets_go_to_task_node_and_the_scripted_clinician_only(tmp_path):
    args = parse_args(['--scene', 'aaa', '--access', 'aorta', '--no-console'])
    scene = load_scene('aaa', 'aorta')
    processes = {p.executable: p.params for p in graph_processes(args, scene, tmp_path, ('left_renal', 'right_renal'))}
    assert processes['task_node']['targets'] == processes['scripted_operator']['targets'] == 'left_renal,right_renal'
    assert 'targets' not in processes['navigator_node'] and 'targets' not in processes['sim_node']
    assert all('targets' not in p.params for p in graph_processes(args, scene, tmp_path))


def fake_run(reached_per_access, calls):
    """run_and_observe without a graph: each session reaches ``reached_per_access[access]``."""
    def run(args, processes, output, timeout):
        (task,) = [p for p in processes if p.executable == 'task_node']
        targets = task.params['targets'].split(',')
        calls.append((args.access, targets, output.name))
        reached = [t in reached_per_access.get(args.access, ()) for t in targets]
        progress = TaskProgress(targets=targets, reached=reached, reached_after=[10.0] * len(targets),
                                done=all(reached))
        return Session(progress, [], False, real_time_factors=[2.0])
    return run


def test_recommended_runs_a_session_per_access_with_its_targets_then_one_summary(tmp_path, monkeypatch, capsys):
    sessions = [AccessSession('left_iliac', False, ('celiac_trunk',)),
                AccessSession('aorta', True, ('left_renal', 'right_renal'))]
    monkeypatch.setattr(demo, 'recommend_sessions', lambda scene: (sessions, {}, {}))
    monkeypatch.setattr(demo, 'save_figure', lambda *a, **k: None)
    calls = []
    monkeypatch.setattr(demo, 'run_and_observe', fake_run({'left_iliac': {'celiac_trunk'},
                                                           'aorta': {'left_renal', 'right_renal'}}, calls))
    args = parse_args(['--scene', 'aaa', '--no-console'])
    assert args.access == 'recommended'
    assert demo.run_by_access(args, 'aaa', tmp_path) == 0
    assert calls == [('left_iliac', ['celiac_trunk'], 'left_iliac'), ('aorta', ['left_renal', 'right_renal'], 'aorta')]
    out = capsys.readouterr().out
    summary = out[out.index('summary over every access'):]
    assert 'celiac_trunk          left_iliac    entered after 10.0 s' in summary
    assert 'right_renal           aorta         entered after 10.0 s' in summary
    assert 'every target reached that an access reaches' in summary

    calls.clear()   # one target short: exit 1; one no access reaches: exit 1 and said why
    monkeypatch.setattr(demo, 'run_and_observe', fake_run({'left_iliac': {'celiac_trunk'}, 'aorta': {'left_renal'}},
                                                          calls))
    assert demo.run_by_access(args, 'aaa', tmp_path) == 1
    monkeypatch.setattr(demo, 'recommend_sessions',
                        lambda scene: (sessions, {'inferior_mesenteric': 'its turn is 140 deg'}, {}))
    monkeypatch.setattr(demo, 'run_and_observe', fake_run({'left_iliac': {'celiac_trunk'},
                                                           'aorta': {'left_renal', 'right_renal'}}, calls))
    assert demo.run_by_access(args, 'aaa', tmp_path) == 1
    out = capsys.readouterr().out
    assert 'inferior_mesenteric   -             out of reach from every access: its turn is 140 deg' in out


def test_recommended_on_a_scene_of_one_access_is_todays_demo(tmp_path, monkeypatch):
    monkeypatch.setattr(domains, 'DOMAIN_LOCKS', tmp_path / 'locks')   # no other run's domain is touched
    monkeypatch.setattr(demo, 'recommend_sessions', lambda scene: pytest.fail('no planner for one access'))
    seen = []
    monkeypatch.setattr(demo, 'run_and_observe', lambda args, processes, output, timeout:
                        seen.append((args.access, timeout)))
    assert demo.main(['--no-console', '--output-dir', str(tmp_path / 'out')]) == 1   # no session seen: 1
    assert seen == [('', 240.0)]   # four targets, 60 s each


def test_a_scripted_session_is_given_time_per_target_unless_timeout_says():
    scene = load_scene('aaa', 'aorta')
    assert demo.session_timeout(parse_args([]), load_scene('rings')) == 150.0        # the least
    assert demo.session_timeout(parse_args([]), scene) == 300.0                       # five targets
    assert demo.session_timeout(parse_args([]), only_targets(scene, ('left_renal',))) == 150.0
    assert demo.session_timeout(parse_args(['--timeout', '30']), scene) == 30.0


def test_a_person_steers_one_session_of_every_target_from_the_access_most_are_recommended_from(tmp_path,
                                                                                               monkeypatch):
    sessions = [AccessSession('left_iliac', False, ('celiac_trunk',)),
                AccessSession('aorta', True, ('left_renal', 'right_renal'))]
    monkeypatch.setattr(demo, 'recommend_sessions', lambda scene: (sessions, {}, {}))
    monkeypatch.setattr(demo, 'save_figure', lambda *a, **k: None)
    seen = []

    def run(args, processes, output, timeout):
        seen.append((args.access, [p.executable for p in processes], timeout, output))
        return Session(None, [], True)

    monkeypatch.setattr(demo, 'run_and_observe', run)
    assert demo.run_by_access(parse_args(['--scene', 'aaa', '--input', 'keyboard', '--no-console']), 'aaa',
                              tmp_path) == 1
    ((access, executables, timeout, output),) = seen
    assert access == 'aorta' and 'keyboard_node' in executables and 'scripted_operator' not in executables
    assert timeout == float('inf') and output == tmp_path
