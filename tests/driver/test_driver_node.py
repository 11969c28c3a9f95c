"""driver_node as a process against the dxl_emulator process, through the real SDK."""

import math
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_driver.dxl_emulator import send_command
from tests.driver.driver_helpers import wait_until

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
DIRECTIONS = [1, -1, 1, -1]
TICKS_PER_MM = 0.001 / 0.005 * 4096 / (2 * math.pi)   # 5 mm pitch radius


def rack_command(positions, names=NAMES):
    return JointState(name=list(names), position=[float(p) for p in positions])


def start_emulator(graph, tmp_path, *extra):
    link, control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
    graph.start('dxl_emulator', args=['--link', link, '--control', control,
                                      '--positions', '1000', '2000', '3000', '4000', *extra],
                name='dxl_emulator', ready=(link, control))
    return link, control


def start_driver(graph, tmp_path, link, **params):
    settings = {'port': link, 'calibration_file': str(tmp_path / 'calibration.yaml'),
                'directions': DIRECTIONS, 'control_rate': 50.0, 'watchdog_timeout': 0.1,
                'diagnostics_rate': 5.0}
    settings.update(params)
    return graph.start('driver_node', params=settings, name='driver_node')


def servos(control):
    return send_command(control, 'snapshot')['servos']


@pytest.fixture
def driven(graph, probe, tmp_path):
    """Emulator + driver, calibrated at the emulator's start pose and enabled."""
    link, control = start_emulator(graph, tmp_path)
    driver = start_driver(graph, tmp_path, link, max_speed=0.01)
    states = probe.collect('joint_states', JointState)
    states.wait_for(timeout=30.0, what='the first joint_states')
    assert probe.call(Trigger, 'calibrate', timeout=15.0).success
    response = probe.call(SetBool, 'enable', SetBool.Request(data=True))
    assert response.success, response.message
    probe.wait_for_subscribers('rack_command')
    return driver, control, states, probe.publisher('rack_command', JointState)


def test_a_rack_trajectory_reaches_the_servos_as_ticks(driven, probe):
    _, control, states, commands = driven
    target = [0.002, 0.002, -0.001, 0.0]
    commands.publish(rack_command(target))
    reached = states.wait_for(lambda m: all(abs(a - b) < 2e-5 for a, b in zip(m.position, target)),
                              timeout=10.0, what='the racks at the target')
    assert list(reached.name) == NAMES and len(reached.effort) == 4
    goals = [servos(control)[str(i)]['goal_position'] for i in (1, 2, 3, 4)]
    expected = [zero + d * round(t * 1000 * TICKS_PER_MM)
                for zero, d, t in zip([1000, 2000, 3000, 4000], DIRECTIONS, target)]
    assert goals == expected


BAD_COMMANDS = [
    (rack_command([math.nan, 0, 0, 0]), 'not finite'),
    (JointState(name=NAMES, position=[0.001, 0.0, 0.0]), '4 names but 3 positions'),
    (rack_command([0.001, 0, 0, 0], names=['rack_1', 'rack_2', 'rack_3', 'rack_9']), 'unknown names'),
    (rack_command([0.001, 0, 0], names=['rack_1', 'rack_2', 'rack_3']), 'missing names'),
]


def test_bad_rack_commands_never_reach_the_bus(driven, probe):
    driver, control, states, commands = driven
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    before = servos(control)
    for bad, reason in BAD_COMMANDS:
        commands.publish(bad)
        diagnostics.wait_for(
            lambda m: any(s.level == DiagnosticStatus.WARN and reason in s.message
                          for s in m.status),
            timeout=10.0, what=f'a WARN diagnostic saying {reason!r}')
    assert 'refused rack_command' in driver.output()   # the log line is rate-limited
    probe.spin_for(0.3)
    after = servos(control)
    assert [after[k]['goal_position'] for k in after] == [before[k]['goal_position'] for k in before]


