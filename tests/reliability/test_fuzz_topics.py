"""Property-based fuzzing of every subscribed topic of every control node.

Each test starts the node under test as a process (once per test: hypothesis
runs its examples against the same process), publishes generated hostile
messages from the probe (see :mod:`fuzz_strategies`) and, after each, checks:

- the process is alive (every probe wait fails at once if it died);
- nothing moves beyond the limits: every rack_command / joint_states stays
  finite and within the travel, bends within their limits, teleop commands
  within their speeds; and after a refused message the last safe state holds
  (the output does not change);
- a message the contract says is bad is refused with a diagnostic (the
  node's ``input <topic>`` status counts it);
- the next good command is obeyed.

Topics: kinematics_node (tip_velocity, bend_velocity, joint_states),
driver_node (rack_command, against the emulator), sim_node (rack_command),
task_node (catheter_state), joystick_node with input=joy (joy). The number
of examples per topic is short in CI; ``--fuzz-examples N`` (env
FUZZ_EXAMPLES) runs N per topic. The cases run per topic are printed.
"""

import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from hypothesis import HealthCheck, example, given, settings
from sensor_msgs.msg import JointState, Joy
from std_srvs.srv import SetBool, Trigger

from catheter_common.arming import press_lost, zero_in_force
from catheter_common.stamps import stamp_seconds
from catheter_msgs.msg import BendVelocity, CatheterState, SegmentState
from catheter_teleop.ros_io import SHARED_PARAMETERS
from tests.reliability import fuzz_strategies as fs
from tests.teleop.stand_in import KinematicsStandIn

TRAVEL = 0.03                     # kinematics rack_travel and sim/driver travel, m
BEND_LIMITS = (math.radians(38.0), math.radians(36.0))
CASES = {}                        # topic -> examples run, printed at the end


def _examples(request, ci_default):
    chosen = request.config.getoption('--fuzz-examples')
    return chosen if chosen > 0 else ci_default


FUZZ_SETTINGS = dict(deadline=None, database=None, derandomize=True,
                     suppress_health_check=list(HealthCheck))


@pytest.fixture(scope='module', autouse=True)
def _print_cases():
    yield
    print('\nfuzz cases per topic: ' + ', '.join(f'{k} {v}' for k, v in sorted(CASES.items())))


def _count(topic):
    CASES[topic] = CASES.get(topic, 0) + 1


def stamp_of(fields):
    sec, nanosec = fields
    return Time(sec=sec, nanosec=nanosec)


def now_stamp(probe):
    return probe.node.get_clock().now().to_msg()


class InputWatch:
    """The ``refused`` counters of the nodes' ``input <topic>`` diagnostics."""

    def __init__(self, probe):
        self.probe = probe
        self.diagnostics = probe.collect('diagnostics', DiagnosticArray)
        self._cursor = 0
        self.counts = {}

    def _update(self):
        messages = self.diagnostics.messages
        while self._cursor < len(messages):
            for status in messages[self._cursor].status:
                if ': input ' in status.name:
                    values = {kv.key: kv.value for kv in status.values}
                    self.counts[status.name] = int(values.get('refused', 0))
            self._cursor += 1

    def refused(self, name):
        self._update()
        return self.counts.get(name, 0)

    def wait_refused(self, name, count, timeout=5.0):
        self.probe.wait_until(lambda: self.refused(name) >= count, timeout,
                              f'diagnostic {name!r} counting {count} refused')
        return self.refused(name)


def joint_state(names, positions, velocity=(), effort=(), stamp=None):
    message = JointState(name=list(names), position=[float(p) for p in positions],
                         velocity=[float(v) for v in velocity], effort=[float(e) for e in effort])
    if stamp is not None:
        message.header.stamp = stamp
    return message


def assert_within(messages, travel, what):
    for message in messages:
        values = np.array(message.position[:4], dtype=float)
        assert np.all(np.isfinite(values)), f'{what}: not finite: {list(message.position)}'
        assert np.all(np.abs(values) <= travel + 1e-9), f'{what}: beyond the travel: {values}'


# --- kinematics_node ----------------------------------------------------------------------

# kinematics_node's log line when joint_states stopped for longer than command_timeout
FEEDBACK_LOST = 'no joint_states for longer than command_timeout'
COMMAND_TIMEOUT = 0.2   # s, kinematics_node's default


