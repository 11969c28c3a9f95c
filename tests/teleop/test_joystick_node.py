"""joystick_node as a process, fed through a fake joystick device (a FIFO) or /joy."""

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import Joy
from std_srvs.srv import Trigger

from catheter_msgs.msg import BendVelocity
from catheter_teleop.fake_pad import AXIS_FULL, FakePad
from tests.teleop.stand_in import KinematicsStandIn

DEADMAN, MODE, ESTOP, HOME = 4, 6, 1, 7
LX, LY, RX, RY = 0, 1, 3, 4
TRIGGERS_AT_REST = {2: -AXIS_FULL, 5: -AXIS_FULL}  # kernel units: xpad triggers rest at -32767
PARAMS = {'rate': 50.0, 'reopen_interval': 0.2, 'initial_mode': 'tip', 'max_tip_speed': 0.004,
          'speed_steps': [0.5, 1.0], 'initial_speed_step': 1, 'insertion_enabled': True,
          'diagnostics_period': 0.25}


def pad_status(message, level, text=''):
    return any(s.name.endswith(': pad') and s.level == level and text in s.message for s in message.status)


def seen(probe, collector, predicate, timeout=5.0, what=None):
    """Wait for a matching message among all collected so far (since the last clear)."""
    return probe.wait_until(lambda: next((m for m in collector.messages if predicate(m)), None), timeout,
                            what or f'a matching message on {collector.topic}')


def is_zero_twist(message):
    return message.twist.linear.x == message.twist.linear.y == message.twist.linear.z == 0.0


@pytest.fixture
def device_graph(graph, probe, tmp_path):
    pad = FakePad(tmp_path / 'js0')
    process = graph.start('joystick_node', params={**PARAMS, 'device': pad.path})
    topics = {
        'tip': probe.collect('tip_velocity', TwistStamped),
        'bend': probe.collect('bend_velocity', BendVelocity),
        'diagnostics': probe.collect('diagnostics', DiagnosticArray),
    }
    KinematicsStandIn(probe, topics['tip'], topics['bend'])
    topics['diagnostics'].wait_for(lambda m: pad_status(m, DiagnosticStatus.WARN, 'cannot open'), timeout=20.0,
                                   what='a WARN: the device is missing at start')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    topics['diagnostics'].wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=5.0,
                                   what='the pad connected')
    yield pad, process, topics
    pad.unplug()


def test_deadman_stick_and_release(device_graph, probe):
    pad, _, topics = device_graph
    tip = topics['tip']
    pad.axis(LX, AXIS_FULL)  # stick right, no deadman: nothing
    probe.spin_for(0.3)
    assert tip.messages == []

    pad.button(DEADMAN, True)
    moving = tip.wait_for(lambda m: m.twist.linear.x > 0, timeout=5.0, what='tip motion')
    assert moving.header.frame_id == 'catheter_tip'
    assert moving.twist.linear.x == pytest.approx(0.004)  # full stick, speed scale 1
    assert moving.twist.linear.y == 0.0
    tip.wait_for_count(len(tip.messages) + 5, timeout=5.0)  # a steady stream while held

    pad.axis(LX, AXIS_FULL // 2)  # half deflection: rescaled past the 12 % deadzone
    half = (0.5 - 0.12) / (1 - 0.12) * 0.004
    tip.wait_for(lambda m: m.twist.linear.x == pytest.approx(half, rel=1e-3), timeout=5.0)

    pad.button(DEADMAN, False)
    tip.wait_for(is_zero_twist, timeout=5.0, what='one zero on release')
    count = len(tip.messages)
    probe.spin_for(0.3)
    assert len(tip.messages) == count  # silence after the zero


def test_a_press_before_anyone_listens_moves_only_after_a_zero_reached_the_first_listener(
        graph, probe, tmp_path):
    # The race of a graph still discovering itself, made certain: nobody subscribes at the
    # press. At the highest rate, an acknowledgement takes longer than a tick.
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    graph.start('joystick_node', params={**PARAMS, 'rate': 200.0, 'device': pad.path})
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=20.0, what='the pad connected')
    pad.axis(LX, AXIS_FULL)
    pad.button(DEADMAN, True)
    diagnostics.wait_for(lambda m: any(s.name.endswith(': pad') and any(
        v.key == 'engaged' and v.value == 'True' for v in s.values) for s in m.status),
        timeout=5.0, what='engaged')
    probe.spin_for(0.3)  # arming, with nobody to hear it (nor a catheter_state)
    tip = probe.collect('tip_velocity', TwistStamped)
    KinematicsStandIn(probe, tip)
    tip.wait_for(lambda m: m.twist.linear.x > 0, timeout=10.0, what='tip motion')
    assert is_zero_twist(tip.messages[0])