def test_sigkill_of_the_driver_stops_the_servos_through_the_watchdog(driven, graph, probe):
    driver, control, states, commands = driven
    commands.publish(rack_command([0.02, 0.0, 0.0, 0.0]))    # 2 s at 10 mm/s
    states.wait_for(lambda m: m.position[0] > 0.002, timeout=10.0, what='rack_1 moving')
    driver.expect_exit = True
    graph.send_signal(driver, signal.SIGKILL)
    driver.wait(timeout=10.0)
    wait_until(lambda: servos(control)['1']['bus_watchdog'] == -1, 5.0, 'the watchdog to trip')
    stopped = servos(control)['1']['position']
    time.sleep(0.3)
    assert servos(control)['1']['position'] == stopped
    assert stopped < 1000 + 15 * TICKS_PER_MM                # far short of the 20 mm goal


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_stop_signal_holds_the_present_position_and_closes_the_port(driven, graph, probe,
                                                                       signum):
    driver, control, states, commands = driven
    driver.expect_exit = True
    graph.send_signal(driver, signum)
    assert driver.wait(timeout=15.0) == 0
    assert 'safe state on exit: hold' in driver.output()
    snapshot = servos(control)['1']
    assert snapshot['torque_enable'] == 1 and snapshot['goal_position'] == round(snapshot['position'])


def test_missing_servo_fails_fast_naming_the_id(graph, probe, tmp_path):
    link, control = start_emulator(graph, tmp_path)
    send_command(control, 'no_reply 3 on')
    driver = start_driver(graph, tmp_path, link)
    driver.expect_exit = True
    assert driver.wait(timeout=30.0) == 2
    assert 'servo ID 3 does not answer' in driver.output()


STAGE_TICKS_PER_MM = 4096 / 8.0     # an 8 mm-per-revolution stage


def test_an_insertion_stage_is_one_more_joint_with_its_own_travel(graph, probe, tmp_path):
    link, control = start_emulator(graph, tmp_path, '--ids', '1', '2', '3', '4', '5',
                                   '--positions', '1000', '2000', '3000', '4000', '500')
    start_driver(graph, tmp_path, link, insertion_joint='insertion', insertion_id=5,
                 insertion_limits=[-0.01, 0.05], insertion_max_speed=0.01)
    states = probe.collect('joint_states', JointState)
    states.wait_for(timeout=30.0, what='the first joint_states')
    assert list(states.latest.name) == NAMES + ['insertion']
    assert probe.call(Trigger, 'calibrate', timeout=15.0).success
    assert probe.call(SetBool, 'enable', SetBool.Request(data=True)).success
    probe.wait_for_subscribers('rack_command')
    commands = probe.publisher('rack_command', JointState)
    commands.publish(rack_command([0.001, 0.0, 0.0, 0.0, 0.004], names=NAMES + ['insertion']))
    states.wait_for(lambda m: abs(m.position[4] - 0.004) < 2e-5 and abs(m.position[0] - 0.001) < 2e-5,
                    timeout=10.0, what='the stage at 4 mm and rack_1 at 1 mm')
    assert servos(control)['5']['goal_position'] == 500 + round(4 * STAGE_TICKS_PER_MM)
    # beyond the stage's own travel: refused whole, everything holds
    commands.publish(rack_command([0.0, 0.0, 0.0, 0.0, -0.05], names=NAMES + ['insertion']))
    probe.spin_for(0.3)
    assert servos(control)['5']['goal_position'] == 500 + round(4 * STAGE_TICKS_PER_MM)
    assert abs(states.latest.position[0] - 0.001) < 2e-5
    commands.publish(rack_command([0.0, 0.0, 0.0, 0.0, -0.01], names=NAMES + ['insertion']))
    states.wait_for(lambda m: abs(m.position[4] + 0.01) < 2e-5, timeout=10.0,
                    what='the stage at its lower limit, -10 mm')
    # the racks alone are not a whole command for a driver with a stage
    commands.publish(rack_command([0.002, 0.0, 0.0, 0.0]))
    probe.spin_for(0.3)
    assert servos(control)['1']['goal_position'] == 1000


