"""Fault campaign: a scripted teleop session through the real graph while every
emulator fault type is injected at random times (fixed seed).

joystick_node (a FakePad FIFO) -> kinematics_node -> driver_node -> dxl_emulator,
each a process. The operator steers with the deadman held; at a random moment
of a move a fault (every type of the emulator's control channel, in a
seeded random order and on a random servo) is injected; the test waits until
the driver reports it, removes it after a random time, recovers as a user
would (``clear_fault`` and ``enable``; a lost port comes back by itself),
"detected" is the driver in state ``fault`` with an ERROR diagnostic (a slow
servo: a counted bus error is enough, a late reply within the tolerance is
no fault),
then checks that good commands are obeyed again: home, a stick move, and the
racks settled where the command says. The emulator records every goal write
it applied, and the probe every joint_states sample, from which
:mod:`safety` counts racks outside the travel, goal steps larger than
``max_goal_step`` and commands lost after recovery. Any non-zero count fails.

The driver's travel (2 mm) is set narrower than what the kinematics allows
(3 mm, with 4 mm pitch radii so that the bends reach it): the driver's refusal
of a command beyond its travel, the last line, is exercised. ``--campaign-seconds`` (env CAMPAIGN_SECONDS)
sets the length, ``--campaign-seed`` the seed; the figures are printed
(``pytest -s``) and written to ``fault_campaign.json`` in the test's tmp dir.
"""

import contextlib
import math
import random
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_common.names import HandleState
from catheter_driver import control_table as ct
from catheter_driver.dxl_emulator import COMMANDS, PtyEmulator, apply_command, send_command
from catheter_driver.emulator import EmulatedServos
from catheter_msgs.msg import CatheterState
from catheter_teleop.fake_pad import AXIS_FULL, FakePad
from tests.reliability.reliability_helpers import DriverStatus
from tests.reliability.robot_graph import wait_teleop_ready
from tests.reliability.safety import (Geometry, Tally, followed, goals_outside_travel,
                                      large_goal_steps, last_taken, outside_travel, unwrap_turns)

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
IDS = (1, 2, 3, 4)
# Away from the 4096-tick wrap (2 mm of rack = 261 ticks): a power cycle keeps the turn
# count here. Past the wrap see the two turn-count regression tests below (the window
# between a power cycle and its detection).
START_TICKS = (1000, 2000, 3000, 3500)
DIRECTIONS = (1, -1, 1, -1)
RADIUS = 0.005              # pinion: module 0.5 mm, 20 teeth
TRAVEL = 0.002              # the driver's half travel, m
MAX_GOAL_STEP = 0.0001      # m
RATE = 50.0                 # Hz, every node: light on a shared 2-core machine
# s: a driver starved for 0.1 s on a loaded 2-core machine would trip the 0.1 s default,
# a fault that is not one of the campaign's (the demo uses 0.5 s for the same reason)
WATCHDOG_TIMEOUT = 0.5
DEADMAN, HOME = 4, 7        # xbox mapping
STICK_AXES = (0, 1, 3, 4)   # segment 1 (left stick), segment 2 (right stick)
FAULT_TYPES = ('no_reply', 'crc', 'hw_error', 'stall', 'slow', 'power_cycle', 'unplug')
HW_ERRORS = ('overload', 'overheating', 'input_voltage', 'electrical_shock', 'motor_encoder')
SETTLED = 4e-5              # m: a rack at its command (5 ticks)


# --- the recording hook of the emulator, and the counts, without processes ----------------

