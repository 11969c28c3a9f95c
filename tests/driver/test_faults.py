"""FaultDetector: which of the bus's answers are a fault, and the reason it gives (fake bus)."""

import math

import numpy as np
import pytest

from catheter_driver import control_table as ct
from catheter_driver.bus import BusError, PortError, ServoStatus
from catheter_driver.faults import Counters, FaultDetector
from tests.driver.driver_helpers import FakeBus

NAMES = ['a', 'b']
TRAVEL = np.array([0.03, 0.03])


def detector(bus=None, error_tolerance=0.5, status_period=0.5, current_limit=1000):
    bus = bus or FakeBus(2)
    return FaultDetector(bus, Counters(), NAMES, -TRAVEL, TRAVEL, current_limit, error_tolerance,
                         status_period, log=lambda *a: None)


def test_bus_errors_are_a_fault_once_they_last_the_tolerance_from_the_first_failed_cycle():
    faults = detector(error_tolerance=0.5)
    error = BusError('no status packet')
    assert faults.bus_failed(10.0, error) is None and faults.failing
    assert faults.bus_failed(10.4, error) is None
    fault = faults.bus_failed(10.5, error)
    assert fault.reason == 'bus failed for 0.50 s: no status packet' and not fault.port_lost
    assert (faults.counters.bus_errors, faults.counters.consecutive_errors) == (3, 3)
    faults.answered()
    assert not faults.failing
    assert faults.bus_failed(20.0, error) is None   # the tolerance runs afresh


def test_a_failing_bus_names_the_servos_that_do_not_answer():
    bus = FakeBus(2)
    bus.find_silent = lambda: [2]
    faults = detector(bus, error_tolerance=0.0)
    assert faults.bus_failed(1.0, BusError('timeout')).reason == (
        'bus failed for 0.00 s: timeout; not answering: servo IDs [2]')

    def unreachable():
        raise BusError('the pings failed too')
    bus.find_silent = unreachable
    assert faults.bus_failed(2.0, BusError('timeout')).reason.endswith(': timeout')


def test_a_lost_port_is_a_fault_at_once_and_in_fault_only_counted():
    faults = detector(error_tolerance=10.0)
    fault = faults.bus_failed(1.0, PortError('/dev/ttyUSB0: port lost'))
    assert fault.reason == '/dev/ttyUSB0: port lost' and fault.port_lost
    assert faults.failed_in_fault(PortError('gone')) is True
    assert faults.failed_in_fault(BusError('timeout')) is False
    assert (faults.counters.bus_errors, faults.counters.consecutive_errors) == (3, 1)


def test_the_status_is_read_once_a_period_or_at_once_when_asked():
    faults = detector(status_period=0.5)
    assert faults.poll_status(1.0) and set(faults.status) == {1, 2}
    assert not faults.poll_status(1.4)
    assert faults.poll_status(1.5)
    faults.read_status_next()
    assert faults.poll_status(1.6)
    assert faults.status_fault() is None   # every servo well


@pytest.mark.parametrize('statuses, reason, power_lost', [
    ({1: ServoStatus(int(ct.HardwareError.OVERLOAD), 5.0, 30.0, power_cycled=True),
      2: ServoStatus(0, 5.0, 30.0, watchdog_tripped=True)},
     'hardware error: servo ID 1: overload', ()),
    ({1: ServoStatus(0, 5.0, 30.0, watchdog_tripped=True),
      2: ServoStatus(0, 5.0, 30.0, power_cycled=True)},
     'servo IDs [2] lost power (RAM reset); clear_fault re-configures', (2,)),
    ({1: ServoStatus(0, 5.0, 30.0, watchdog_tripped=True), 2: ServoStatus(0, 5.0, 30.0)},
     'servo IDs [1]: bus watchdog tripped (the bus was silent too long): stopped; '
     'clear_fault re-configures', ()),
], ids=['hardware-error-first', 'then-power-loss', 'then-watchdog'])
def test_a_status_read_is_one_fault_with_one_reason(statuses, reason, power_lost):
    bus = FakeBus(2)
    bus.read_status = lambda: statuses
    faults = detector(bus)
    assert faults.poll_status(0.0)
    fault = faults.status_fault()
    assert (fault.reason, fault.power_lost, fault.port_lost) == (reason, power_lost, False)


def test_an_alert_reads_the_servos_hardware_error_status_at_once():
    bus = FakeBus(2)
    bus.read_register = lambda dxl_id, name: int(ct.HardwareError.OVERHEATING) if dxl_id == 1 else 0
    faults = detector(bus, status_period=10.0)
    assert faults.poll_status(0.0) and not faults.poll_status(1.0)
    assert faults.alert([1, 2]).reason == ('hardware error: servo ID 1: overheating; servo ID 2: '
                                           'Alert bit set, Hardware Error Status(70) reads 0')
    assert faults.status[1].errors == ['overheating'] and faults.status[1].voltage == 5.0
    assert faults.poll_status(1.0)   # the full status, in the next cycle


def test_an_alert_with_an_unreadable_register_is_a_fault_too():
    bus = FakeBus(2)

    def unreadable(dxl_id, name):
        raise BusError('timeout')
    bus.read_register = unreadable
    faults = detector(bus)
    assert faults.alert([2]).reason == ('hardware error: servo ID 2: Alert bit set, Hardware '
                                        'Error Status(70) unreadable (timeout)')
    assert 2 not in faults.status


def test_an_alert_before_any_status_read_says_the_bits_alone():
    bus = FakeBus(2)
    bus.read_register = lambda dxl_id, name: int(ct.HardwareError.OVERLOAD)
    faults = detector(bus)
    faults.alert([2])
    assert faults.status[2].errors == ['overload'] and math.isnan(faults.status[2].voltage)


def test_clear_forgets_the_status_and_the_failing_operations():
    faults = detector()
    faults.poll_status(0.0)
    faults.bus_failed(1.0, BusError('timeout'))
    faults.cleared()
    assert faults.status == {} and not faults.failing and faults.counters.bus_errors == 1


def test_a_rack_is_beyond_its_travel_past_the_margin_only():
    faults = detector()
    assert faults.beyond_travel(np.array([0.0319, -0.0319])) == []
    assert faults.beyond_travel(np.array([0.0321, -0.0321])) == [0, 1]
    assert faults.travel_fault([1]).reason.startswith("['b'] measured beyond the travel")


def test_servos_at_their_current_limit():
    faults = detector(current_limit=1000)
    assert faults.at_current_limit(np.array([949, -950])) == [1]
