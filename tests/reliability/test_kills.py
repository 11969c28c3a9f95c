"""SIGKILL of each node in turn during motion, then a restart: the catheter holds, and resumes
from the measured state without a jump, only after a fresh deadman press.

The graph: dxl_emulator (four XL330s on a pty, with the Bus Watchdog) <- driver_node <-
kinematics_node <- joystick_node reading a fake pad (a FIFO). The operator holds the deadman
and pushes the left stick (segment 1 bends) until the racks move, then one node is killed.
Hold time: from the kill to the last change of the measured racks (joint_states, or the
emulator's shafts when the driver is the one killed). It is printed (run with ``-s``); only
the safety property is asserted, with a generous bound.
"""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from catheter_driver.dxl_emulator import send_command
from catheter_kinematics.loop import WAITING_FOR_ZERO
from catheter_teleop.js_event import JsEvent
from tests.reliability.robot_graph import (AXIS_FULL, COMMAND_TIMEOUT, DEADMAN, FOLLOWING_WINDOW,
                                           HOLD_BOUND, KINEMATICS, LX, METRES_PER_TICK, NAMES,
                                           TRIGGERS_AT_REST, WATCHDOG_TIMEOUT, ZERO_TICKS,
                                           driver_params, joystick_params, largest_step,
                                           last_motion, start_robot, wait_teleop_ready)
from catheter_teleop.fake_pad import FakePad

TICK = METRES_PER_TICK
MOVED = 20 * TICK        # motion before the kill: 0.15 mm, about 0.4 s
JUMP = 0.1e-3            # m: a restart that jumped (to zero, say) would step more than this at once


def racks(message):
    order = [list(message.name).index(n) for n in NAMES]
    return np.array([message.position[i] for i in order])


class Operator:
    """The graph and the hand on the pad, with what the probe saw."""

    def __init__(self, graph, probe, tmp_path):
        self.graph, self.probe, self.tmp_path = graph, probe, tmp_path
        self.pad = FakePad(tmp_path / 'js0')
        self.pad.plug(init_axes=TRIGGERS_AT_REST)
        self.driver, self.link, self.control = start_robot(graph, tmp_path)
        self.states = probe.collect('joint_states', JointState)
        self.commands = probe.collect('rack_command', JointState)
        self.diagnostics = probe.collect('diagnostics', DiagnosticArray)
        self.states.wait_for(timeout=30.0, what='the first joint_states')
        self.kinematics = self.start_kinematics()
        self.joystick = self.start_joystick()
        self.commands.wait_for(timeout=20.0, what='the first rack_command')

    def start_kinematics(self):
        return self.graph.start('kinematics_node', params=KINEMATICS, name='kinematics_node')

    def start_joystick(self):
        process = self.graph.start('joystick_node', params=joystick_params(self.pad.path), name='joystick_node')
        wait_teleop_ready(self.diagnostics)
        return process

    def measured(self):
        return racks(self.states.wait_for(timeout=5.0, what='joint_states'))

    def press_and_push(self, direction):
        """A fresh deadman press (released first), the stick full one way."""
        self.pad.button(DEADMAN, False)
        self.probe.spin_for(0.1)
        self.pad.axis(LX, direction * AXIS_FULL)
        self.pad.button(DEADMAN, True)

    def wait_moving(self, start, sign=None, timeout=10.0):
        """Until rack_1 moved MOVED from ``start`` (in the direction ``sign``, if given)."""
        def moved(message):
            delta = racks(message)[0] - start[0]
            return abs(delta) >= MOVED and (sign is None or np.sign(delta) == sign)
        return racks(self.states.wait_for(moved, timeout=timeout, what='the racks moving'))

    def hold_after(self, killed_at, seconds=COMMAND_TIMEOUT + 1.5):
        """Spin ``seconds``; the hold time (s) from ``killed_at`` to the last motion of joint_states."""
        cursor = len(self.states.messages)
        self.probe.spin_for(seconds)
        times = self.states.arrivals[cursor - 1:]
        samples = [racks(m) for m in self.states.messages[cursor - 1:]]
        return last_motion(times, samples, killed_at, TICK / 2) - killed_at

    def wait_settled(self, quiet=0.5, timeout=15.0):
        """Until the measured racks reached the last rack_command (within a tick of rounding) and
        have not changed for ``quiet`` s (bounded); the last sample. A racks' standstill alone is
        no proof: on a loaded machine the motion after an enable may not have begun yet."""
        cursor = len(self.states.messages)

        def settled():
            times, samples = self.states.arrivals[cursor:], [racks(m) for m in self.states.messages[cursor:]]
            if not samples or self.commands.latest is None:
                return False
            if np.max(np.abs(samples[-1] - racks(self.commands.latest))) > TICK:
                return False
            low = high = samples[-1]
            still = len(samples) - 1      # the first of the samples since which nothing moved
            while still > 0:
                low, high = np.minimum(low, samples[still - 1]), np.maximum(high, samples[still - 1])
                if (high - low).max() > TICK / 2:
                    break
                still -= 1
            return times[-1] - times[still] >= quiet
        self.probe.wait_until(settled, timeout, f'the racks at the last rack_command, still for {quiet} s')
        return racks(self.states.latest)

    def assert_still(self, seconds, what):
        """Neither the measured racks nor rack_command change for ``seconds``."""
        states, commands = len(self.states.messages), len(self.commands.messages)
        self.probe.spin_for(seconds)
        measured = [racks(m) for m in self.states.messages[states:]]
        commanded = [racks(m) for m in self.commands.messages[commands:]]
        assert measured, f'no joint_states while checking that {what}'
        assert np.ptp(measured, axis=0).max() <= TICK / 2, f'the racks moved although {what}'
        if commanded:
            assert np.ptp(commanded, axis=0).max() <= 1e-9, f'rack_command changed although {what}'
        return measured[-1]