def test_without_catheter_state_a_press_moves_nothing_and_says_why(graph, probe, tmp_path):
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    process = graph.start('joystick_node', params={**PARAMS, 'device': pad.path})
    tip = probe.collect('tip_velocity', TwistStamped)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=20.0, what='the pad connected')
    pad.axis(LX, AXIS_FULL)
    pad.button(DEADMAN, True)
    pressed = time.monotonic()
    diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.WARN, 'no catheter_state from kinematics_node'),
                         timeout=10.0, what='a WARN: the press waits for catheter_state')
    probe.spin_for(2.5)
    assert tip.messages and all(is_zero_twist(m) for m in tip.messages)   # the press's zeros, nothing else
    logged = process.output().count('no catheter_state from kinematics_node')
    assert 1 <= logged <= (time.monotonic() - pressed) / 2.0 + 1   # after 2 s, then at most every 2 s
    KinematicsStandIn(probe, tip)   # kinematics_node comes up: the same press moves
    tip.wait_for(lambda m: m.twist.linear.x > 0, timeout=5.0, what='tip motion')
    diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=5.0, what='OK again')


def test_unplug_zero_diagnostic_and_a_fresh_press_after_replug(device_graph, probe):
    pad, process, topics = device_graph
    tip, diagnostics = topics['tip'], topics['diagnostics']
    pad.button(DEADMAN, True)
    pad.axis(LY, -AXIS_FULL)  # up
    tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0)

    diagnostics.clear()
    pad.unplug(remove=True)
    tip.wait_for(is_zero_twist, timeout=5.0, what='a zero when the pad vanishes')
    seen(probe, diagnostics, lambda m: pad_status(m, DiagnosticStatus.ERROR, 'pad lost'))
    assert 'pad lost' in process.output()

    # Back, with the deadman still held and the stick still up: no motion.
    diagnostics.clear()
    pad.plug(init_buttons=[DEADMAN], init_axes={**TRIGGERS_AT_REST, LY: -AXIS_FULL})
    seen(probe, diagnostics, lambda m: pad_status(m, DiagnosticStatus.OK))
    count = len(tip.messages)
    probe.spin_for(0.4)
    assert len(tip.messages) == count
    pad.button(DEADMAN, False)
    pad.button(DEADMAN, True)
    tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0, what='motion after a fresh press')


def test_malformed_records_and_unknown_inputs_stop_without_a_crash(device_graph, probe, graph):
    pad, _, topics = device_graph
    tip, diagnostics = topics['tip'], topics['diagnostics']
    pad.button(200, True)  # a button and an axis the mapping does not know
    pad.axis(250, AXIS_FULL)
    pad.button(DEADMAN, True)
    pad.axis(LX, -AXIS_FULL)
    tip.wait_for(lambda m: m.twist.linear.x < 0, timeout=5.0)
    diagnostics.clear()
    pad.write(b'\x00\x00\x00\x00\x07\x00\x09\x00')  # type 0x09: no such event
    tip.wait_for(is_zero_twist, timeout=5.0, what='a zero on a corrupt stream')
    error = seen(probe, diagnostics, lambda m: pad_status(m, DiagnosticStatus.ERROR, 'malformed record'))
    after = diagnostics.messages.index(error)
    probe.wait_until(lambda: any(pad_status(m, DiagnosticStatus.OK) for m in diagnostics.messages[after:]),
                     5.0, 'the stream reopened')
    count = len(tip.messages)
    probe.spin_for(0.3)
    assert len(tip.messages) == count  # still held, but no fresh press
    graph.check_alive()