@pytest.mark.parametrize('params, parameter', [
    ({'insertion_joint': 'insertion', 'insertion_id': 3}, 'insertion_id'),
    ({'insertion_joint': 'rack_2'}, 'insertion_joint'),
    ({'insertion_joint': 'insertion', 'insertion_limits': [0.01, 0.3]}, 'insertion_limits'),
])
def test_a_bad_stage_configuration_fails_fast_naming_the_parameter(graph, tmp_path, params,
                                                                   parameter):
    link, _ = start_emulator(graph, tmp_path)
    driver = start_driver(graph, tmp_path, link, **params)
    driver.expect_exit = True
    assert driver.wait(timeout=30.0) == 2
    assert f"parameter '{parameter}'" in driver.output()


def test_fault_diagnostic_and_recovery_through_clear_fault(driven, probe):
    driver, control, states, commands = driven
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    send_command(control, 'hw_error 2 overheating')
    diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.ERROR and 'overheating' in s.message
                      for s in m.status), timeout=10.0, what='an ERROR diagnostic on overheating')
    assert not probe.call(SetBool, 'enable', SetBool.Request(data=True)).success
    response = probe.call(Trigger, 'clear_fault', timeout=15.0)
    assert response.success, response.message
    assert probe.call(SetBool, 'enable', SetBool.Request(data=True)).success
    states.clear()
    states.wait_for_count(5, timeout=10.0)
    assert all(abs(p) < 2e-5 for m in states.messages for p in m.position)   # no jump


def test_port_vanishes_and_comes_back_without_a_jump(driven, probe):
    driver, control, states, commands = driven
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    commands.publish(rack_command([0.001, 0.0, 0.0, 0.0]))
    states.wait_for(lambda m: abs(m.position[0] - 0.001) < 2e-5, timeout=10.0, what='1 mm')
    send_command(control, 'unplug')
    diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.ERROR and 'port lost' in s.message
                      for s in m.status), timeout=10.0, what='an ERROR diagnostic: port lost')
    send_command(control, 'replug')
    diagnostics.wait_for(
        lambda m: any(s.message == 'enabled' for s in m.status), timeout=15.0,
        what='enabled again after the reconnect')
    states.clear()
    states.wait_for_count(5, timeout=10.0)
    assert all(abs(m.position[0] - 0.001) < 2e-5 for m in states.messages)
    assert 'connected to servos' in driver.output()


def test_a_stalled_servo_warns_at_the_current_limit_and_never_winds_up(driven, probe):
    driver, control, states, commands = driven
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    send_command(control, 'stall 4 on')
    commands.publish(rack_command([0.0, 0.0, 0.0, 0.01]))
    diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.WARN and 'current limit' in s.message
                      and 'servo 4' in s.name for s in m.status),
        timeout=10.0, what='a WARN diagnostic: servo 4 at the current limit')
    goal = servos(control)['4']['goal_position']
    assert abs(goal - 4000) <= round(2 * TICKS_PER_MM) + 1   # max_goal_step, not 10 mm
    send_command(control, 'stall 4 off')
    states.wait_for(lambda m: abs(m.position[3] - 0.01) < 2e-5, timeout=10.0,
                    what='rack_4 free again and at its target')


@pytest.mark.parametrize('fault, message', [
    ('no_reply 2 on', 'not answering: servo IDs [2]'),
    ('crc 3 on', 'Incorrect status packet'),
    ('stall 4 on 0.3', 'servo ID 4: overload'),
], ids=['no-reply', 'bad-crc', 'stall-overload'])
def test_each_fault_gives_an_error_diagnostic_and_torque_off(driven, probe, fault, message):
    driver, control, states, commands = driven
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    commands.publish(rack_command([0.0, 0.0, 0.0, 0.002]))
    send_command(control, fault)
    diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.ERROR and message in s.message
                      for s in m.status), timeout=15.0, what=f'an ERROR diagnostic: {message}')
    snapshot = servos(control)
    healthy = [k for k in snapshot if k != fault.split()[1]]
    assert all(snapshot[k]['torque_enable'] == 0 for k in healthy)