def _report(kind, hold):
    print(f'\nHOLD after SIGKILL of {kind}: last rack motion {hold:.3f} s after the kill')


@pytest.fixture
def operator(graph, probe, tmp_path):
    operator = Operator(graph, probe, tmp_path)
    yield operator
    operator.pad.unplug()


def test_sigkill_of_joystick_node_holds_within_the_command_timeout_and_a_restart_needs_a_fresh_press(
        operator, graph, probe):
    start = operator.measured()
    operator.press_and_push(+1)
    moved = operator.wait_moving(start)
    graph.kill(operator.joystick)
    hold = operator.hold_after(time.monotonic())
    _report('joystick_node', hold)
    assert hold < COMMAND_TIMEOUT + HOLD_BOUND
    held = operator.assert_still(0.5, 'joystick_node is dead')

    # Restarted while the hand still holds the deadman and the stick: the device's initial
    # state (JS_EVENT_INIT) reports them, which is not a press.
    operator.pad.write_events([JsEvent(0, AXIS_FULL, True, LX, True),
                               JsEvent(0, 1, False, DEADMAN, True)])
    restart = len(operator.commands.messages)
    operator.joystick = operator.start_joystick()
    operator.assert_still(1.0, 'the restarted joystick_node has seen no fresh press')

    sign = -np.sign(moved[0] - start[0])  # back the other way: a resumption, not a leftover
    operator.press_and_push(-1)
    operator.wait_moving(held, sign=sign)
    step = largest_step([racks(m) for m in operator.commands.messages[restart:]])
    assert step < JUMP, f'rack_command stepped {step * 1e3:.3f} mm at once'


