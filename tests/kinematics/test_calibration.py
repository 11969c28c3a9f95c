"""Transmission calibration (calibration.py and calibrate_transmission --from-bag), without a graph.

A simulated transmission: the model with known gains, play and carryover
turns the commanded racks of a sweep into tip poses, with a tracker's noise;
the fit must find them again within 5 %.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from hypothesis import given, settings, strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from catheter_kinematics import calibration
from catheter_kinematics.model import CatheterModel, quaternion_from_rotation
from catheter_kinematics.robot import DEFAULTS, default, from_dict

TRUE = {**DEFAULTS, 'transmission_gains': [0.13, 0.14, 0.16, 0.15],
        'backlash': [2.0e-4, 1.5e-4, 2.0e-4, 2.5e-4], 'bend_carryover': [0.6, 0.0]}
TRACKER_NOISE = 0.14e-3   # m, one standard deviation per coordinate (an Aurora's jitter)
STEP = 0.01               # s between two rack_commands
POSE_EVERY = 2            # rack_commands per tracker sample (50 Hz)


def sweep(true_values=TRUE, count=40, noise=TRACKER_NOISE, seed=0, reach=5.0):
    """(rack times, racks, pose times, poses) of a sweep through a simulated transmission.

    The racks ramp to each of ``count`` configurations (``reach`` times the
    uncalibrated model's racks, as a real transmission needs) and hold 1.2 s;
    the tendons follow through the play, the tracker sees their tip.
    """
    truth, nominal = CatheterModel(from_dict(true_values)), CatheterModel(default())
    rng = np.random.default_rng(seed)
    play = np.array(true_values['backlash'])
    racks_now, load = np.zeros(4), np.zeros(4)
    time, rack_times, racks, pose_times, poses = 0.0, [], [], [], []
    for _ in range(count):
        theta = rng.uniform(0.0, 0.9, 2) * nominal.max_bend
        phi = rng.uniform(-math.pi, math.pi, 2)
        target = reach * nominal.racks_from_configuration(np.column_stack([theta * np.cos(phi),
                                                                           theta * np.sin(phi)]).ravel())
        start = racks_now
        for k in range(140):   # 0.2 s ramp, 1.2 s hold
            racks_now = start + (target - start) * min(1.0, (k + 1) / 20)
            load = np.clip(load, racks_now - play / 2, racks_now + play / 2)
            time += STEP
            rack_times.append(time)
            racks.append(racks_now.copy())
            if k % POSE_EVERY == 0:
                pose = truth.tip_pose(truth.configuration_from_racks(load)).copy()
                pose[:3, 3] += rng.normal(0.0, noise, 3)
                pose_times.append(time)
                poses.append(pose)
    return rack_times, racks, pose_times, poses


def test_the_fit_recovers_known_gains_play_and_carryover_within_5_percent():
    recorded = calibration.holds(*sweep(), n_actuators=4)
    result = calibration.calibrate(default(), recorded)
    found = result.values
    print(f"\ngains {found['transmission_gains']}\nbacklash {found['backlash']}\n"
          f"carryover {found['bend_carryover']}\nbefore {result.before.line()}\nafter {result.after.line()}")
    assert found['transmission_gains'] == pytest.approx(TRUE['transmission_gains'], rel=0.05)
    assert found['backlash'] == pytest.approx(TRUE['backlash'], rel=0.05)
    assert found['bend_carryover'][0] == pytest.approx(TRUE['bend_carryover'][0], rel=0.05)
    assert found['bend_carryover'][-1] == 0.0
    assert result.backlash_fitted == [True] * 4
    assert result.held_out_samples == 10 and result.fit_samples == 30
    assert result.after.position_rms < 0.1 * result.before.position_rms
    assert result.after.position_max < 0.5e-3


def test_the_fit_recovers_a_known_pretension_stretch_within_5_percent():
    """Pretensioned pairs: near straight a rack bends its segment further per mm (both tendons pull)."""
    true = {**TRUE, 'pretension_stretch': [1.5e-4] * 4}
    recorded = calibration.holds(*sweep(true_values=true), n_actuators=4)
    found = calibration.calibrate(default(), recorded).values
    print(f"\ngains {found['transmission_gains']}\npretension_stretch {found['pretension_stretch']}")
    assert found['pretension_stretch'] == pytest.approx(true['pretension_stretch'], rel=0.05)
    assert found['transmission_gains'] == pytest.approx(true['transmission_gains'], rel=0.05)
    assert found['backlash'] == pytest.approx(true['backlash'], rel=0.05)


def test_a_second_pass_keeps_the_play_and_refits_the_gains_from_the_first():
    """--keep-backlash: the description's play stays as it is (even where the racks came from both
    sides), the gains and carryover are fitted from the description's values."""
    first = {**DEFAULTS, 'transmission_gains': [0.2] * 4, 'backlash': [1.9e-4, 1.6e-4, 2.1e-4, 2.4e-4],
             'bend_carryover': [0.5, 0.0]}
    recorded = calibration.holds(*sweep(seed=1), n_actuators=4)
    result = calibration.calibrate(from_dict(first), recorded, fit_backlash=False)
    found = result.values
    assert found['backlash'] == first['backlash']
    assert result.backlash_fitted == [False] * 4
    assert found['transmission_gains'] == pytest.approx(TRUE['transmission_gains'], rel=0.05)
    assert found['bend_carryover'][0] == pytest.approx(TRUE['bend_carryover'][0], rel=0.05)