def test_fuzz_kinematics_node_inputs(graph, probe, request):
    # sim_node is the feedback (joint_states at 50 Hz); the fuzzed joint_states come in between
    graph.start('sim_node', params={'rate': 50.0})
    kinematics = graph.start('kinematics_node', params={'rate': 50.0, 'diagnostics_period': 0.1})
    watch = InputWatch(probe)
    feedback = probe.publisher('joint_states', JointState)
    tip = probe.publisher('tip_velocity', TwistStamped)
    bend = probe.publisher('bend_velocity', BendVelocity)
    commands = probe.collect('rack_command', JointState)
    states = probe.collect('catheter_state', CatheterState)
    probe.wait_for_subscribers('joint_states', timeout=20.0)
    probe.wait_for_subscribers('bend_velocity', timeout=20.0)
    commands.wait_for(timeout=20.0, what='the first rack_command')

    def bend_command(u, v):
        return BendVelocity(u_rate=list(u), v_rate=list(v), insertion_rate=0.0)

    def publish_bend(u, v):
        message = bend_command(u, v)
        message.header.stamp = now_stamp(probe)
        bend.publish(message)

    def hold():
        publish_bend([0.0, 0.0], [0.0, 0.0])
        probe.spin_for(0.05)
        return list(commands.wait_for(timeout=5.0).position)

    def check_limits():
        assert_within(commands.messages, TRAVEL, 'rack_command')
        for state in states.messages:
            for segment, limit in zip(state.commanded, BEND_LIMITS):
                assert segment.bend_angle <= limit + 1e-6, f'bend {segment.bend_angle} beyond {limit}'

    def obey_a_good_command():
        """A press (zeros until kinematics_node has one in force) and a stream of motion, as a
        teleop sends them, move the racks.

        One zero is not a press: motion published before kinematics_node's executor took
        it replaces it (catheter_common.arming). On a loaded machine sim_node's
        joint_states can also stop for longer than command_timeout; kinematics_node then
        holds and disarms, as it must, and says so, and the operator presses again (until
        the feedback is back). A silence without either fails.
        """
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            losses = kinematics.output().count(FEEDBACK_LOST)
            pressed_at = stamp_seconds(now_stamp(probe))

            def in_force():
                if zero_in_force(states.latest, pressed_at, COMMAND_TIMEOUT):
                    return True
                publish_bend([0.0, 0.0], [0.0, 0.0])
                probe.spin_for(0.05)
                return False
            probe.wait_until(in_force, 5.0, 'a zero in force in kinematics_node (catheter_state)')
            start = np.array(commands.wait_for(timeout=5.0).position)

            def moved():
                if commands.messages and np.max(np.abs(np.array(commands.messages[-1].position) - start)) > 1e-7:
                    return 'moved'
                if kinematics.output().count(FEEDBACK_LOST) > losses:
                    return 'feedback lost'
                if press_lost(states.latest, pressed_at, COMMAND_TIMEOUT):
                    return 'press lost'
                publish_bend([0.3, 0.0], [0.0, 0.2])
                probe.spin_for(0.02)
                return None

            if probe.wait_until(moved, 5.0, 'rack_command following a good bend_velocity') == 'moved':
                return
        pytest.fail('kinematics_node kept losing its joint_states or the press for 10 s')

    def check_case(topic, fields):
        _count(f'kinematics_node/{topic}')
        held = hold()
        name = f'kinematics_node: input {topic}'
        before = watch.refused(name)
        if topic == 'tip_velocity':
            frame, velocity, stamp = fields
            message = TwistStamped()
            message.header.stamp, message.header.frame_id = stamp_of(stamp), frame
            message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = velocity
            tip.publish(message)
            bad = fs.tip_refused(frame, velocity, 0.05)
        elif topic == 'bend_velocity':
            u, v, insertion, stamp = fields
            message = BendVelocity(u_rate=u, v_rate=v, insertion_rate=insertion)
            message.header.stamp = stamp_of(stamp)
            bend.publish(message)
            bad = fs.bend_refused(u, v, insertion, 2, 5.0, 0.05)
        else:
            names, positions, velocity, effort, stamp = fields
            message = joint_state(names, positions, velocity, effort, stamp_of(stamp))
            feedback.publish(message)
            bad = fs.joint_vector_refused(names, positions, fs.NAMES, ignore_unknown=True)
            if bad:
                # best effort, keep last 1, beside the sim's 50 Hz: a sample may be
                # overwritten before it is taken, as the contract allows; send it again
                def refused():
                    if watch.refused(name) > before:
                        return True
                    feedback.publish(message)
                    probe.spin_for(0.05)
                    return False
                probe.wait_until(refused, 5.0, f'{name} counting the bad joint_states')
        if bad:
            watch.wait_refused(name, before + 1)
            after = commands.wait_for(timeout=5.0).position
            assert np.allclose(after, held, atol=1e-12, rtol=0.0), f'{bad}: moved {held} -> {after}'
        else:
            probe.spin_for(0.1)
        check_limits()
        obey_a_good_command()
        check_limits()
        commands.clear()
        states.clear()

    examples = _examples(request, 12)

    @settings(max_examples=examples, **FUZZ_SETTINGS)
    @given(fields=fs.twist_fields())
    # regression: a negative stamp made rclpy's Time raise in the callback: the node died
    @example(fields=('catheter_base', (0.001, 0.0, 0.0), (-1, 0)))
    def tip_velocity(fields):
        check_case('tip_velocity', fields)

    @settings(max_examples=examples, **FUZZ_SETTINGS)
    @given(fields=fs.bend_fields())
    @example(fields=([0.1, 0.0], [0.0, 0.0], 0.0, (-2**31, 999_999_999)))
    def bend_velocity(fields):
        check_case('bend_velocity', fields)

    @settings(max_examples=examples, **FUZZ_SETTINGS)
    @given(fields=fs.joint_state_fields())
    def joint_states(fields):
        check_case('joint_states', fields)

    tip_velocity()
    bend_velocity()
    joint_states()


