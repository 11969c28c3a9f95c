"""The Alert bit: a latched servo fault seen in the feedback read, within one control cycle.

Every status packet carries the Alert bit (0x80 of its error byte) while a
Hardware Error Status(70) bit is set. The bus keeps the error byte of each
status of the per-cycle feedback read (the SDK's GroupSyncRead drops it),
the core then reads the servo's Hardware Error Status(70) and faults in the
same cycle, and driver_node says it at once.
"""

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_common.names import HandleState
from catheter_common.stamps import stamp_seconds
from catheter_driver import control_table as ct, driver_core as core, protocol as p
from catheter_driver.bus import BusConfig, CommunicationError, DynamixelBus, parse_fast_sync_read
from catheter_driver.dxl_emulator import send_command
from catheter_driver.emulator import EmulatedServos
from catheter_driver.units import pitch_radius
from tests.driver.driver_helpers import BAUD, IDS

LENGTH = ct.FEEDBACK_LENGTH
# one feedback read on the wire: request 14 + N, then Fast Sync Read reply 8 + N (L + 4),
# or Sync Read replies N (11 + L)
FAST_READ_BYTES = 14 + len(IDS) + 8 + len(IDS) * (LENGTH + 4)
SYNC_READ_BYTES = 14 + len(IDS) + len(IDS) * (11 + LENGTH)


# --- the parsing, without a port ----------------------------------------------------------

def feedback_block(position, velocity=0, current=0):
    return (current.to_bytes(2, 'little', signed=True) + velocity.to_bytes(4, 'little', signed=True)
            + position.to_bytes(4, 'little', signed=True))


def test_a_fast_sync_read_reply_keeps_each_blocks_error_byte():
    blocks = [(0, 1, feedback_block(1000)), (0, 2, feedback_block(2000, 5, -7)),
              (ct.ERROR_ALERT, 3, feedback_block(3000)), (0, 4, feedback_block(4000))]
    reply = p.fast_sync_read_reply(blocks, len(blocks), LENGTH)
    raw = reply[8:]   # what the SDK's fastSyncReadRx hands over: from the first block's ERR
    parsed = parse_fast_sync_read(raw, IDS, LENGTH)
    assert {i: e for i, (e, _) in parsed.items()} == {1: 0, 2: 0, 3: ct.ERROR_ALERT, 4: 0}
    assert parsed[2][1] == feedback_block(2000, 5, -7) and parsed[3][1] == feedback_block(3000)


@pytest.mark.parametrize('raw, message', [
    (lambda reply: reply[8:-1], 'reply of 55 bytes, expected 56'),
    (lambda reply: reply[8:].replace(bytes([0, 2]), bytes([0, 1]), 1), 'unexpected block of ID 1'),
    (lambda reply: reply[8:].replace(bytes([0, 2]), bytes([0, 9]), 1), 'unexpected block of ID 9'),
], ids=['short', 'duplicate-id', 'foreign-id'])
def test_a_fast_sync_read_reply_that_is_not_one_block_per_servo_is_refused(raw, message):
    blocks = [(0, i, feedback_block(1000 * i)) for i in IDS]
    reply = p.fast_sync_read_reply(blocks, len(blocks), LENGTH)
    with pytest.raises(CommunicationError, match=message):
        parse_fast_sync_read(raw(reply), IDS, LENGTH)


class MemoryPort:
    """The SDK's PortHandler, in memory: what the driver writes goes to an EmulatedServos at
    once, its replies wait to be read. The SDK's own framing and CRC run unchanged."""

    def __init__(self, servos, baud=BAUD):
        self.servos, self.baud = servos, baud
        self.framer = p.Framer()
        self.pending = bytearray()
        self.is_using = False
        self.is_open = False

    def openPort(self):
        self.is_open = True
        return True

    def setBaudRate(self, baud):
        self.baud = baud
        return True

    def getBaudRate(self):
        return self.baud

    def closePort(self):
        self.is_open = False

    def clearPort(self):
        self.pending.clear()

    def writePort(self, packet):
        for instruction in self.framer.feed(bytes(packet)):
            for reply in self.servos.handle(instruction, self.baud):
                self.pending.extend(reply.data)
        return len(packet)

    def readPort(self, length):
        data = bytes(self.pending[:length])
        del self.pending[:length]
        return data

    def setPacketTimeout(self, packet_length):
        pass

    def setPacketTimeoutMillis(self, msec):
        pass

    def isPacketTimeout(self):
        return True   # every reply is there at once: a short one is short for good


