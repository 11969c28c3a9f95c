"""The emulator's pure logic: packets in, status packets out, on a stepped clock."""

import pytest

from catheter_driver import control_table as ct
from catheter_driver import protocol as p
from catheter_driver.emulator import EmulatedServos


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def servos(clock):
    return EmulatedServos([1, 2], clock=clock)


def send(servos, dxl_id, inst, params=()):
    [packet] = p.Framer().feed(p.instruction_packet(dxl_id, inst, params))
    return [parse_status(r.data) for r in servos.handle(packet)]


def parse_status(data):
    [status] = p.Framer().feed(data)   # a status packet frames like an instruction
    assert status.crc_ok and status.instruction == p.INST_STATUS
    return status.dxl_id, status.params[0], bytes(status.params[1:])


def write(servos, dxl_id, name, value):
    reg = ct.REGISTERS[name]
    return send(servos, dxl_id, p.INST_WRITE, [reg.address & 0xFF, reg.address >> 8] + reg.encode(value))


def read(servos, dxl_id, name):
    reg = ct.REGISTERS[name]
    [(_, error, data)] = send(servos, dxl_id, p.INST_READ, [reg.address, 0, reg.size, 0])
    return error, reg.decode(int.from_bytes(data, 'little'))


def test_ping_answers_model_and_firmware_and_crc_is_the_sdks(servos):
    assert send(servos, 2, p.INST_PING) == [(2, 0, bytes([0xB0, 0x04, 52]))]
    assert send(servos, 9, p.INST_PING) == []
    # the e-manual's example: ping ID 1 is FF FF FD 00 01 03 00 01 19 4E
    assert p.instruction_packet(1, p.INST_PING) == bytes.fromhex('fffffd0001030001194e')


def test_byte_stuffing_round_trip():
    packet = p.instruction_packet(1, p.INST_WRITE, [116, 0, 0xFF, 0xFF, 0xFD, 0x00])
    assert b'\xff\xff\xfd\xfd' in packet
    [parsed] = p.Framer().feed(b'\x00\x13' + packet[:5] + packet[5:])
    assert parsed.crc_ok and parsed.params == bytes([116, 0, 0xFF, 0xFF, 0xFD, 0x00])


def test_eeprom_is_writable_only_with_torque_off(servos):
    assert write(servos, 1, 'operating_mode', 5) == [(1, 0, b'')]
    assert write(servos, 1, 'torque_enable', 1) == [(1, 0, b'')]
    assert write(servos, 1, 'operating_mode', 4) == [(1, ct.ERROR_ACCESS, b'')]
    assert write(servos, 1, 'present_position', 4) == [(1, ct.ERROR_ACCESS, b'')]
    assert write(servos, 1, 'operating_mode', 4)[0][1] == ct.ERROR_ACCESS
    assert read(servos, 1, 'operating_mode') == (0, 5)
    assert write(servos, 2, 'operating_mode', 2) == [(2, ct.ERROR_DATA_RANGE, b'')]


def test_motion_follows_the_goal_at_the_profile_velocity(servos, clock):
    write(servos, 1, 'operating_mode', 5)
    write(servos, 1, 'profile_velocity', 100)          # 22.9 rpm = 1563 ticks/s
    write(servos, 1, 'torque_enable', 1)
    write(servos, 1, 'goal_position', 2048 + 1000)
    clock.now += 0.2
    _, position = read(servos, 1, 'present_position')
    assert position == pytest.approx(2048 + 313, abs=2)
    clock.now += 1.0
    assert read(servos, 1, 'present_position') == (0, 3048)


def test_bus_watchdog_sleeps_with_torque_off(servos, clock):
    write(servos, 1, 'bus_watchdog', 5)
    clock.now += 1.0
    assert read(servos, 1, 'bus_watchdog') == (0, 5)


def test_bus_watchdog_stops_motion_and_locks_goals_until_cleared(servos, clock):
    write(servos, 1, 'operating_mode', 5)
    write(servos, 1, 'profile_velocity', 100)
    write(servos, 1, 'bus_watchdog', 5)                 # 100 ms
    write(servos, 1, 'torque_enable', 1)
    write(servos, 1, 'goal_position', 2048 + 4000)
    clock.now += 0.5                                 # silence: trips at 100 ms
    snapshot = servos.snapshot()[1]
    assert snapshot['bus_watchdog'] == -1
    assert snapshot['position'] == pytest.approx(2048 + 156, abs=2)
    assert write(servos, 1, 'goal_position', 0) == [(1, ct.ERROR_DATA_RANGE, b'')]
    assert write(servos, 1, 'bus_watchdog', 0) == [(1, 0, b'')]
    assert write(servos, 1, 'goal_position', 2048) == [(1, 0, b'')]


