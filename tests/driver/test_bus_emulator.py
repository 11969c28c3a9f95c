"""The bus layer through the real dynamixel-sdk against the emulator on a pty."""

import select
import threading
import time
from types import SimpleNamespace

import pytest

from catheter_driver import control_table as ct
from catheter_driver import dxl_emulator
from catheter_driver.bus import (BusConfig, CommunicationError, DynamixelBus, IdentificationError,
                                 PortError)
from catheter_driver.dxl_emulator import send_command
from tests.driver.driver_helpers import BAUD, IDS, wait_until


def test_identify_and_configure(bus, emulator):
    servos = bus.identify()
    assert sorted(servos) == IDS and all(s.model == 1200 and s.firmware == 52 for s in servos.values())
    assert bus.fast_sync_read
    bus.configure(BusConfig(current_limit=900, bus_watchdog=5, profile_velocity=300))
    for dxl_id in IDS:
        servo = emulator.servos.servo(dxl_id)
        assert servo.get('operating_mode') == ct.OperatingMode.CURRENT_BASED_POSITION
        assert servo.get('current_limit') == 900 and servo.get('bus_watchdog') == 5
        assert servo.get('return_delay_time') == 0 and servo.get('homing_offset') == 0
    feedback = bus.read_feedback()
    assert feedback.position.tolist() == [2048] * 4
    assert bus.read_status()[3].voltage == pytest.approx(5.0)


def test_extended_position_is_an_option(bus, emulator):
    bus.identify()
    bus.configure(BusConfig(operating_mode=ct.OperatingMode.EXTENDED_POSITION))
    assert {emulator.servos.servo(i).get('operating_mode') for i in IDS} == {4}


def test_missing_id_is_refused_naming_the_id(make_emulator):
    emulator = make_emulator(ids=[1, 2, 4])
    bus = DynamixelBus(emulator.port, BAUD, IDS)
    bus.open()
    with pytest.raises(IdentificationError, match='servo ID 3 does not answer') as caught:
        bus.identify()
    assert caught.value.dxl_id == 3
    bus.close()


def test_wrong_model_is_refused_naming_the_id(make_emulator):
    emulator = make_emulator(model=1190)          # an XL330-M077
    bus = DynamixelBus(emulator.port, BAUD, IDS)
    bus.open()
    with pytest.raises(IdentificationError, match='servo ID 1 is model 1190, expected 1200'):
        bus.identify()
    bus.close()


def test_wrong_baud_finds_nobody(make_emulator):
    emulator = make_emulator(baud=57600)
    bus = DynamixelBus(emulator.port, BAUD, IDS)
    bus.open()
    with pytest.raises(IdentificationError, match='at 1000000 bit/s'):
        bus.identify()
    bus.close()


def test_old_firmware_falls_back_to_sync_read(make_emulator):
    emulator = make_emulator(firmware=45)
    bus = DynamixelBus(emulator.port, BAUD, IDS)
    bus.open()
    bus.identify()
    assert not bus.fast_sync_read
    assert bus.read_feedback().position.tolist() == [2048] * 4
    bus.close()


def test_goals_reach_the_servos_as_sync_write(bus, emulator):
    bus.identify()
    bus.configure(BusConfig(bus_watchdog=0))
    bus.set_torque(True)
    goals = [2048 + 300, 2048 - 300, -5000, 70000]
    before = emulator.servos.stats()['rx_bytes']
    bus.write_goals(goals)
    # Sync Write has no status packet: wait until the emulator has taken it
    wait_until(lambda: emulator.servos.stats()['rx_bytes'] > before, 2.0, 'the Sync Write')
    assert emulator.servos.stats()['rx_bytes'] - before == 14 + 4 * (1 + 4)
    assert [emulator.servos.servo(i).get('goal_position') for i in IDS] == goals


