"""kinematics_node with sim_node, both as processes through their entry points."""

import math
import time
from itertools import pairwise

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from catheter_common.stamps import stamp_seconds
from catheter_kinematics import robot as robot_module
from catheter_kinematics.kinematics_node import MAX_STEP_PERIODS
from catheter_kinematics.model import CatheterModel
from catheter_msgs.msg import BendVelocity, CatheterState
from tests.kinematics.driving import drive

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
RATE = 50.0  # Hz, both nodes: light on a shared machine
TIMEOUT = 0.2  # s, command_timeout
MODEL = CatheterModel(robot_module.default())


def _positions(message):
    order = [list(message.name).index(n) for n in NAMES]
    return np.array([message.position[i] for i in order])


def _measured_tip(message):
    return MODEL.tip_pose(MODEL.configuration_from_racks(_positions(message)))[:3, 3]


def _start(graph, probe, initial=None, **params):
    sim_params = {'rate': RATE}
    if initial is not None:
        sim_params['initial_positions'] = [float(x) for x in initial]
    graph.start('sim_node', params=sim_params)
    states = probe.collect('joint_states', JointState)
    states.wait_for(timeout=20.0, what='the first joint_states')
    commands = probe.collect('rack_command', JointState)
    catheter = probe.collect('catheter_state', CatheterState)
    graph.start('kinematics_node', params={'rate': RATE, 'command_timeout': TIMEOUT, **params})
    commands.wait_for(timeout=20.0, what='the first rack_command')
    probe.wait_for_subscribers('tip_velocity', timeout=20.0)
    # a process left over from another run in this domain would mix its racks in
    assert probe.node.count_publishers('joint_states') == 1, 'a stray joint_states publisher'
    return states, commands, catheter


def _tip_velocity(x=0.0, y=0.0, z=0.0, frame='catheter_base'):
    def make():
        message = TwistStamped()
        message.header.frame_id = frame
        message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = x, y, z
        return message
    return make


def test_tip_velocity_moves_the_measured_tip_that_way_and_release_stops_it(graph, probe):
    states, commands, _ = _start(graph, probe)
    publisher = probe.publisher('tip_velocity', TwistStamped)
    # two legs, the second from where the first ended; both far from the limits
    for velocity in [(0.004, 0.0, 0.0), (-0.002, 0.003, 0.0)]:
        start_tip = _measured_tip(states.wait_for(timeout=5.0))
        last_stamp = drive(probe, publisher, _tip_velocity(*velocity), seconds=1.2)
        probe.spin_for(0.6)  # released: command_timeout, then the racks settle
        end = states.wait_for(timeout=5.0)
        moved = _measured_tip(end) - start_tip
        commanded = np.array(velocity)
        angle = math.degrees(math.acos(
            moved @ commanded / np.linalg.norm(moved) / np.linalg.norm(commanded)))
        print(f'commanded {commanded} m/s, tip moved {moved} m, {angle:.2f} deg off')
        assert np.linalg.norm(moved) > 1e-3, moved  # it did move, about 5 mm
        assert angle < 10.0, (moved, commanded)

        # Stamps from the node clock: no rack command after the command's age
        # passed command_timeout (plus the period of the step that noticed) moved.
        stopped_after = last_stamp + TIMEOUT + 1.0 / RATE
        late = [m for m in commands.messages if stamp_seconds(m.header.stamp) > stopped_after]
        assert len(late) >= 5  # about 19 at 50 Hz; fewer on a starved machine
        for a, b in pairwise(late):
            assert np.array_equal(_positions(a), _positions(b))
        # and the racks stand where they were last commanded
        np.testing.assert_allclose(_positions(end), _positions(late[-1]), atol=1e-12)
        commands.clear()


def test_start_off_zero_does_not_jump_and_home_brings_it_straight(graph, probe):
    initial = [0.0002, -0.0001, 0.00015, 0.00005]  # m
    states, commands, catheter = _start(graph, probe, initial=initial, home_speed=1.0)
    first = commands.messages[0]
    np.testing.assert_allclose(_positions(first), initial, atol=1e-12)
    probe.spin_for(0.5)
    for message in commands.messages:
        np.testing.assert_allclose(_positions(message), initial, atol=1e-12)
    state = catheter.wait_for(timeout=5.0)
    assert state.mode == CatheterState.MODE_HOLD
    # A command from there moves at no more than the rack speed limit.
    publisher = probe.publisher('tip_velocity', TwistStamped)
    commands.clear()
    drive(probe, publisher, _tip_velocity(0.0, 0.003), seconds=0.5)
    limit = MODEL.robot.array('max_speed')
    previous = np.array(initial)
    previous_stamp = stamp_seconds(first.header.stamp)
    moved = False
    for message in commands.messages:
        positions = _positions(message)
        dt = stamp_seconds(message.header.stamp) - previous_stamp
        assert np.all(np.abs(positions - previous)
                      <= limit * min(dt, MAX_STEP_PERIODS / RATE) + 1e-12)
        moved |= bool(np.any(positions != previous))
        previous, previous_stamp = positions, stamp_seconds(message.header.stamp)
    assert moved

    # home: back to straight, then holding
    response = probe.call(Trigger, 'home', timeout=10.0)
    assert response.success, response.message
    catheter.wait_for(lambda m: m.mode == CatheterState.MODE_HOMING, timeout=5.0)
    catheter.wait_for(lambda m: m.mode == CatheterState.MODE_HOLD, timeout=10.0, what='homed')
    states.wait_for(lambda m: np.max(np.abs(_positions(m))) < 1e-12, timeout=5.0,
                    what='all racks at zero')


