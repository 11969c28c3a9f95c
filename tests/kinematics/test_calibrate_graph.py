"""calibrate_transmission on a live graph: sim_node's physical catheter (stretching tendons, play at
the pinions, a tracker's tip_pose) and kinematics_node, all as processes."""

import yaml

from catheter_kinematics.robot import DEFAULTS, from_dict

PLAY = 0.0002   # m at each pinion
HANDLE = {'backend': 'mujoco', 'tendons': 'physical', 'backlash': PLAY,
          'tip_pose_rate': 40.0, 'tip_pose_noise': [0.00014, 0.0087], 'tip_pose_seed': 3}


def test_a_live_sweep_calibrates_the_physical_handle(graph, tmp_path):
    graph.start('sim_node', params=HANDLE)
    graph.start('kinematics_node')
    output = tmp_path / 'handle.yaml'
    sweep = graph.start('calibrate_transmission', args=['--count', '18', '--output', str(output)],
                        expect_exit=True)
    assert sweep.wait(timeout=240.0) == 0, sweep.output()
    report = sweep.output()
    print(report)
    assert 'held-out tip error' in report
    parameters = yaml.safe_load(output.read_text())['kinematics_node']['ros__parameters']
    from_dict({**DEFAULTS, **parameters})   # kinematics_node takes it
    assert all(0.05 < g < 0.5 for g in parameters['transmission_gains'])   # the tendons stretch
    assert all(0.5 * PLAY < b < 1.5 * PLAY for b in parameters['backlash'])
    assert '19 holds' in report   # every configuration's hold and the straight end counted
    # the header of the file: the held-out errors before and after, after far smaller
    before, after = (float(line.split('position max ')[1].split(' mm')[0])
                     for line in output.read_text().splitlines() if 'position max' in line)
    assert after < 0.2 * before


def test_without_tip_pose_the_sweep_exits_2_and_writes_nothing(graph, tmp_path):
    graph.start('sim_node')   # the kinematic backend: no tip_pose
    graph.start('kinematics_node')
    output = tmp_path / 'handle.yaml'
    sweep = graph.start('calibrate_transmission', args=['--timeout', '3', '--output', str(output)],
                        expect_exit=True)
    assert sweep.wait(timeout=60.0) == 2
    assert 'no tip_pose' in sweep.output()
    assert not output.exists()
