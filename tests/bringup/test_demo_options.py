"""The demo's graph per option, without starting it: the scripted clinician on every backend, navigator_node
beside it only when it has branches to enter on the physics, and ``--input replay`` as scripted's old name."""

import pytest

from catheter_navigation.vessel_map import load_scene
from catheter_bringup.demo import graph_processes, main, parse_args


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
    assert args.input == 'scripted' and args.timeout == 150.0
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