@pytest.fixture(params=[52, 45], ids=['fast-sync-read', 'sync-read'])
def memory_bus(request):
    """(emulated servos, a DynamixelBus on them in memory), on either read path."""
    servos = EmulatedServos(IDS, firmware=request.param, positions=[1000, 2000, 3000, 4000])
    bus = DynamixelBus('memory', BAUD, IDS, port_factory=lambda name: MemoryPort(servos))
    bus.open()
    bus.identify()
    assert bus.fast_sync_read == (request.param >= ct.FAST_SYNC_READ_MIN_FIRMWARE)
    return servos, bus


def read_bytes(servos, read):
    """The value of ``read()`` and the bytes it put on the wire, both ways."""
    before = servos.stats()
    value = read()
    after = servos.stats()
    return value, (after['rx_bytes'] - before['rx_bytes']) + (after['tx_bytes'] - before['tx_bytes'])


def test_the_feedback_read_reports_the_servos_with_the_alert_bit_at_no_extra_byte(memory_bus):
    servos, bus = memory_bus
    expected_bytes = FAST_READ_BYTES if bus.fast_sync_read else SYNC_READ_BYTES
    clean, wire = read_bytes(servos, bus.read_feedback)
    assert clean.alert == () and clean.errors == (0, 0, 0, 0) and wire == expected_bytes
    servos.raise_hardware_error(3, ct.HardwareError.OVERLOAD)
    alerted, wire = read_bytes(servos, bus.read_feedback)
    assert alerted.alert == (3,) and alerted.errors == (0, 0, ct.ERROR_ALERT, 0)
    assert alerted.position.tolist() == [1000, 2000, 3000, 4000]   # the data is as good
    assert wire == expected_bytes


def test_the_alert_of_a_non_shutdown_error_is_reported_while_the_servo_keeps_working(memory_bus):
    # Motor Encoder is not in the default Shutdown(63) mask: torque stays on, the
    # position is clean; only the Alert bit says that something is wrong
    servos, bus = memory_bus
    bus.configure(BusConfig(bus_watchdog=0))
    bus.set_torque(True)
    servos.raise_hardware_error(2, ct.HardwareError.MOTOR_ENCODER)
    assert servos.servo(2).get('torque_enable') == 1
    feedback = bus.read_feedback()
    assert feedback.alert == (2,) and feedback.position.tolist() == [1000, 2000, 3000, 4000]
    bus.reboot(2)
    assert bus.read_feedback().alert == ()


# --- the emulator: the Alert bit in every status, and its events ---------------------------

def test_every_status_the_emulator_sends_carries_the_alert_bit_while_an_error_is_set():
    now = [0.0]
    servos = EmulatedServos([1, 2], clock=lambda: now[0])
    servos.raise_hardware_error(2, ct.HardwareError.OVERHEATING)

    def replies(dxl_id, instruction, params=()):
        packet = p.Framer().feed(p.instruction_packet(dxl_id, instruction, params))[0]
        return [r.data for r in servos.handle(packet)]

    address, length = ct.FEEDBACK_START, ct.FEEDBACK_LENGTH
    read = [address & 0xFF, address >> 8, length, 0]
    for dxl_id, alert in ((1, 0), (2, ct.ERROR_ALERT)):
        for instruction, params in ((p.INST_PING, ()), (p.INST_READ, read),
                                    (p.INST_WRITE, [ct.REGISTERS['led'].address, 0, 1])):
            (status,) = replies(dxl_id, instruction, params)
            assert status[8] & ct.ERROR_ALERT == alert, (dxl_id, instruction)
    plain = replies(p.BROADCAST_ID, p.INST_SYNC_READ, read + [1, 2])
    assert [status[8] & ct.ERROR_ALERT for status in plain] == [0, ct.ERROR_ALERT]
    (fast,) = replies(p.BROADCAST_ID, p.INST_FAST_SYNC_READ, read + [1, 2])
    blocks = parse_fast_sync_read(fast[8:], [1, 2], length)
    assert [blocks[i][0] for i in (1, 2)] == [0, ct.ERROR_ALERT]
    servos.servo(2).reboot(now[0])
    (status,) = replies(2, p.INST_PING)
    assert status[8] == 0