def test_mode_switch_speed_steps_and_segment_mode(device_graph, probe):
    pad, process, topics = device_graph
    tip, bend = topics['tip'], topics['bend']
    pad.button(MODE, True)
    pad.button(MODE, False)
    pad.button(0, True)  # A: speed down to 0.5
    # A tick that switches modes never engages: press the deadman after it.
    probe.wait_until(lambda: 'bend mode' in process.output(), 5.0, 'the mode switch')
    pad.button(DEADMAN, True)
    pad.axis(LY, -AXIS_FULL)  # segment 1 +v
    pad.axis(RX, AXIS_FULL)  # segment 2 +u
    command = bend.wait_for(lambda m: m.v_rate[0] > 0 and m.u_rate[1] > 0, timeout=5.0)
    rate = 0.5 * math.radians(10.0)
    assert list(command.u_rate) == pytest.approx([0.0, rate])
    assert list(command.v_rate) == pytest.approx([rate, 0.0])
    assert command.insertion_rate == 0.0
    assert tip.messages == []
    pad.axis(5, AXIS_FULL)  # RT fully pressed: advance
    bend.wait_for(lambda m: m.insertion_rate == pytest.approx(0.5 * 0.002), timeout=5.0)
    pad.button(DEADMAN, False)
    bend.wait_for(lambda m: not any(m.u_rate) and not any(m.v_rate) and m.insertion_rate == 0.0, timeout=5.0)


def test_buttons_call_the_services(device_graph, probe):
    pad, process, _ = device_graph
    calls = []

    def answer(name):
        def callback(request, response):
            calls.append(name)
            response.success = True
            response.message = f'{name} ok'
            return response
        return callback

    for name in ('estop', 'home', 'clear_fault'):
        probe.node.create_service(Trigger, name, answer(name))

    def press(button, name):
        # Pressed again until answered: the node may not have discovered the service yet.
        def pressed_and_checked():
            pad.button(button, True)
            probe.spin_for(0.1)
            pad.button(button, False)
            probe.spin_for(0.1)
            return name in calls
        probe.wait_until(pressed_and_checked, 10.0, f'the {name} call')

    press(ESTOP, 'estop')
    press(HOME, 'home')
    press(2, 'clear_fault')  # X
    count = calls.count('estop')
    pad.button(ESTOP, True)
    probe.wait_until(lambda: calls.count('estop') > count, 10.0, 'one more estop call')
    probe.spin_for(0.3)
    assert calls.count('estop') == count + 1  # once per press, though held
    probe.wait_until(lambda: 'estop done' in process.output(), 5.0, 'the answer logged')