def test_time_the_emulator_did_not_run_is_not_bus_silence(servos, clock):
    events = []
    servos.servo(1).on_event = events.append
    write(servos, 1, 'bus_watchdog', 5)                 # 100 ms
    write(servos, 1, 'torque_enable', 1)
    clock.now += 1.0                                 # the emulator was descheduled for 0.95 s
    servos.excuse_silence(0.95)
    assert read(servos, 1, 'bus_watchdog') == (0, 5)
    assert not events
    clock.now += 0.2                                 # real silence
    assert servos.snapshot()[1]['bus_watchdog'] == -1
    assert events == ['servo ID 1: bus watchdog tripped, no instruction for 0.200 s (limit 100 ms)']


def test_shutdown_error_latches_until_reboot(servos, clock):
    write(servos, 2, 'torque_enable', 1)
    servos.raise_hardware_error(2, ct.HardwareError.OVERLOAD)
    assert send(servos, 2, p.INST_PING)[0][1] == ct.ERROR_ALERT
    assert read(servos, 2, 'torque_enable') == (ct.ERROR_ALERT, 0)
    assert write(servos, 2, 'torque_enable', 1)[0][1] == ct.ERROR_ALERT | ct.ERROR_RESULT_FAIL
    assert send(servos, 2, p.INST_REBOOT) == [(2, ct.ERROR_ALERT, b'')]
    assert read(servos, 2, 'hardware_error_status') == (0, 0)
    assert write(servos, 2, 'torque_enable', 1) == [(2, 0, b'')]


def test_stalled_servo_draws_the_current_limit_then_overloads(servos, clock):
    write(servos, 1, 'operating_mode', 5)
    write(servos, 1, 'current_limit', 800)
    write(servos, 1, 'torque_enable', 1)
    servos.set_stalled(1, True, overload_after=1.0)
    write(servos, 1, 'goal_position', 3000)
    clock.now += 0.5
    assert read(servos, 1, 'present_current') == (0, 800)
    assert read(servos, 1, 'present_position') == (0, 2048)
    clock.now += 1.0
    assert read(servos, 1, 'hardware_error_status')[1] == ct.HardwareError.OVERLOAD
    assert read(servos, 1, 'torque_enable')[1] == 0


def test_fast_sync_read_is_one_chained_packet_of_8_plus_n_l_plus_4(servos):
    [packet] = p.Framer().feed(p.instruction_packet(0xFE, p.INST_FAST_SYNC_READ, [126, 0, 10, 0, 1, 2]))
    [reply] = servos.handle(packet)
    assert len(reply.data) == 8 + 2 * (10 + 4)
    assert p.crc16(reply.data[:-2]) == int.from_bytes(reply.data[-2:], 'little')
    servos.set_no_reply(2)
    [reply] = servos.handle(packet)                      # the chain breaks at ID 2
    assert len(reply.data) == 8 + 14


def test_reg_write_waits_for_action_and_crc_errors_are_answered(servos):
    reg = ct.REGISTERS['led']
    assert send(servos, 1, p.INST_REG_WRITE, [reg.address, 0, 1]) == [(1, 0, b'')]
    assert read(servos, 1, 'led') == (0, 0)
    send(servos, 0xFE, p.INST_ACTION)
    assert read(servos, 1, 'led') == (0, 1)
    bad = bytearray(p.instruction_packet(1, p.INST_PING))
    bad[-1] ^= 1
    [packet] = p.Framer().feed(bytes(bad))
    assert [parse_status(r.data)[1] for r in servos.handle(packet)] == [ct.ERROR_CRC]
    assert send(servos, 1, 0x77) == [(1, ct.ERROR_INSTRUCTION, b'')]


def test_a_servo_at_another_baud_hears_nothing(servos):
    [packet] = p.Framer().feed(p.instruction_packet(1, p.INST_PING))
    assert servos.handle(packet, baud=57600) == []
    assert len(servos.handle(packet, baud=1_000_000)) == 1


def test_recording_keeps_the_times_of_the_feedback_reads_only(servos, clock):
    feedback = [ct.FEEDBACK_START & 0xFF, ct.FEEDBACK_START >> 8, ct.FEEDBACK_LENGTH, 0, 1, 2]
    error_status = ct.REGISTERS['hardware_error_status'].address
    assert servos.take_feedback_reads() == []              # not recording
    servos.record_goals(True)
    for inst, params in ((p.INST_FAST_SYNC_READ, feedback), (p.INST_SYNC_READ, feedback),
                         (p.INST_FAST_SYNC_READ, [error_status, 0, 1, 0, 1, 2])):
        clock.now += 0.01
        [packet] = p.Framer().feed(p.instruction_packet(0xFE, inst, params))
        servos.handle(packet)
    assert servos.take_feedback_reads() == pytest.approx([100.01, 100.02])   # not the status read
    assert servos.take_feedback_reads() == []
    servos.record_goals(False)
    servos.handle(packet)
    assert servos.take_feedback_reads() == []