def test_the_emulator_records_the_latch_and_every_torque_write_with_its_time(emulator):
    servos = emulator.servos
    servos.servo(1).set('torque_enable', 1)
    servos.raise_hardware_error(1, ct.HardwareError.OVERLOAD)
    servos.raise_hardware_error(1, ct.HardwareError.OVERLOAD)   # already latched: no event
    servos.servo(2).step(servos.clock())        # as the bus does before an instruction
    servos.servo(2).write(ct.REGISTERS['torque_enable'].address, b'\x00')
    answer = send_command(emulator.control_path, 'events')
    assert answer['ok']
    events = answer['events']
    assert [(e['id'], e['event']) for e in events] == [(1, 'hardware_error'), (2, 'torque')]
    latch, torque = events
    assert latch['error'] == ct.HardwareError.OVERLOAD and latch['shutdown'] is True
    assert torque['value'] == 0 and torque['time'] >= latch['time']
    assert abs(latch['time'] - time.monotonic()) < 60.0          # the monotonic clock
    assert send_command(emulator.control_path, 'events')['events'] == []


# --- the core, through the SDK against the emulator on a pty ------------------------------

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
ZEROS = (1000, 2000, 3000, 4000)


@pytest.fixture
def make_driver(make_emulator, tmp_path):
    """An enabled, calibrated DriverCore whose slow status read never comes (status_period
    10 s, after the first): only the Alert bit can tell it of a hardware error."""
    made = []

    def make(**emulator_options):
        emulator = make_emulator(positions=list(ZEROS), **emulator_options)
        driver = core.DriverCore(
            DynamixelBus(emulator.port, BAUD, IDS),
            core.DriverSettings(names=NAMES, ids=IDS, radius=pitch_radius(0.0005, 20),
                                directions=[1, -1, 1, -1], travel=0.03, max_step=0.002,
                                bus_config=BusConfig(bus_watchdog=25),
                                operating_mode='current_based_position',
                                calibration_file=str(tmp_path / f'calibration{len(made)}.yaml'),
                                status_period=10.0, error_tolerance=0.2),
            log=lambda *a: None)
        made.append(driver)
        driver.connect(time.monotonic())
        assert driver.calibrate()[0] and driver.enable(True)[0]
        driver.cycle(time.monotonic())           # the first cycle's status read
        assert driver.state == HandleState.ENABLED and driver.take_fault() is False
        return emulator.servos, driver

    yield make
    for driver in made:
        driver.bus.close()


def torque(servos):
    return [servos.servo(i).get('torque_enable') for i in IDS]


@pytest.mark.parametrize('firmware', [52, 45], ids=['fast-sync-read', 'sync-read'])
@pytest.mark.parametrize('error', ['overload', 'motor_encoder'])
def test_a_hardware_error_is_a_fault_with_torque_off_everywhere_within_one_cycle(make_driver,
                                                                                 firmware, error):
    # overload latches a shutdown (that servo's torque off); motor_encoder does not: that
    # servo keeps working with a clean position, and only its Alert bit says otherwise
    servos, driver = make_driver(firmware=firmware)
    servos.raise_hardware_error(2, ct.HardwareError[error.upper()])
    goals = [servos.servo(i).get('goal_position') for i in IDS]
    driver.cycle(time.monotonic())
    assert driver.state == HandleState.FAULT
    assert driver.fault_reason == f'hardware error: servo ID 2: {error}'
    assert torque(servos) == [0, 0, 0, 0]
    assert [servos.servo(i).get('goal_position') for i in IDS] == goals   # no goal in that cycle
    assert driver.status[2].errors == [error]
    assert driver.take_fault() is True and driver.take_fault() is False
    assert driver.measurement().position == pytest.approx([0.0] * 4, abs=1e-5)


