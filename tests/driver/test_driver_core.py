"""The driver's state machine through the SDK against the emulator (no ROS)."""

import dataclasses
import time

import numpy as np
import pytest

from catheter_common.joint_command import BadCommand
from catheter_common.names import HandleState
from catheter_driver import control_table as ct, driver_core as core
from catheter_driver.bus import BusConfig, DynamixelBus
from catheter_driver.units import pitch_radius
from tests.driver.driver_helpers import BAUD, IDS, wait_until

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
RADIUS = pitch_radius(0.0005, 20)
TICKS_PER_MM = 0.001 / RADIUS * 4096 / (2 * np.pi)   # 130.4


@pytest.fixture
def make_core(emulator, tmp_path):
    cores = []

    def make(**overrides):
        settings = dict(names=NAMES, ids=IDS, radius=RADIUS, directions=[1, -1, 1, -1],
                        travel=0.03, max_step=0.002, bus_config=BusConfig(bus_watchdog=25),
                        operating_mode='current_based_position',
                        calibration_file=str(tmp_path / 'calibration.yaml'),
                        error_tolerance=0.2, status_period=0.0, backoff_initial=0.05,
                        backoff_max=0.2)
        settings.update(overrides)
        driver = core.DriverCore(DynamixelBus(emulator.port, BAUD, IDS),
                                 core.DriverSettings(**settings), log=lambda *a: None)
        cores.append(driver)
        return driver

    yield make
    for driver in cores:
        driver.bus.close()


def run_cycles(driver, seconds, period=0.01):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        driver.cycle(time.monotonic())
        time.sleep(period)


def calibrated_enabled(driver, emulator, zeros=(1000, 2000, 3000, 4000)):
    for dxl_id, zero in zip(IDS, zeros):
        emulator.servos.servo(dxl_id).position = float(zero)
    driver.connect(time.monotonic())
    assert not driver.calibrated
    assert driver.enable(True)[0] is False            # refuses without calibration
    assert driver.calibrate()[0]
    assert driver.enable(True) == (True, 'enabled, holding the measured positions')