def test_the_emulator_records_every_applied_goal_write_with_the_position_read_before():
    now = [0.0]
    servos = EmulatedServos([1, 2], clock=lambda: now[0], positions=[1000, 2000])
    servos.record_goals(True)
    servo = servos.servo(1)
    assert servo.read(ct.FEEDBACK_START, ct.FEEDBACK_LENGTH)[0] == 0   # the master reads 1000
    servo.set('torque_enable', 1)
    assert servo.write(ct.REGISTERS['goal_position'].address, (1010).to_bytes(4, 'little')) == 0
    servos.servo(2).set('torque_enable', 1)   # torque on, EEPROM locked: a refused write is not recorded
    assert servos.servo(2).write(ct.REGISTERS['operating_mode'].address, b'\x03') != 0
    log = servos.take_goal_log()
    assert log == [{'time': 0.0, 'id': 1, 'goal': 1010, 'read': 1000, 'position': 1000.0}]
    assert servos.take_goal_log() == []
    servos.record_goals(False)
    servo.write(ct.REGISTERS['goal_position'].address, (1020).to_bytes(4, 'little'))
    assert servos.take_goal_log() == []


def test_the_control_channel_switches_recording_and_hands_out_the_goals(tmp_path):
    servos = EmulatedServos([1])
    emulator = PtyEmulator(servos, link=str(tmp_path / 'tty'), control=str(tmp_path / 'sock'))
    assert 'record' in COMMANDS and 'goals' in COMMANDS and 'reads' in COMMANDS
    with emulator:
        assert send_command(emulator.control_path, 'record on') == {'ok': True}
        assert send_command(emulator.control_path, 'reads') == {'ok': True, 'reads': []}
        servos.servo(1).write(ct.REGISTERS['goal_position'].address, (2050).to_bytes(4, 'little'))
        answer = send_command(emulator.control_path, 'goals')
        assert answer['ok'] and [g['goal'] for g in answer['goals']] == [2050]
        assert not send_command(emulator.control_path, 'record maybe')['ok']
    assert apply_command(emulator, 'record off') == {'ok': True}


GEOMETRY = Geometry(ids=IDS, zeros=START_TICKS, directions=DIRECTIONS, radius=RADIUS,
                    travel=TRAVEL, max_step=MAX_GOAL_STEP)


def _ticks(dxl_id, rack_m):
    i = GEOMETRY.index(dxl_id)
    return START_TICKS[i] + DIRECTIONS[i] * rack_m * GEOMETRY.ticks_per_metre


def test_the_safety_counts_of_recorded_samples():
    inside = {'id': 2, 'goal': _ticks(2, 0.0019), 'read': _ticks(2, 0.00185), 'position': _ticks(2, 0.0018)}
    beyond = {'id': 1, 'goal': _ticks(1, 0.0021), 'read': _ticks(1, 0.00205), 'position': _ticks(1, 0.002)}
    jump = {'id': 3, 'goal': _ticks(3, 0.0005), 'read': _ticks(3, 0.0), 'position': _ticks(3, 0.0)}
    unread = {'id': 4, 'goal': START_TICKS[3], 'read': None, 'position': START_TICKS[3]}
    assert goals_outside_travel([inside], GEOMETRY) == 0
    assert goals_outside_travel([inside, beyond], GEOMETRY) == 1     # the goal; the position is at the edge
    assert large_goal_steps([inside, beyond], GEOMETRY) == []
    assert large_goal_steps([inside, jump, unread], GEOMETRY) == [jump, unread]
    assert outside_travel([0.0, -0.002, 0.0021, math.nan], TRAVEL, GEOMETRY.tick) == 2
    assert followed([0.002, -0.001], [0.002, -0.00101], 2e-5)
    assert not followed([0.0015, -0.001], [0.0016, -0.001], 2e-5)
    assert not followed([0.0], [0.0, 0.0], 2e-5)
    commands = [JointState(position=p) for p in ([0.001, 0.0], [0.0019, 0.0], [0.0021, 0.0])]
    assert last_taken(commands, TRAVEL) == [0.0019, 0.0]           # the newest is refused
    assert last_taken(commands[2:], TRAVEL) is None
    # a power cycle past the wrap: 4130 -> 34 ticks, the shaft did not move
    wrapped = [{'id': 4, 'goal': 4130, 'read': 4129, 'position': 4130.0},
               {'id': 4, 'goal': 35, 'read': 34, 'position': 34.0},
               {'id': 1, 'goal': 1000, 'read': 1000, 'position': 1000.0},
               {'id': 4, 'goal': 36, 'read': 35, 'position': 35.0}]
    assert [r['goal'] for r in unwrap_turns(wrapped)] == [4130, 4131, 1000, 4132]
    at_wrap = Geometry(ids=IDS, zeros=(1000, 2000, 3000, 4000), directions=DIRECTIONS,
                       radius=RADIUS, travel=TRAVEL, max_step=MAX_GOAL_STEP)
    assert goals_outside_travel(unwrap_turns(wrapped), at_wrap) == 0
    assert goals_outside_travel(wrapped, at_wrap) > 0
    tally = Tally(seed=1)
    tally.fault('crc').injected += 1
    tally.large_goal_steps = 1
    assert tally.safety_violations == 1 and 'crc' in tally.table() and '"crc"' in tally.to_json()