def test_a_stalled_emulator_does_not_trip_the_bus_watchdog(bus, emulator):
    # The master keeps writing while the emulator's process is not running (a loaded
    # machine); the packets wait in the pty. A real servo would have heard them.
    bus.identify()
    bus.configure(BusConfig(bus_watchdog=5))          # 100 ms
    bus.set_torque(True)
    with emulator._lock:                              # the serving loop waits here: a stall
        for k in range(25):
            bus.write_goals([2048 + k] * len(IDS))
            time.sleep(0.02)
    wait_until(lambda: emulator.servos.servo(IDS[-1]).get('goal_position') == 2048 + 24, 2.0,
               'the queued goals')
    assert not any(s.watchdog_tripped for s in bus.read_status().values())


def test_each_fault_is_a_clear_error(bus, emulator):
    bus.identify()
    bus.configure(BusConfig())
    emulator.servos.set_no_reply(2)
    with pytest.raises(CommunicationError, match='Fast Sync Read'):
        bus.read_feedback()
    assert bus.find_silent() == [2]
    emulator.servos.set_no_reply(2, False)
    emulator.servos.set_corrupt_crc(3)
    with pytest.raises(CommunicationError, match='Incorrect status packet'):
        bus.read_feedback()
    with pytest.raises(CommunicationError, match='servo ID 3'):
        bus.read_register(3, 'present_position')
    emulator.servos.clear_faults()
    emulator.servos.set_slow(4, 0.2)                  # beyond the SDK's ~34 ms timeout, 3 tries
    with pytest.raises(CommunicationError):
        bus.read_register(4, 'present_position')
    emulator.servos.clear_faults()
    # the late answer arrives after the SDK gave up: the next read may trip on it
    wait_until(lambda: emulator.servos.stats()['tx_bytes'] > 0 and _settled(bus), 2.0, 'a clean read')
    emulator.servos.raise_hardware_error(1, ct.HardwareError.OVERHEATING)
    status = bus.read_status()
    assert status[1].errors == ['overheating'] and status[2].hardware_error == 0
    bus.reboot(1)
    assert bus.read_status()[1].hardware_error == 0


def test_port_vanishes_and_comes_back(bus, emulator):
    bus.identify()
    send_command(emulator.control_path, 'unplug')
    with pytest.raises(PortError):
        for _ in range(3):            # the first read may still see buffered state
            bus.read_feedback()
    bus.close()
    with pytest.raises(PortError, match='cannot open'):
        bus.open()
    assert send_command(emulator.control_path, 'replug') == {'ok': True}
    bus.open()
    assert sorted(bus.identify()) == IDS


def test_an_unplug_from_another_thread_between_two_looks_at_the_pty_leaves_the_emulator_serving(
        bus, emulator, monkeypatch):
    """The in-process emulator's unplug() closes the pty from the caller's thread: when that
    falls between the serving thread's look at the pty and its select, the select sees a
    closed descriptor, and the emulator must serve on (it used to die with EBADF)."""
    bus.identify()
    unplugged = threading.Event()

    def select_after_an_unplug(readers, *args):
        if not unplugged.is_set():
            unplugged.set()
            emulator.unplug()   # the descriptor in ``readers`` is closed now
        return select.select(readers, *args)

    monkeypatch.setattr(dxl_emulator, 'select', SimpleNamespace(select=select_after_an_unplug))
    wait_until(unplugged.is_set, 2.0, 'the serving thread to select')
    bus.close()
    emulator.replug()
    bus.open()
    assert sorted(bus.identify()) == IDS


def test_control_channel_commands(emulator):
    path = emulator.control_path
    assert send_command(path, 'stall 2 on')['ok']
    assert emulator.servos.servo(2).faults.stalled
    assert send_command(path, 'hw_error 2 overload')['ok']
    assert emulator.servos.servo(2).get('hardware_error_status') == ct.HardwareError.OVERLOAD
    answer = send_command(path, 'hw_error 2 melted')
    assert not answer['ok'] and 'usage' in answer['error']
    assert not send_command(path, 'no_reply 9 on')['ok']
    assert send_command(path, 'snapshot')['servos']['1']['position'] == 2048


def _settled(bus):
    try:
        bus.read_feedback()
        return True
    except CommunicationError:
        return False