def test_the_parameter_file_passes_for_kinematics_node_and_names_its_figures():
    result = calibration.calibrate(default(), calibration.holds(*sweep(), n_actuators=4))
    text = calibration.parameter_file(result, source='a test')
    parameters = yaml.safe_load(text)['kinematics_node']['ros__parameters']
    assert set(parameters) == {'transmission_gains', 'backlash', 'bend_carryover', 'pretension_stretch'}
    from_dict({**DEFAULTS, **parameters})   # a valid description
    assert 'before: position max' in text and 'after:  position max' in text


@pytest.mark.parametrize('change, reason', [
    (dict(count=8), 'too few settled holds'),
    (dict(noise=3e-3), 'too noisy'),
    (dict(true_values=DEFAULTS, reach=1.0), 'does not beat the present parameters'),
])
@pytest.mark.slow
def test_bad_data_is_refused_saying_why(change, reason):
    recorded = calibration.holds(*sweep(**change), n_actuators=4)
    with pytest.raises(calibration.CalibrationRefused, match=reason):
        calibration.calibrate(default(), recorded)


def test_no_holds_at_all_is_refused():
    with pytest.raises(calibration.CalibrationRefused, match='no settled holds'):
        calibration.calibrate(default(), calibration.holds([], [], [], [], n_actuators=4))
    moving = np.linspace(0.0, 1e-3, 300)[:, None] * np.ones(4)   # never still: no hold
    times = np.arange(300) * STEP
    recorded = calibration.holds(times, moving, times, [np.eye(4)] * 300, n_actuators=4)
    assert recorded.samples == []


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-0.01, 0.01), min_size=1, max_size=30), st.floats(0.0, 1e-3))
def test_the_tendons_stay_within_half_the_play_of_the_rack(commands, play):
    load = calibration.loads([np.array(commands)], [play])[0]
    assert np.all(np.abs(load - np.array(commands)) <= play / 2 + 1e-15)
    if play == 0.0:
        assert np.array_equal(load, np.array(commands))


def _write_bag(path, recording, with_tip_pose=True):
    from catheter_bags.bag_format import BagWriter
    rack_times, racks, pose_times, poses = recording
    names = DEFAULTS['actuator_names']
    with BagWriter(path) as writer:
        writer.add_topic('rack_command', 'sensor_msgs/msg/JointState')
        if with_tip_pose:
            writer.add_topic('tip_pose', 'geometry_msgs/msg/PoseStamped')
        events = [(t, 'rack_command', r) for t, r in zip(rack_times, racks)]
        if with_tip_pose:
            events += [(t, 'tip_pose', p) for t, p in zip(pose_times, poses)]
        for t, topic, value in sorted(events, key=lambda e: (e[0], e[1])):
            ns = int(round(t * 1e9))
            if topic == 'rack_command':
                message = JointState(name=list(names), position=[float(x) for x in value])
            else:
                message = PoseStamped()
                message.header.frame_id = 'catheter_base'
                p = message.pose.position
                p.x, p.y, p.z = (float(x) for x in value[:3, 3])
                o = message.pose.orientation
                o.x, o.y, o.z, o.w = quaternion_from_rotation(value[:3, :3])
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            writer.write(topic, ns, serialize_message(message))


def _calibrate_bag(tmp_path, bag):
    output = tmp_path / 'handle.yaml'
    result = subprocess.run([sys.executable, '-m', 'catheter_kinematics.calibrate_transmission',
                             '--from-bag', str(bag), '--output', str(output)],
                            capture_output=True, text=True, timeout=120)
    return result, output


def test_from_bag_writes_the_parameter_file_of_a_recorded_sweep(tmp_path):
    _write_bag(tmp_path / 'sweep', sweep())
    result, output = _calibrate_bag(tmp_path, tmp_path / 'sweep')
    print(result.stdout, result.stderr)
    assert result.returncode == 0, result.stderr
    assert 'held-out tip error' in result.stdout
    parameters = yaml.safe_load(output.read_text())['kinematics_node']['ros__parameters']
    assert parameters['transmission_gains'] == pytest.approx(TRUE['transmission_gains'], rel=0.05)
    assert parameters['backlash'] == pytest.approx(TRUE['backlash'], rel=0.05)


def test_from_bag_without_tip_pose_exits_2_and_writes_nothing(tmp_path):
    _write_bag(tmp_path / 'no_tracker', sweep(count=10), with_tip_pose=False)
    result, output = _calibrate_bag(tmp_path, tmp_path / 'no_tracker')
    assert result.returncode == 2
    assert 'no tip_pose' in result.stderr
    assert not output.exists()


def test_the_sweep_moves_to_each_target_holds_there_and_ends_straight():
    targets = [np.array([0.2, 0.0, -0.1, 0.1]), np.array([0.0, 0.3, 0.0, 0.0])]
    sweep = calibration.Sweep(targets, max_rate=0.3, hold=0.5)
    q, now, visited, dt = np.zeros(4), 0.0, [], 0.01
    while True:
        rates = sweep.rates(q, now)
        if rates is None:
            break
        assert np.max(np.abs(rates)) <= 0.3 + 1e-12
        if not np.any(rates) and (not visited or np.max(np.abs(q - visited[-1])) > 1e-9):
            visited.append(q.copy())   # a hold began here
        q = q + rates * dt
        now += dt
        assert now < 30.0
    assert len(visited) == 3
    for seen, target in zip(visited, targets + [np.zeros(4)]):
        assert np.max(np.abs(seen - target)) < calibration.ARRIVED


def test_a_move_a_limit_holds_back_ends_in_a_hold_where_it_is():
    sweep = calibration.Sweep([np.array([1.0, 0.0])], max_rate=0.5, hold=0.2)
    now = 0.0
    while sweep.index == 0 and not sweep.holding:
        sweep.rates(np.zeros(2), now)   # the configuration never moves
        now += 0.01
    assert now == pytest.approx(calibration.MOVE_GRACE + 1.0 / 0.5, abs=0.02)