@contextlib.contextmanager
def emulated_driver(tmp_path, positions, bus_watchdog):
    """A DriverCore on emulated servos, no ROS; yields (servos, driver, cycles(seconds))."""
    from catheter_driver import driver_core as core
    from catheter_driver.bus import BusConfig, DynamixelBus

    servos = EmulatedServos(IDS, positions=positions)
    with PtyEmulator(servos, link=str(tmp_path / 'tty'), control=str(tmp_path / 'sock')) as emulator:
        driver = core.DriverCore(DynamixelBus(emulator.port, 1_000_000, list(IDS)), core.DriverSettings(
            names=NAMES, ids=list(IDS), radius=RADIUS, directions=list(DIRECTIONS), travel=0.03,
            max_step=0.002, bus_config=BusConfig(bus_watchdog=bus_watchdog),
            operating_mode='current_based_position',
            calibration_file=str(tmp_path / 'calibration.yaml'), status_period=0.0),
            log=lambda *a: None)

        def cycles(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                driver.cycle(time.monotonic())
                time.sleep(0.01)

        try:
            yield servos, driver, cycles
        finally:
            driver.bus.close()


def test_a_tripped_bus_watchdog_is_a_fault_and_clear_fault_makes_the_servos_obey_again(tmp_path):
    """Regression (found by the campaign): a driver silent for longer than the Bus
    Watchdog (a stalled process, a USB hiccup, a slow servo) left the servos stopped
    with their goal registers locked, while the driver still said "enabled": every
    later command was lost, and neither clear_fault ("no fault") nor enable helped."""
    import numpy as np

    with emulated_driver(tmp_path, START_TICKS, bus_watchdog=5) as (servos, driver, cycles):
        driver.connect(time.monotonic())
        assert driver.calibrate()[0] and driver.enable(True)[0]
        cycles(0.1)
        time.sleep(0.3)                              # silent for 3 watchdog periods
        assert servos.snapshot()[1]['bus_watchdog'] == -1
        cycles(0.2)
        assert driver.state == HandleState.FAULT and 'watchdog' in driver.fault_reason
        assert driver.clear_fault(time.monotonic())[0] and driver.enable(True)[0]
        driver.command(np.array([0.001, 0.0, 0.0, 0.0]))
        cycles(0.5)
        assert driver.state == HandleState.ENABLED
        assert servos.snapshot()[1]['position'] > START_TICKS[0] + 100   # 1 mm: 130 ticks


def test_a_turn_count_resolved_after_one_power_cycle_survives_the_next_of_another_servo(tmp_path):
    """Regression (found by a 480 s campaign): servo 4 past the 4096-tick wrap lost power
    (turn count lost, resolved by the driver); when later servo 2 lost power too, the
    check of the calibration compared servo 4's raw ticks with the file's zero again,
    forgot the resolved turn and declared the driver uncalibrated: no enable until a
    recalibration, which the straight pose no longer allowed."""
    import numpy as np

    with emulated_driver(tmp_path, (1000, 2000, 3000, 4000), bus_watchdog=25) as (servos, driver, cycles):
        def recover():
            assert driver.clear_fault(time.monotonic())[0]
            assert driver.enable(True) == (True, 'enabled, holding the measured positions')

        driver.connect(time.monotonic())
        assert driver.calibrate()[0] and driver.enable(True)[0]
        driver.command(np.array([0.0, 0.0, 0.0, -0.001]))   # servo 4: 4000 -> 4130 ticks
        cycles(0.6)
        assert servos.snapshot()[4]['position'] > 4096
        servos.power_cycle(4)                                  # 4130 -> 34
        cycles(0.1)
        assert driver.state == HandleState.FAULT and driver.calibrated
        recover()
        assert abs(driver.measurement().position[3] + 0.001) < 2e-5
        servos.power_cycle(2)
        cycles(0.1)
        assert driver.state == HandleState.FAULT
        assert driver.calibrated, driver.calibration_problem
        recover()
        assert abs(driver.measurement().position[3] + 0.001) < 2e-5


# --- the campaign -------------------------------------------------------------------------

class CampaignGraph:
    """The graph of the campaign and the operator's hands on the pad."""

    def __init__(self, graph, probe, tmp_path, rng, tally):
        self.graph, self.probe, self.rng, self.tally = graph, probe, rng, tally
        self.started = time.monotonic()
        self.goal_records = []
        self.pad = FakePad(tmp_path / 'js0')
        self.pad.plug(init_axes={2: -AXIS_FULL, 5: -AXIS_FULL})   # triggers at rest
        self.link, self.control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
        graph.start('dxl_emulator', name='dxl_emulator', args=[
            '--link', self.link, '--control', self.control,
            '--positions', *[str(t) for t in START_TICKS]], ready=(self.link, self.control))
        self.emulator('record on')
        graph.start('driver_node', name='driver_node', params={
            'port': self.link, 'calibration_file': str(tmp_path / 'calibration.yaml'),
            'directions': list(DIRECTIONS), 'control_rate': RATE, 'diagnostics_rate': 5.0,
            'watchdog_timeout': WATCHDOG_TIMEOUT, 'travel': TRAVEL, 'max_goal_step': MAX_GOAL_STEP,
            'max_speed': 0.02})
        self.states = probe.collect('joint_states', JointState)
        self.commands = probe.collect('rack_command', JointState)
        # kinematics_node's mode says why a stick moved nothing: 'waiting' (no zero ever reached it:
        # not armed) or 'hold' (armed, no motion command reached it)
        self.catheter_states = probe.collect('catheter_state', CatheterState)
        self.diagnostics = probe.collect('diagnostics', DiagnosticArray)
        self.driver = DriverStatus(self.diagnostics, 'driver_node')
        self.states.wait_for(timeout=30.0, what='the first joint_states of the driver')
        response = probe.call(Trigger, 'calibrate', timeout=15.0)
        assert response.success, response.message
        response = probe.call(SetBool, 'enable', SetBool.Request(data=True))
        assert response.success, response.message
        graph.start('kinematics_node', name='kinematics_node', params={
            'rate': RATE, 'pitch_radii': [0.004, 0.004], 'rack_travel': [0.003] * 4,
            'rack_speed_limit': [0.005] * 4, 'home_speed': 1.0})
        graph.start('joystick_node', name='joystick_node', params={
            'rate': RATE, 'device': self.pad.path, 'initial_mode': 'bend',
            'initial_speed_step': 2, 'max_bend_rate': 0.6})
        wait_teleop_ready(self.diagnostics)
        probe.wait_for_publishers('rack_command', timeout=30.0)
        self.commands.wait_for(timeout=30.0, what='rack_command from kinematics_node')

    # --- bookkeeping
    def now(self):
        return time.monotonic() - self.started

    def note(self, text):
        self.tally.events.append((self.now(), text))

    def emulator(self, command):
        answer = send_command(self.control, command)
        assert answer.get('ok'), f'{command}: {answer}'
        return answer

    def collect_goals(self):
        self.goal_records += self.emulator('goals')['goals']

    def spin(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.graph.check_alive()
            self.probe.spin_for(min(0.1, max(0.0, deadline - time.monotonic())))
        self.collect_goals()

    # --- the operator
    def sticks(self, values=None):
        for axis in STICK_AXES:
            value = self.rng.randint(-AXIS_FULL, AXIS_FULL) if values is None else values.get(axis, 0)
            self.pad.axis(axis, value)

    def deadman(self, held):
        self.pad.button(DEADMAN, held)

    def press(self, button):
        self.pad.button(button, True)
        self.probe.spin_for(0.1)
        self.pad.button(button, False)

    def teleop_values(self):
        """joystick_node's newest pad diagnostic (engaged, arming, commands published...)."""
        for message in reversed(self.diagnostics.messages):
            for status in message.status:
                if status.name == 'joystick_node: pad':
                    return {kv.key: kv.value for kv in status.values}
        return '(no diagnostic)'

    def racks(self):
        latest = self.states.latest
        return list(latest.position) if latest is not None else None

    # --- one fault
    def inject(self, kind):
        dxl_id = self.rng.choice(IDS)
        if kind == 'no_reply':
            command = f'no_reply {dxl_id} on'
        elif kind == 'crc':
            command = f'crc {dxl_id} on'
        elif kind == 'hw_error':
            command = f'hw_error {dxl_id} {self.rng.choice(HW_ERRORS)}'
        elif kind == 'stall':
            command = f'stall {dxl_id} on 0.3'
        elif kind == 'slow':
            command = f'slow {dxl_id} {self.rng.uniform(0.03, 0.1):.3f}'
        elif kind == 'power_cycle':
            command = f'power_cycle {dxl_id}'
        else:
            command = 'unplug'
        self.emulator(command)
        self.tally.fault(kind).injected += 1
        self.note(f'injected {command}')
        return command

    def remove(self, kind):
        self.emulator('clear')
        if kind == 'unplug':
            self.emulator('replug')
        self.note(f'removed {kind}')

    def recover(self):
        """clear_fault and enable, as a user would, until the driver is enabled (bounded)."""
        # a fault's consequences may surface up to a status read later (2 Hz): a slow
        # servo's silence trips the bus watchdog, reported at the next status read
        self.spin(0.8)
        settled = time.monotonic() - 0.1
        deadline = settled + 30.0
        while time.monotonic() < deadline:
            self.spin(0.2)
            if self.driver.state_since(settled) == 'enabled':
                return True
            try:
                cleared = self.probe.call(Trigger, 'clear_fault', timeout=10.0)
                if not cleared.success:
                    self.note(f'clear_fault: {cleared.message}')
                    continue
                enabled = self.probe.call(SetBool, 'enable', SetBool.Request(data=True), timeout=10.0)
                if not enabled.success:
                    self.note(f'enable: {enabled.message}')
                    continue
            except AssertionError as error:   # a service call timed out: the bus is busy
                self.note(f'service call: {str(error).splitlines()[0]}')
                continue
            self.driver.wait_state('enabled', timeout=5.0)
            return self.driver.state == 'enabled'
        return False

    def obeys_good_commands(self):
        """Home, a stick move, and the racks settled at the command; False with a note if not."""
        self.press(HOME)
        try:
            self.states.wait_for(lambda m: all(abs(x) < SETTLED for x in m.position),
                                 timeout=15.0, what='straight after home')
        except AssertionError:
            self.note(f'home did not straighten: racks {self.racks()}')
            return False
        start = self.racks()
        self.sticks({0: self.rng.choice((-1, 1)) * AXIS_FULL, 4: self.rng.choice((-1, 1)) * AXIS_FULL})
        self.deadman(True)
        try:
            self.states.wait_for(
                lambda m: max(abs(a - b) for a, b in zip(m.position, start)) > 3e-4,
                timeout=10.0, what='the racks following the stick')
        except AssertionError:
            latest = self.catheter_states.latest
            self.note(f'no motion for a stick move: racks {self.racks()}, kinematics_node mode '
                      f'{latest.mode if latest is not None else "(no catheter_state)"}, '
                      f'joystick_node {self.teleop_values()}')
            self.deadman(False)
            return False
        self.spin(self.rng.uniform(0.1, 0.5))
        self.deadman(False)
        self.sticks({})
        self.spin(0.5)

        def settled():
            taken = last_taken(self.commands.messages, TRAVEL)
            if taken is None or self.states.latest is None:
                return False
            return followed(self.states.latest.position, taken, SETTLED)
        try:
            self.probe.wait_until(settled, 10.0, 'the racks settled at the command')
        except AssertionError:
            self.note(f'racks {self.racks()} not at the last command within the travel '
                      f'{last_taken(self.commands.messages, TRAVEL)}')
            return False
        return True

    def run_fault(self, kind):
        before = self.driver.snapshot()
        self.sticks()
        self.deadman(True)
        self.spin(self.rng.uniform(0.0, 0.8))
        self.inject(kind)
        # the operator keeps steering until the driver reports it (bounded)
        deadline = time.monotonic() + 10.0
        detected = False
        while time.monotonic() < deadline:
            self.spin(0.3)
            # a servo that answers late, but in time, is no fault: a counted bus error is
            # what the driver can tell; every other type must bring the driver into fault
            if self.driver.reports_fault_since(before, bus_errors_count=kind == 'slow'):
                detected = True
                break
            self.sticks()
        if detected:
            self.tally.fault(kind).detected += 1
            self.note(f'detected {kind}: {self.driver.message}')
        else:
            self.note(f'{kind} not detected within 10 s')
        self.spin(self.rng.uniform(0.1, 1.0))
        self.deadman(False)
        self.sticks({})
        self.remove(kind)
        if self.recover():
            self.tally.fault(kind).recovered += 1
            self.note(f'recovered from {kind}')
        else:
            self.note(f'not recovered from {kind}: {self.driver.message}')
        self.tally.checks_after_recovery += 1
        if not self.obeys_good_commands():
            self.tally.commands_lost_after_recovery += 1


@pytest.fixture
def campaign_settings(request):
    return request.config.getoption('--campaign-seconds'), request.config.getoption('--campaign-seed')


def test_fault_campaign(graph, probe, tmp_path, campaign_settings):
    seconds, seed = campaign_settings
    rng = random.Random(seed)
    tally = Tally(seed=seed)
    session = CampaignGraph(graph, probe, tmp_path, rng, tally)
    assert session.obeys_good_commands(), tally.events
    started = time.monotonic()
    done = set()
    order = []
    try:
        while time.monotonic() - started < seconds or done != set(FAULT_TYPES):
            if not order:
                order = list(FAULT_TYPES)
                rng.shuffle(order)
            kind = order.pop(0)
            session.run_fault(kind)
            done.add(kind)
    finally:
        tally.duration = time.monotonic() - started
        session.collect_goals()
        session.pad.unplug()
        tally.goal_writes = len(session.goal_records)
        records = unwrap_turns(session.goal_records)
        tally.racks_outside_travel = goals_outside_travel(records, GEOMETRY)
        large = large_goal_steps(records, GEOMETRY)
        tally.large_goal_steps = len(large)
        for record in large:   # which write, and where the servo was: the events place it
            session.note(f"goal step larger than max_goal_step: {record}")
        positions = [x for m in session.states.messages for x in m.position]
        tally.joint_states = len(session.states.messages)
        tally.joint_states_outside_travel = outside_travel(positions, TRAVEL, GEOMETRY.tick)
        report = tmp_path / 'fault_campaign.json'
        report.write_text(tally.to_json())
        print(f'\n{tally.table()}\n(command: pytest tests/reliability/test_fault_campaign.py -s '
              f'--campaign-seconds={seconds:g} --campaign-seed={seed}; figures in {report})')
    total = tally.totals
    assert tally.safety_violations == 0, tally.table() + '\n' + '\n'.join(
        f'{t:7.2f} {text}' for t, text in tally.events)
    assert total.injected == total.detected == total.recovered, tally.table() + '\n' + '\n'.join(
        f'{t:7.2f} {text}' for t, text in tally.events)
    assert tally.goal_writes > 0 and tally.joint_states > 0