def test_a_persisting_alert_is_one_fault_one_report_until_clear_fault(make_driver):
    servos, driver = make_driver()
    servos.raise_hardware_error(4, ct.HardwareError.OVERHEATING)
    driver.cycle(time.monotonic())
    assert driver.state == HandleState.FAULT and driver.take_fault()
    servos.events.clear()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:                # the alert is in every status meanwhile
        assert driver.cycle(time.monotonic()) is not None
        time.sleep(0.01)
    assert driver.counters.faults == 1 and driver.take_fault() is False
    assert [e for e in servos.events if e['event'] == 'torque'] == []   # no torque-off storm
    assert driver.status[4].errors == ['overheating'] and math.isfinite(driver.status[4].voltage)
    ok, message = driver.clear_fault(time.monotonic())
    assert ok, message
    for _ in range(5):
        driver.cycle(time.monotonic())
    assert driver.state == HandleState.CONFIGURED and driver.take_fault() is False
    assert driver.enable(True)[0]
    driver.cycle(time.monotonic())
    assert driver.state == HandleState.ENABLED
    servos.raise_hardware_error(1, ct.HardwareError.OVERLOAD)     # a new fault: a new report
    driver.cycle(time.monotonic())
    assert driver.state == HandleState.FAULT and driver.take_fault() and driver.counters.faults == 2


def test_an_overload_latched_by_a_stall_faults_within_one_cycle_of_the_latch(make_driver):
    servos, driver = make_driver()
    servos.set_stalled(1, True, overload_after=0.1)
    driver.command(np.array([0.002, 0.0, 0.0, 0.0]))
    deadline = time.monotonic() + 5.0
    latched = False
    while not latched:
        assert time.monotonic() < deadline, 'no overload latched within 5 s'
        driver.cycle(time.monotonic())
        latched = servos.servo(1).get('hardware_error_status') != 0
        time.sleep(0.005)
    if driver.state != HandleState.FAULT:
        # the latch came after this cycle's feedback read (at its goal write): the next one
        driver.cycle(time.monotonic())
    assert driver.state == HandleState.FAULT and 'servo ID 1: overload' in driver.fault_reason
    assert torque(servos) == [0, 0, 0, 0]


# --- driver_node as a process --------------------------------------------------------------

def test_driver_node_says_a_latched_overload_at_once_not_at_its_diagnostics_period(graph, probe,
                                                                                   tmp_path):
    link, control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
    graph.start('dxl_emulator', name='dxl_emulator', args=[
        '--link', link, '--control', control, '--positions', *map(str, ZEROS)], ready=(link, control))
    control_rate = 50.0
    # a 10 s diagnostics period: only the report at once can bring the ERROR in time
    graph.start('driver_node', name='driver_node', params={
        'port': link, 'calibration_file': str(tmp_path / 'calibration.yaml'),
        'directions': [1, -1, 1, -1], 'control_rate': control_rate, 'diagnostics_rate': 0.1,
        'watchdog_timeout': 0.5})
    states = probe.collect('joint_states', JointState)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    states.wait_for(timeout=30.0, what='the first joint_states')
    assert probe.call(Trigger, 'calibrate', timeout=15.0).success
    response = probe.call(SetBool, 'enable', SetBool.Request(data=True))
    assert response.success, response.message
    probe.spin_for(0.3)
    send_command(control, 'events')                       # forget the start-up's
    assert send_command(control, 'hw_error 3 overload')['ok']
    report = diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.ERROR and 'servo ID 3: overload' in s.message
                      for s in m.status), timeout=8.0, what='an ERROR diagnostic: overload')
    events = send_command(control, 'events')['events']
    latch = next(e['time'] for e in events if e['event'] == 'hardware_error' and e['id'] == 3)
    # the emulator's latch (monotonic clock) on the driver's clock (system time), this machine
    latch_stamp = latch + (time.time() - time.monotonic())
    reported = stamp_seconds(report.header.stamp)
    assert reported > latch_stamp - 0.01
    # the control cycles the driver published between the latch and the report: each
    # cycle reads the feedback, and the first after the latch carries the Alert bit
    between = [m for m in states.messages if latch_stamp < stamp_seconds(m.header.stamp) < reported]
    assert len(between) <= 2, (f'{len(between)} control cycles between the latch and the '
                               f'ERROR diagnostic ({(reported - latch_stamp) * 1e3:.0f} ms)')
    snapshot = send_command(control, 'snapshot')['servos']
    assert [snapshot[str(i)]['torque_enable'] for i in IDS] == [0, 0, 0, 0]
    assert {e['id'] for e in events if e['event'] == 'torque' and e['value'] == 0} >= {1, 2, 4}