# --- driver_node and sim_node: rack_command -----------------------------------------------

def _fuzz_rack_command(probe, watch, node, request, travel, tolerance, ci_examples):
    commands = probe.publisher('rack_command', JointState)
    states = probe.collect('joint_states', JointState)
    probe.wait_for_subscribers('rack_command', timeout=20.0)
    states.wait_for(timeout=20.0, what=f'joint_states of {node}')
    name = f'{node}: input rack_command'
    rng = np.random.default_rng(1)

    def at(target, what):
        return states.wait_for(lambda m: np.all(np.abs(np.array(m.position[:4]) - target) < tolerance),
                               timeout=10.0, what=what)

    @settings(max_examples=_examples(request, ci_examples), **FUZZ_SETTINGS)
    @given(fields=fs.joint_state_fields())
    def run(fields):
        _count(f'{node}/rack_command')
        names, positions, velocity, effort, stamp = fields
        held = np.array(states.wait_for(timeout=5.0).position[:4])
        before = watch.refused(name)
        commands.publish(joint_state(names, positions, velocity, effort, stamp_of(stamp)))
        bad = fs.joint_vector_refused(names, positions, fs.NAMES)
        if bad:
            watch.wait_refused(name, before + 1)
            probe.spin_for(0.1)
            after = np.array(states.wait_for(timeout=5.0).position[:4])
            assert np.allclose(after, held, atol=tolerance), f'{bad}: moved {held} -> {after}'
        else:
            probe.spin_for(0.2)
        assert_within(states.messages, travel, 'joint_states')
        # the next good command is obeyed
        target = rng.uniform(-0.001, 0.001, 4)
        commands.publish(joint_state(fs.NAMES, target))
        at(target, 'the racks at a good command')
        states.clear()

    run()


def test_fuzz_sim_node_rack_command(graph, probe, request):
    graph.start('sim_node', params={'rate': 50.0, 'diagnostics_period': 0.1, 'max_speed': 0.05,
                                    'max_acceleration': 20.0})
    _fuzz_rack_command(probe, InputWatch(probe), 'sim_node', request, TRAVEL, 1e-6, 25)


def test_fuzz_driver_node_rack_command(graph, probe, request, tmp_path):
    link, control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
    graph.start('dxl_emulator', name='dxl_emulator',
                args=['--link', link, '--control', control], ready=(link, control))
    graph.start('driver_node', name='driver_node', params={
        'port': link, 'calibration_file': str(tmp_path / 'calibration.yaml'),
        'control_rate': 50.0, 'diagnostics_rate': 10.0, 'max_speed': 0.05,
        'max_goal_step': 0.002})
    watch = InputWatch(probe)
    probe.collect('joint_states', JointState).wait_for(timeout=30.0, what='joint_states')
    assert probe.call(Trigger, 'calibrate', timeout=15.0).success
    response = probe.call(SetBool, 'enable', SetBool.Request(data=True))
    assert response.success, response.message
    _fuzz_rack_command(probe, watch, 'driver_node', request, TRAVEL, 2e-5, 20)