def test_bad_commands_are_refused_and_the_racks_hold(graph, probe):
    _, commands, _ = _start(graph, probe)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    tip = probe.publisher('tip_velocity', TwistStamped)
    bend = probe.publisher('bend_velocity', BendVelocity)

    def refused(reason):
        return diagnostics.wait_for(
            lambda m: any(s.level == DiagnosticStatus.WARN and reason in s.message for s in m.status),
            timeout=5.0, what=f'a WARN diagnostic saying {reason!r}')

    def armed_then(publisher, still, bad):
        # a deadman press first (a valid zero in force), so only the refusal keeps the racks still
        drive(probe, publisher, still, seconds=0.05)
        drive(probe, publisher, bad, seconds=0.2, arm=False)

    armed_then(tip, _tip_velocity(0.0), _tip_velocity(0.001, frame='map'))
    refused("frame 'map'")
    armed_then(tip, _tip_velocity(0.0), _tip_velocity(math.nan))
    armed_then(bend, lambda: BendVelocity(u_rate=[0.0, 0.0], v_rate=[0.0, 0.0]),
               lambda: BendVelocity(u_rate=[0.1], v_rate=[0.1]))
    refused('1 u_rate and 1 v_rate values for 2 segments')
    armed_then(tip, _tip_velocity(0.0), _tip_velocity(5.0))
    probe.spin_for(0.3)
    assert all(np.all(_positions(m) == 0.0) for m in commands.messages)
    output = graph.processes[-1].output()
    assert "frame 'map'" in output and 'kinematics_node' in output


@pytest.mark.parametrize('params, named', [
    ({'segment_lengths': [0.07, -0.05]}, 'segment_lengths[1]'),
    ({'segment_weights': [1.0]}, 'segment_weights'),
])
def test_bad_parameter_fails_fast_naming_it(graph, params, named):
    process = graph.start('kinematics_node', params=params, expect_exit=True)
    assert process.wait(timeout=30.0) == 2
    assert named in process.output()


def test_slow_racks_stop_wind_up_and_the_insertion_stage_moves_beside_them(graph, probe):
    window = 0.0002  # m, following_window
    sim_speed = 0.0001  # m/s: the sim's racks follow 10x slower than commanded
    stage_parameters = {'insertion_joint': 'insertion', 'insertion_limits': [-0.05, 0.30]}
    graph.start('sim_node', params={'rate': RATE, 'max_speed': sim_speed, **stage_parameters})
    states = probe.collect('joint_states', JointState)
    states.wait_for(timeout=20.0, what='the first joint_states')
    commands = probe.collect('rack_command', JointState)
    catheter = probe.collect('catheter_state', CatheterState)
    graph.start('kinematics_node', params={'rate': RATE, 'following_window': window, **stage_parameters})
    first = commands.wait_for(timeout=20.0, what='the first rack_command')
    assert list(first.name) == NAMES + ['insertion']
    bend = probe.publisher('bend_velocity', BendVelocity)
    probe.wait_for_subscribers('bend_velocity', timeout=20.0)
    started = time.monotonic()
    drive(probe, bend, lambda: BendVelocity(u_rate=[1.0, 0.0], v_rate=[0.0, 0.0],
                                             insertion_rate=0.005), seconds=1.5)
    driven = time.monotonic() - started  # 1.5 s, more on a loaded machine
    measured = _positions(states.latest)
    commanded = _positions(commands.latest)
    assert 0.0 < measured[0] < 0.0003  # the slow rack moved, about 0.15 mm
    # ahead by at most the window, plus what the sim moves during up to 0.5 s of
    # message lag; without the window it would be about 1 mm ahead
    assert commanded[0] - measured[0] <= window + 0.5 * sim_speed
    assert any('following' in m.active_limits for m in catheter.messages)

    # the stage: 5 mm/s while commanded (and up to command_timeout after)
    probe.spin_for(0.5)
    insertion = states.latest.position[list(states.latest.name).index('insertion')]
    assert 0.002 < insertion <= 0.005 * (driven + TIMEOUT) + 1e-4
    state = catheter.wait_for(timeout=5.0)
    assert state.insertion_measured == pytest.approx(insertion, abs=1e-4)
    # the measured tip pose includes the insertion (the racks may still be moving:
    # take the configuration of the same message)
    q = np.array([[seg.u, seg.v] for seg in state.measured]).ravel()
    tip = MODEL.tip_pose(q, state.insertion_measured)
    assert state.tip_pose_measured.position.z == pytest.approx(tip[2, 3], abs=1e-12)

    # in tip mode, z (forward/back) drives the stage
    tip_velocity = probe.publisher('tip_velocity', TwistStamped)
    probe.wait_for_subscribers('tip_velocity', timeout=20.0)
    drive(probe, tip_velocity, _tip_velocity(0.0, 0.0, -0.005, frame='catheter_tip'), seconds=0.6)
    probe.spin_for(0.5)
    retracted = states.latest.position[list(states.latest.name).index('insertion')]
    assert retracted < insertion - 0.001


def test_without_joint_states_nothing_is_commanded_and_it_says_why(graph, probe):
    commands = probe.collect('rack_command', JointState)
    catheter = probe.collect('catheter_state', CatheterState)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    process = graph.start('kinematics_node', params={'startup_timeout': 0.5,
                                                     'diagnostics_period': 0.5})
    catheter.wait_for(lambda m: m.mode == CatheterState.MODE_WAITING, timeout=20.0)
    diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.ERROR and 'waiting for joint_states' in s.message
                      for s in m.status), timeout=10.0)
    probe.wait_until(lambda: 'no joint_states after' in process.output(), timeout=10.0,
                     what='the startup error in the log')
    assert commands.messages == []