def test_rack_positions_reach_the_servos_as_ticks_with_directions_and_offsets(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    driver.command(np.array([0.001, 0.001, -0.0005, 0.0]))
    run_cycles(driver, 0.6)
    goals = [emulator.servos.servo(i).get('goal_position') for i in IDS]
    assert goals == [1000 + 130, 2000 - 130, 3000 - 65, 4000]
    measured = driver.measurement()
    assert measured.position == pytest.approx([0.001, 0.001, -0.0005, 0.0], abs=1e-5)


def test_goal_never_leads_the_present_position_by_more_than_max_step(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    emulator.servos.set_stalled(1, True)                 # rack_1 cannot follow
    driver.command(np.array([0.02, 0.0, 0.0, 0.0]))
    run_cycles(driver, 0.3)
    assert emulator.servos.servo(1).get('goal_position') - 1000 <= round(2 * TICKS_PER_MM) + 1
    # a command beyond the travel is refused whole: the last target holds
    emulator.servos.set_stalled(1, False)
    with pytest.raises(BadCommand, match=r'beyond the travel: rack_1 0\.05 m not in \[-0\.03, 0\.03\] m$'):
        driver.command(np.array([0.05, 0.0, 0.0, 0.001]))
    assert driver.target.tolist() == [0.02, 0.0, 0.0, 0.0]
    driver.command(np.array([0.03 + 1e-7, 0.0, 0.0, 0.0]))   # float rounding: clipped
    assert driver.target[0] == 0.03


def test_a_silent_servo_is_a_fault_after_the_tolerance_window(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    emulator.servos.set_no_reply(3)
    run_cycles(driver, 0.5)
    assert driver.state == HandleState.FAULT
    assert 'not answering: servo IDs [3]' in driver.fault_reason
    assert emulator.servos.servo(1).get('torque_enable') == 0
    emulator.servos.set_no_reply(3, False)
    ok, message = driver.clear_fault(time.monotonic())
    assert ok, message
    assert driver.state == HandleState.CONFIGURED and driver.calibrated


def test_one_failed_cycle_after_a_pause_is_not_a_fault(make_core, emulator):
    # a slow start (or a busy machine) leaves time without cycles; that is not
    # time of a failing bus: the tolerance counts from the first failed cycle
    driver = make_core(error_tolerance=0.2)
    calibrated_enabled(driver, emulator)
    later = time.monotonic() + 5.0
    emulator.servos.set_no_reply(3)
    driver.cycle(later)
    assert driver.state == HandleState.ENABLED and driver.counters.consecutive_errors == 1
    emulator.servos.set_no_reply(3, False)
    driver.cycle(later + 0.01)
    assert driver.state == HandleState.ENABLED and driver.counters.consecutive_errors == 0
    emulator.servos.set_no_reply(3)
    driver.cycle(later + 0.02)
    driver.cycle(later + 0.25)
    assert driver.state == HandleState.FAULT and 'bus failed for 0.23 s' in driver.fault_reason


def test_hardware_error_faults_and_clear_fault_restarts_without_a_jump(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    driver.command(np.array([0.002, 0.0, 0.0, 0.0]))
    run_cycles(driver, 0.4)
    emulator.servos.raise_hardware_error(2, ct.HardwareError.OVERLOAD)
    run_cycles(driver, 0.1)
    assert driver.state == HandleState.FAULT and 'servo ID 2: overload' in driver.fault_reason
    position = driver.measurement().position.copy()
    assert driver.clear_fault(time.monotonic())[0]
    assert driver.enable(True)[0]
    run_cycles(driver, 0.2)
    assert driver.measurement().position == pytest.approx(position, abs=2e-5)
    assert [emulator.servos.servo(i).get('hardware_error_status') for i in IDS] == [0] * 4


def test_port_loss_reconnects_with_backoff_and_resumes_from_measured(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    emulator.unplug()
    run_cycles(driver, 0.2)
    assert driver.state == HandleState.FAULT and 'port lost' in driver.fault_reason
    emulator.replug()
    deadline = time.monotonic() + 5.0
    while driver.state != HandleState.ENABLED and time.monotonic() < deadline:
        run_cycles(driver, 0.05)
    assert driver.state == HandleState.ENABLED and driver.counters.reconnects == 1
    assert driver.target == pytest.approx(driver.measurement().position, abs=1e-5)


def test_power_cycle_in_multi_turn_mode_demands_calibration(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator, zeros=(9000, 2000, 3000, 4000))
    driver.shutdown(torque_off=True)
    emulator.servos.servo(1).position = 10000.0          # rack_1 pulled 7.7 mm by hand
    emulator.servos.power_cycle(1)                       # 10000 -> 10000 mod 4096 = 1808
    again = make_core()
    again.connect(time.monotonic())
    assert not again.calibrated
    assert 'servo ID 1 (rack_1) was powered off' in again.calibration_problem
    assert again.enable(True)[0] is False


def test_estop_holds_until_an_explicit_enable(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator)
    assert driver.estop()[0] and driver.state == HandleState.ESTOP
    driver.command(np.array([0.002, 0.0, 0.0, 0.0]))  # ignored while stopped
    run_cycles(driver, 0.2)
    assert emulator.servos.servo(1).get('goal_position') == 1000
    assert emulator.servos.servo(1).get('torque_enable') == 1   # estop_action hold
    assert driver.enable(True)[0] and driver.state == HandleState.ENABLED


def test_watchdog_stops_the_servos_when_the_driver_goes_silent(make_core, emulator):
    # 100 ms watchdog; 20 x 0.229 rpm = 313 ticks/s, so the trip comes mid-motion
    driver = make_core(bus_config=BusConfig(bus_watchdog=5, profile_velocity=20))
    calibrated_enabled(driver, emulator)
    driver.command(np.array([0.002, 0.0, 0.0, 0.0]))
    driver.cycle(time.monotonic())                   # one goal 2 mm away, then silence
    wait_until(lambda: emulator.servos.snapshot()[1]['bus_watchdog'] == -1, 2.0, 'the watchdog')
    stopped = emulator.servos.snapshot()[1]['position']
    time.sleep(0.1)
    assert emulator.servos.snapshot()[1]['position'] == stopped
    assert 1000 < stopped < 1000 + TICKS_PER_MM       # stopped well short of the goal


def test_a_servo_losing_power_while_enabled_is_a_fault(make_core, emulator):
    driver = make_core()
    calibrated_enabled(driver, emulator, zeros=(1000, 2000, 3000, 4000))
    emulator.servos.servo(4).position = 4000.0 + 3000.0
    emulator.servos.power_cycle(4)                       # 7000 -> 2904: turn count lost
    run_cycles(driver, 0.1)
    assert driver.state == HandleState.FAULT and 'servo IDs [4] lost power' in driver.fault_reason
    assert not driver.calibrated and 'servo ID 4 (rack_4) was powered off' in driver.calibration_problem
    assert [emulator.servos.servo(i).get('torque_enable') for i in IDS] == [0] * 4


def test_each_actuator_keeps_to_its_own_travel(make_core, emulator):
    # rack_4 stands in for an insertion stage travelling [0, 0.01] m
    driver = make_core(travel=[(-0.03, 0.03)] * 3 + [(0.0, 0.01)], max_step=0.05)
    calibrated_enabled(driver, emulator)
    for beyond in (-0.002, 0.02):
        with pytest.raises(BadCommand, match='rack_4'):
            driver.command(np.array([0.02, 0.0, 0.0, beyond]))
    driver.command(np.array([0.02, 0.0, 0.0, 0.01]))
    assert driver.target.tolist() == [0.02, 0.0, 0.0, 0.01]
    assert driver.goal_ticks()[3] == 4000 - round(10 * TICKS_PER_MM)   # direction -1
    with pytest.raises(ValueError, match='one \\(lower, upper\\) pair each'):
        dataclasses.replace(driver.settings, travel=[(-1, 1)])


def test_a_rack_measured_beyond_its_travel_is_a_fault_before_any_goal(make_core, emulator):
    # as a servo that lost its turn count looks until the status read says so
    driver = make_core(status_period=10.0)
    calibrated_enabled(driver, emulator)
    driver.cycle(time.monotonic())
    goal = emulator.servos.servo(2).get('goal_position')
    emulator.servos.servo(2).position = float(2000 + 2 * ct.TICKS_PER_REV)    # 63 mm off
    driver.cycle(time.monotonic())
    assert driver.state == HandleState.FAULT
    assert "['rack_2'] measured beyond the travel" in driver.fault_reason
    assert emulator.servos.servo(2).get('goal_position') == goal
    assert emulator.servos.servo(2).get('torque_enable') == 0
    assert not driver.calibrated and driver.enable(True)[0] is False