# --- task_node: catheter_state ------------------------------------------------------------

def segment(fields):
    u, v, angle, plane, curvature, length = fields
    return SegmentState(u=u, v=v, bend_angle=angle, bend_plane=plane, curvature=curvature,
                        length=length)


def test_fuzz_task_node_catheter_state(graph, probe, request):
    from visualization_msgs.msg import MarkerArray

    from catheter_common.qos import STATE_QOS
    graph.start('task_node', params={'rate': 20.0, 'diagnostics_period': 0.1})
    watch = InputWatch(probe)
    states = probe.publisher('catheter_state', CatheterState, STATE_QOS)
    markers = probe.collect('visualization', MarkerArray)
    probe.wait_for_subscribers('catheter_state', timeout=20.0)
    name = 'task_node: input catheter_state'
    rng = np.random.default_rng(2)

    def good(u):
        message = CatheterState(mode='hold')
        message.header.stamp = now_stamp(probe)
        message.measured = [SegmentState(u=u, v=0.0), SegmentState(u=0.0, v=0.0)]
        message.commanded = message.measured
        return message

    states.publish(good(0.0))
    markers.wait_for(timeout=20.0, what='markers of the straight catheter')

    @settings(max_examples=_examples(request, 20), **FUZZ_SETTINGS)
    @given(fields=fs.catheter_state_fields())
    # regression: a huge finite bend overflowed the model (math domain error): the node died
    @example(fields=([(1e300, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0,) * 6], [], 0.0, 'hold', (0, 0)))
    @example(fields=([(0.0,) * 6], [], 0.0, 'hold', (0, 0)))   # no diagnostic before
    def run(fields):
        _count('task_node/catheter_state')
        measured, commanded, insertion, mode, stamp = fields
        message = CatheterState(mode=mode, insertion_measured=insertion)
        message.header.stamp = stamp_of(stamp)
        message.measured = [segment(f) for f in measured]
        message.commanded = [segment(f) for f in commanded]
        before = watch.refused(name)
        states.publish(message)
        waiting = mode == CatheterState.MODE_WAITING and not measured   # knows nothing yet: skipped
        bad = not waiting and (len(measured) != 2 or not fs.finite([x for f in measured for x in f[:2]])
                               or not math.isfinite(insertion)
                               or max(math.hypot(*f[:2]) for f in measured) > math.pi)
        if bad:
            watch.wait_refused(name, before + 1)
        probe.spin_for(0.1)
        for marker_array in markers.messages:
            for marker in marker_array.markers:
                for p in marker.points:
                    assert math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(p.z), \
                        f'a marker point is not finite after {fields}'
        # the next good state is shown
        u = float(rng.uniform(0.2, 0.5))
        states.publish(good(u))
        markers.wait_for(lambda m: any(mk.ns.startswith('backbone') and mk.points
                                       and abs(mk.points[-1].x) > 1e-4 for mk in m.markers),
                         timeout=5.0, what='markers of a bent catheter')
        states.publish(good(0.0))
        markers.wait_for(lambda m: any(mk.ns.startswith('backbone') and mk.points
                                       and abs(mk.points[-1].x) < 1e-9 for mk in m.markers),
                         timeout=5.0, what='markers of the straight catheter')
        markers.clear()

    run()


# --- joystick_node, input = joy -----------------------------------------------------------

def test_a_missing_estop_service_and_another_missing_service_in_one_tick_do_not_crash(ros_domain):
    """Regression (found by the Joy fuzzing): e-stop and home pressed together, without
    their services, made joystick_node exit: rclpy refuses a logging call site whose
    severity changes between calls (ERROR for estop, WARN for the others)."""
    from types import SimpleNamespace

    from catheter_harness.observer import PrivateNode
    from catheter_teleop.ros_io import CommandOutput
    from catheter_teleop.commands import ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME
    node = PrivateNode('regression_command_output', ros_domain)
    try:
        output = CommandOutput(node.node, SimpleNamespace(
            home_service='home', estop_service='estop', clear_fault_service='clear_fault'))
        for action in (ACTION_ESTOP, ACTION_HOME, ACTION_ESTOP, ACTION_CLEAR_FAULT):
            output.call(action)   # nothing offers them: logged, not raised
    finally:
        node.close()