def test_sigkill_of_kinematics_node_holds_and_a_restart_starts_from_the_measured_racks(
        operator, graph, probe):
    start = operator.measured()
    operator.press_and_push(+1)
    moved = operator.wait_moving(start)
    graph.kill(operator.kinematics)
    hold = operator.hold_after(time.monotonic())
    _report('kinematics_node', hold)
    assert hold < COMMAND_TIMEOUT + HOLD_BOUND
    operator.assert_still(0.5, 'kinematics_node is dead')

    # Restarted while joystick_node streams the pushed stick: the stream is ignored.
    restart = len(operator.commands.messages)
    operator.kinematics = operator.start_kinematics()
    first = racks(operator.commands.wait_for(timeout=20.0, what="the new kinematics_node's rack_command"))
    measured = operator.measured()
    assert np.max(np.abs(first - measured)) <= TICK, 'the restarted kinematics_node did not start at the racks'
    operator.diagnostics.wait_for(
        lambda m: any(s.name == 'kinematics_node: controller' and WAITING_FOR_ZERO in s.message
                      for s in m.status), timeout=10.0, what='kinematics_node saying it waits for a zero')
    held = operator.assert_still(1.0, 'the operator has not pressed the deadman again')

    sign = -np.sign(moved[0] - start[0])
    operator.press_and_push(-1)
    operator.wait_moving(held, sign=sign)
    step = largest_step([racks(m) for m in operator.commands.messages[restart:]])
    assert step < JUMP, f'rack_command stepped {step * 1e3:.3f} mm at once'


def _shafts(control):
    return send_command(control, 'snapshot')['servos']


def test_sigkill_of_driver_node_stops_the_servos_through_the_bus_watchdog_and_a_restart_waits_for_enable(
        operator, graph, probe):
    start = operator.measured()
    operator.press_and_push(+1)
    moved = operator.wait_moving(start)
    servos = _shafts(operator.control)
    times = [time.monotonic()]
    shafts = [[servos[str(i)]['position'] for i in (1, 2, 3, 4)]]
    graph.kill(operator.driver)
    killed_at = time.monotonic()
    while time.monotonic() < killed_at + WATCHDOG_TIMEOUT + 1.5:
        servos = _shafts(operator.control)
        times.append(time.monotonic())
        shafts.append([servos[str(i)]['position'] for i in (1, 2, 3, 4)])
        time.sleep(0.02)
    hold = last_motion(times, shafts, killed_at, 0.5) - killed_at
    _report('driver_node (emulated servos, bus watchdog)', hold)
    assert hold < WATCHDOG_TIMEOUT + HOLD_BOUND
    servos = _shafts(operator.control)
    assert all(servos[k]['bus_watchdog'] == -1 for k in servos), 'the bus watchdog did not trip'
    stopped = np.array(shafts[-1], dtype=float)

    # Restarted without enable_on_start: it reports where the shafts are and moves nothing.
    operator.driver = graph.start('driver_node', name='driver_node-restarted', params={
        **driver_params(operator.link, operator.tmp_path / 'calibration.yaml'), 'enable_on_start': False})
    measured = racks(operator.states.wait_for(timeout=30.0, what="the new driver's joint_states"))
    np.testing.assert_allclose(measured, (stopped - ZERO_TICKS) * TICK, atol=TICK / 2)
    servos = _shafts(operator.control)
    assert all(servos[k]['bus_watchdog'] != -1 for k in servos), 'the tripped watchdog was not cleared'
    operator.assert_still(1.0, 'the restarted driver is not enabled')
    assert np.array_equal([_shafts(operator.control)[str(i)]['position'] for i in (1, 2, 3, 4)], stopped)

    # Enabled again: at most the last command's following window, then a hold (kinematics_node
    # disarmed when joint_states stopped), although the operator still pushes the stick.
    response = probe.call(SetBool, 'enable', SetBool.Request(data=True), timeout=15.0)
    assert response.success, response.message
    after_enable = operator.wait_settled()
    assert np.max(np.abs(after_enable - measured)) <= FOLLOWING_WINDOW + 2 * TICK
    held = operator.assert_still(1.0, 'the operator has not pressed the deadman again')

    sign = -np.sign(moved[0] - start[0])
    operator.press_and_push(-1)
    operator.wait_moving(held, sign=sign)
