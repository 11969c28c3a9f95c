"""Pure logic: unit conversions, the calibration file and its zeros (turn counts), the
latency check."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_common.names import HandleState
from catheter_driver.bus import BusConfig, latency_timer_warning, watchdog_counts
from catheter_driver.calibration import (Calibration, CalibrationError, Zeros, load_calibration,
                                         resolve_turn_offset, resolve_zeros, save_calibration,
                                         zeros_after_reboot)
from catheter_driver.control_table import TICKS_PER_REV
from catheter_driver.control_table import REGISTERS, decode_hardware_error
from catheter_driver.units import (RackConverter, amps_to_current_counts, pitch_radius,
                                   rack_speed_to_profile_velocity)

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
RADIUS = pitch_radius(0.0005, 20)   # 5 mm


def test_control_table_addresses_match_the_e_manual():
    expected = {'model_number': (0, 2), 'firmware_version': (6, 1), 'id': (7, 1),
                'baud_rate': (8, 1), 'return_delay_time': (9, 1), 'operating_mode': (11, 1),
                'homing_offset': (20, 4), 'current_limit': (38, 2), 'max_position_limit': (48, 4),
                'min_position_limit': (52, 4), 'shutdown': (63, 1), 'torque_enable': (64, 1),
                'hardware_error_status': (70, 1), 'bus_watchdog': (98, 1),
                'profile_acceleration': (108, 4), 'profile_velocity': (112, 4),
                'goal_position': (116, 4), 'present_current': (126, 2),
                'present_velocity': (128, 4), 'present_position': (132, 4),
                'present_input_voltage': (144, 2), 'present_temperature': (146, 1)}
    assert {n: (REGISTERS[n].address, REGISTERS[n].size) for n in expected} == expected
    assert REGISTERS['operating_mode'].eeprom and not REGISTERS['torque_enable'].eeprom
    assert REGISTERS['present_position'].decode(0xFFFFFFFF) == -1
    assert decode_hardware_error(0b100101) == ['input_voltage', 'overheating', 'overload']


def test_pitch_radius_and_ticks_of_one_millimetre():
    assert RADIUS == pytest.approx(0.005)
    converter = RackConverter(RADIUS, [1, -1], [1000, 3000])
    # 1 mm of rack = 0.2 rad of pinion = 130.4 ticks
    assert converter.rack_to_ticks([0.001, 0.001]).tolist() == [1130, 2870]
    assert converter.ticks_to_rack([1000, 3000]).tolist() == [0.0, 0.0]


def test_a_stage_has_its_own_radius_beside_the_racks():
    stage_radius = 0.008 / (2 * np.pi)       # 8 mm per revolution
    converter = RackConverter([RADIUS, stage_radius], [1, -1], [1000, 0])
    assert converter.rack_to_ticks([0.001, 0.008]).tolist() == [1130, -4096]
    assert converter.travel_ticks([0.03, 0.30]).tolist() == [3912, 153600]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.03, 0.03), min_size=4, max_size=4),
       st.lists(st.sampled_from([1, -1]), min_size=4, max_size=4),
       st.lists(st.integers(-100_000, 100_000), min_size=4, max_size=4))
def test_rack_ticks_round_trip_within_half_a_tick(rack, directions, zeros):
    converter = RackConverter(RADIUS, directions, zeros)
    back = converter.ticks_to_rack(converter.rack_to_ticks(rack))
    half_tick = 0.5 / converter.ticks_per_metre
    assert np.all(np.abs(back - np.array(rack)) <= half_tick + 1e-12)


def test_velocity_current_and_profile_units():
    converter = RackConverter(RADIUS, [1, -1], [0, 0])
    # 1 count = 0.229 rpm = 0.02398 rad/s -> 0.1199 mm/s at r = 5 mm
    assert converter.velocity_to_rack([1, 1]) == pytest.approx([1.199e-4, -1.199e-4], rel=1e-3)
    assert converter.current_to_amps([500, 500]).tolist() == [0.5, -0.5]
    assert rack_speed_to_profile_velocity(0.05, RADIUS) == 417
    assert rack_speed_to_profile_velocity(0.0, RADIUS) == 0
    assert amps_to_current_counts(1.0) == 1000


@pytest.mark.parametrize('bad, match', [
    (dict(radius=0.0, directions=[1], zero_ticks=[0]), 'radius'),
    (dict(radius=0.005, directions=[2], zero_ticks=[0]), 'directions'),
    (dict(radius=0.005, directions=[1, 1], zero_ticks=[0]), 'same length'),
    (dict(radius=[0.005, 0.005], directions=[1], zero_ticks=[0]), 'one per actuator'),
    (dict(radius=[0.005, -1.0], directions=[1, 1], zero_ticks=[0, 0]), 'positive'),
])
def test_converter_refuses_bad_setup(bad, match):
    with pytest.raises(ValueError, match=match):
        RackConverter(**bad)


def test_calibration_round_trip(tmp_path):
    path = str(tmp_path / 'sub' / 'calibration.yaml')
    save_calibration(path, Calibration(dict(zip(NAMES, [1, -2, 3, 40000])),
                                       dict(zip(NAMES, [1, 2, 3, 4])), 'current_based_position'))
    loaded = load_calibration(path, NAMES, [1, 2, 3, 4], 'current_based_position')
    assert loaded.zeros_for(NAMES) == [1, -2, 3, 40000]
    assert loaded.written


@pytest.mark.parametrize('text, match', [
    (None, 'no calibration file'),
    ('[1, 2', 'cannot read'),
    ('- a list', 'mapping at the top level'),
    ('version: 2', 'version: expected 1'),
    ('version: 1\noperating_mode: extended_position', 'operating_mode'),
    ('version: 1\noperating_mode: current_based_position\nactuators: {}', 'actuators.rack_1: missing'),
    ('version: 1\noperating_mode: current_based_position\nactuators:\n'
     '  rack_1: {id: 1, zero_ticks: abc}', r'actuators.rack_1.zero_ticks: expected an integer'),
    ('version: 1\noperating_mode: current_based_position\nactuators:\n'
     '  rack_1: {id: 7, zero_ticks: 0}', r'actuators.rack_1.id: file has servo 7'),
])
def test_calibration_errors_name_the_field(tmp_path, text, match):
    path = tmp_path / 'calibration.yaml'
    if text is not None:
        path.write_text(text)
    with pytest.raises(CalibrationError, match=match):
        load_calibration(str(path), NAMES, [1, 2, 3, 4], 'current_based_position')


def test_turn_offset_is_recovered_only_when_unambiguous():
    # travel of 1000 ticks: one candidate turn
    assert resolve_turn_offset(present_ticks=100, zero_ticks=8292, travel_ticks=1000) == 2
    assert resolve_turn_offset(present_ticks=100, zero_ticks=100, travel_ticks=1000) == 0
    # the default rack travel (+/-30 mm = +/-3912 ticks) spans ~2 turns: ambiguous
    assert resolve_turn_offset(present_ticks=100, zero_ticks=2048, travel_ticks=3912) is None


IDS = [1, 2, 3, 4]
TRAVEL_TICKS = [1000] * 4     # one turn fits a power-cycled servo back on its travel


def test_zeros_are_the_files_while_every_servo_is_on_its_travel():
    zeros = resolve_zeros([1000, 2000, 3000, 4000], [1500, 2000, 2100, 4000], IDS, NAMES, [],
                          TRAVEL_TICKS)
    assert zeros == Zeros((1000, 2000, 3000, 4000), (0, 0, 0, 0))
    assert zeros.ticks.tolist() == [1000, 2000, 3000, 4000]


def test_a_power_cycled_servo_gets_its_lost_turns_back_when_one_fits():
    # servo 2 stood at 2000 + 2 turns = 10192; after power-off it reads within one turn
    zeros = resolve_zeros([1000, 10192, 3000, 4000], [1000, 2100, 3000, 4000], IDS, NAMES, [2],
                          TRAVEL_TICKS)
    assert zeros.shift == (0, -2 * TICKS_PER_REV, 0, 0)
    assert zeros.ticks.tolist() == [1000, 2000, 3000, 4000]


def test_turns_found_before_stand_while_the_file_is_the_same():
    found = Zeros((1000, 10192, 3000, 4000), (0, -2 * TICKS_PER_REV, 0, 0))
    present = [1000, 2100, 3000, 4000]
    kept = resolve_zeros(list(found.file), present, IDS, NAMES, [], TRAVEL_TICKS, kept=found)
    assert kept == found
    # a file calibrated anew: its zeros alone, and servo 2 is two turns off it
    with pytest.raises(CalibrationError, match=r'^servo ID 2 \(rack_2\) is -8092 ticks from its '
                                               'calibrated zero, beyond the rack travel'):
        resolve_zeros([1000, 10192, 3000, 4001], present, IDS, NAMES, [], TRAVEL_TICKS, kept=found)


def test_an_ambiguous_turn_or_a_servo_far_off_its_zero_is_no_calibration():
    with pytest.raises(CalibrationError, match=r'^servo ID 3 \(rack_3\) was powered off since it '
                                               'was configured: its multi-turn count is lost'):
        resolve_zeros([1000, 2000, 3000, 4000], [1000, 2000, 100, 4000], IDS, NAMES, [3],
                      [3912] * 4)
    # beyond the travel and half a turn, 3 * 1000 + 2048 ticks: a wrong file, not a lost turn
    assert resolve_zeros([0] * 4, [0, 0, 0, 3048], IDS, NAMES, [], TRAVEL_TICKS).shift == (0,) * 4
    with pytest.raises(CalibrationError, match=r'^servo ID 4 \(rack_4\) is 3049 ticks'):
        resolve_zeros([0] * 4, [0, 0, 0, 3049], IDS, NAMES, [], TRAVEL_TICKS)


def test_zeros_after_a_reboot_follow_the_turns_it_reset():
    # the shafts did not move: a servo that reads a turn less counts from a zero a turn less
    assert zeros_after_reboot([1000, 2000], before=[5000, 2010], after=[904, 2010]).tolist() == [
        1000 - TICKS_PER_REV, 2000]


def test_turns_a_reboot_reset_stand_when_another_servo_loses_power_or_after_a_recalibration(tmp_path):
    """A REBOOT (clear_fault) may reset a turn count: the zeros follow it, and so do the turns the
    next check of the calibration keeps (after another servo's power cycle); calibrate starts afresh."""
    from catheter_driver import driver_core as core
    from tests.driver.driver_helpers import FakeBus

    bus = FakeBus(4)
    bus.position[:] = [2048, 2048 + TICKS_PER_REV, 2048, 2048]   # servo 2 a turn up its count
    driver = core.DriverCore(bus, core.DriverSettings(
        names=['a', 'b', 'c', 'd'], ids=bus.ids, radius=RADIUS, directions=[1, -1, 1, -1],
        travel=0.03, max_step=0.002, bus_config=BusConfig(), operating_mode='current_based_position',
        calibration_file=str(tmp_path / 'calibration.yaml'), status_period=0.0), log=lambda *a: None)
    driver.connect(0.0)
    assert driver.calibrate()[0]

    def reboot(dxl_id):   # servo 2's REBOOT resets its turn count; the shaft does not move
        if dxl_id == 2:
            bus.position[1] -= TICKS_PER_REV
    bus.reboot = reboot
    driver.state = HandleState.FAULT   # what clear_fault clears (any fault)
    assert driver.clear_fault(1.0)[0]
    assert np.allclose(driver.measurement().position, 0.0)
    bus.power_cycled = lambda: [3]          # servo 3 lost power: the calibration is checked again
    driver.connect(2.0)
    assert driver.calibrated, driver.calibration_problem
    assert np.allclose(driver.measurement().position, 0.0)

    bus.power_cycled = lambda: []
    assert driver.calibrate()[0]            # new zeros: no turn lost from them
    driver.connect(3.0)
    assert driver.calibrated, driver.calibration_problem
    assert np.allclose(driver.measurement().position, 0.0)


def test_latency_timer_warning(tmp_path):
    device = tmp_path / 'ttyUSB0'
    device.write_text('')
    sysfs = tmp_path / 'sys'
    (sysfs / 'ttyUSB0').mkdir(parents=True)
    (sysfs / 'ttyUSB0' / 'latency_timer').write_text('16\n')
    warning = latency_timer_warning(str(device), str(sysfs))
    assert '16 ms' in warning and 'echo 1 | sudo tee' in warning and '31 Hz' in warning
    (sysfs / 'ttyUSB0' / 'latency_timer').write_text('1\n')
    assert latency_timer_warning(str(device), str(sysfs)) is None
    assert latency_timer_warning('/dev/pts/99', str(sysfs)) is None   # not FTDI


def test_watchdog_counts_and_bus_config_ranges():
    assert watchdog_counts(0.1) == 5 and watchdog_counts(0.0) == 0 and watchdog_counts(9.0) == 127
    assert watchdog_counts(0.001) == 1
    with pytest.raises(ValueError, match='current_limit'):
        BusConfig(current_limit=2000)
    with pytest.raises(ValueError, match='operating_mode'):
        BusConfig(operating_mode=3)
    with pytest.raises(ValueError, match='profile_velocity'):
        BusConfig(profile_velocity=(10, 40000))
    assert BusConfig(profile_velocity=(10, 20)).profile_velocity_of(1) == 20
    assert BusConfig(profile_velocity=7).profile_velocity_of(3) == 7