def test_fuzz_joystick_node_joy(graph, probe, request):
    max_rate = SHARED_PARAMETERS['max_bend_rate'].default
    max_tip = SHARED_PARAMETERS['max_tip_speed'].default
    # joy_timeout: one Joy message, not a stream, starts each press, which moves a command timeout
    # and a catheter_state later: the pad must not count as lost before that on a loaded machine
    graph.start('joystick_node', params={'input': 'joy', 'rate': 50.0, 'diagnostics_period': 0.1,
                                         'initial_speed_step': 2, 'joy_timeout': 2.0})
    watch = InputWatch(probe)
    joy = probe.publisher('joy', Joy)
    bends = probe.collect('bend_velocity', BendVelocity)
    tips = probe.collect('tip_velocity', TwistStamped)   # a fuzzed mode button switches to tip mode
    KinematicsStandIn(probe, bends, tips)   # a press moves once catheter_state shows it taken
    probe.wait_for_subscribers('joy', timeout=20.0)
    name = 'joystick_node: input joy'
    deadman = 4

    def pad(buttons=(), axes=None):
        message = Joy(axes=list(axes if axes is not None else [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
                      buttons=[int(i in buttons) for i in range(11)])
        message.header.stamp = now_stamp(probe)
        joy.publish(message)
        probe.spin_for(0.04)

    def moving(message):
        if isinstance(message, BendVelocity):
            return any(message.u_rate) or any(message.v_rate)
        return message.twist.linear.x != 0.0 or message.twist.linear.y != 0.0

    def wait_moving(what):
        probe.wait_until(lambda: any(moving(m) for m in bends.messages + tips.messages), 5.0, what)

    def clear():
        bends.clear()
        tips.clear()

    def check_limits():
        for message in bends.messages:
            for u, v in zip(message.u_rate, message.v_rate):
                assert math.isfinite(u) and math.isfinite(v) and math.hypot(u, v) <= max_rate + 1e-9, \
                    f'bend_velocity beyond the limit: {list(message.u_rate)} {list(message.v_rate)}'
        for message in tips.messages:
            linear = message.twist.linear
            assert math.isfinite(linear.x) and math.isfinite(linear.y) and \
                math.hypot(linear.x, linear.y) <= max_tip + 1e-9 and linear.z == 0.0, \
                f'tip_velocity beyond the limit: {linear}'

    def connected():   # a Joy sent before the subscription matched is lost: repeat it
        pad()
        return any(s.name == 'joystick_node: pad' and s.message == 'pad connected'
                   for m in watch.diagnostics.messages for s in m.status)
    probe.wait_until(connected, 20.0, 'joystick_node has the pad')

    @settings(max_examples=_examples(request, 25), **FUZZ_SETTINGS)
    @given(fields=fs.joy_fields())
    # regression: e-stop and home pressed at once, without their services: the node died
    @example(fields=([0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 0], (0, 0)))
    def run(fields):
        _count('joystick_node/joy')
        axes, buttons, stamp = fields
        # engaged and moving: a bad Joy must stop it
        pad()
        pad()
        clear()
        pad(buttons=[deadman], axes=[1.0, 1.0, 1.0, 0.0, 0.0, 1.0])
        wait_moving('moving before the fuzzed Joy')
        before = watch.refused(name)
        message = Joy(axes=axes, buttons=buttons)
        message.header.stamp = stamp_of(stamp)
        joy.publish(message)
        bad = fs.joy_refused(axes, buttons)
        if bad:
            watch.wait_refused(name, before + 1)
            # the refusal comes on diagnostics; a motion command published just before the
            # bad Joy may still be on its way on bend_velocity: let it arrive, then watch
            probe.spin_for(0.1)
            clear()
            probe.spin_for(0.15)
            # stopped: no motion command until a fresh deadman press
            assert not any(moving(m) for m in bends.messages + tips.messages), \
                f'{bad}: still moving after a bad Joy'
        else:
            probe.spin_for(0.1)
        check_limits()
        # release, then the next good command is obeyed
        pad()
        pad()
        clear()
        pad(buttons=[deadman], axes=[0.0, 1.0, 1.0, 0.0, 1.0, 1.0])
        wait_moving('moving on a fresh deadman press')
        pad()
        check_limits()
        clear()

    run()