def test_joy_input_path(graph, probe):
    process = graph.start('joystick_node', params={**PARAMS, 'input': 'joy', 'joy_timeout': 0.3})
    tip = probe.collect('tip_velocity', TwistStamped)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    KinematicsStandIn(probe, tip)
    joy = probe.publisher('joy', Joy)
    probe.wait_for_subscribers('joy', timeout=20.0)
    state = {'axes': [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 'buttons': [0] * 11, 'on': True}

    def publish():
        if state['on']:
            joy.publish(Joy(axes=state['axes'], buttons=state['buttons']))

    probe.node.create_timer(0.05, publish)  # like joy's autorepeat at 20 Hz
    diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=10.0)
    state['buttons'] = [int(n == DEADMAN) for n in range(11)]
    state['axes'] = [0.0, 1.0, 1.0, 0.0, 0.0, 1.0]  # stick up
    tip.wait_for(lambda m: m.twist.linear.y == pytest.approx(0.004), timeout=5.0)

    # Short arrays: the deadman is missing, so it reads as released.
    state['buttons'] = [0, 0]
    state['axes'] = [1.0]
    tip.wait_for(is_zero_twist, timeout=5.0, what='a zero on a short Joy')
    count = len(tip.messages)
    probe.spin_for(0.3)
    assert len(tip.messages) == count
    assert 'Joy has 1 axes and 2 buttons; mapping xbox uses 6 axes and 8 buttons' in process.output()

    # A NaN is refused and stops; a fresh press resumes.
    state['buttons'] = [int(n == DEADMAN) for n in range(11)]
    state['axes'] = [0.0, 1.0, 1.0, 0.0, 0.0, 1.0]
    tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0)
    state['axes'] = [math.nan, 1.0, 1.0, 0.0, 0.0, 1.0]
    tip.wait_for(is_zero_twist, timeout=5.0, what='a zero on a bad Joy')
    seen(probe, diagnostics, lambda m: any(s.level == DiagnosticStatus.WARN and 'axes[0]' in s.message
                                           for s in m.status))
    state['axes'] = [0.0, 1.0, 1.0, 0.0, 0.0, 1.0]
    probe.spin_for(0.3)
    assert is_zero_twist(tip.latest)  # held, but no fresh press

    # The Joy stream dies while moving: zero and an ERROR.
    state['buttons'] = [0] * 11
    probe.spin_for(0.2)
    state['buttons'] = [int(n == DEADMAN) for n in range(11)]
    tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0)
    diagnostics.clear()
    state['on'] = False
    tip.wait_for(is_zero_twist, timeout=5.0, what='a zero when Joy stops')
    seen(probe, diagnostics, lambda m: pad_status(m, DiagnosticStatus.ERROR, 'no Joy message'))


@pytest.mark.parametrize('params, message', [
    ({'mapping': '/nonexistent/pad.yaml'}, "parameter 'mapping'"),
    ({'input': 'bluetooth'}, "parameter 'input'"),
    ({'speed_steps': [1.0, 0.5]}, 'speed_steps: steps must increase strictly'),
])
def test_bad_configuration_fails_fast(graph, params, message):
    process = graph.start('joystick_node', params=params, expect_exit=True)
    assert process.wait(timeout=30.0) == 2
    assert message in process.output()


STOP_RUNS = 30  # joystick_nodes stopped with SIGINT while the operator holds the deadman


def test_a_stopped_joystick_node_always_delivers_its_zero(graph, probe):
    """Stopping is a release: the last command a subscriber gets from a stopped
    joystick_node is a zero, every time (its reliable sample is acknowledged before exit)."""
    tip = probe.collect('tip_velocity', TwistStamped)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    KinematicsStandIn(probe, tip)
    joy = probe.publisher('joy', Joy)
    at_rest = {'axes': [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 'buttons': [0] * 11}
    held_up = {'axes': [0.0, 1.0, 1.0, 0.0, 0.0, 1.0], 'buttons': [int(n == DEADMAN) for n in range(11)]}
    pad = dict(at_rest)
    probe.node.create_timer(0.02, lambda: joy.publish(Joy(**pad)))  # a pad at 50 Hz
    last_commands = []
    for run in range(STOP_RUNS):
        pad.update(at_rest)
        tip.clear()
        diagnostics.clear()
        process = graph.start('joystick_node', params={**PARAMS, 'input': 'joy'}, name=f'joystick-{run}')
        diagnostics.wait_for(lambda m: pad_status(m, DiagnosticStatus.OK), timeout=20.0,
                             what=f'run {run}: the pad connected')
        pad.update(held_up)  # press the deadman and hold it, stick up
        tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0, what=f'run {run}: tip motion')
        assert graph.stop(process) == 0, graph.report()  # SIGINT while the deadman is held
        probe.spin_for(0.1)
        last_commands.append(tip.messages[-1])
    moving_at_the_end = [run for run, m in enumerate(last_commands) if not is_zero_twist(m)]
    print(f'joystick_node stops: the last command was not a zero in {len(moving_at_the_end)} of '
          f'{STOP_RUNS} runs')
    assert moving_at_the_end == []
