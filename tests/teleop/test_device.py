"""The non-blocking device reader: missing at start, unplugged, replugged, corrupt."""

import struct

import pytest

from catheter_teleop.device import JoystickDevice
from catheter_teleop.fake_pad import FakePad
from catheter_teleop.js_event import JsEvent, encode_js_event


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.fixture
def setup(tmp_path):
    clock = Clock()
    pad = FakePad(tmp_path / 'js0', axes=2, buttons=2)
    device = JoystickDevice(pad.path, reopen_interval=1.0, clock=clock)
    yield pad, device, clock
    device.close()
    pad.unplug()


def test_missing_at_start_then_plugged_in(setup):
    pad, device, clock = setup
    result = device.poll()
    assert not result.connected and not result.events
    assert 'cannot open' in device.status
    pad.plug()
    clock.now = 0.5
    assert not device.poll().connected  # not retried before the interval
    clock.now = 1.0
    result = device.poll()
    assert result.connected and result.newly_connected
    assert len(result.events) == 4 and all(e.is_init for e in result.events)
    assert device.status.endswith('connected')


def test_unplugged_is_reported_once_and_replugged_is_picked_up(setup):
    pad, device, clock = setup
    pad.plug()
    assert device.poll().connected
    pad.button(1, True)
    assert device.poll().events == [JsEvent(pad.time_ms, 1, False, 1)]
    assert device.poll().events == []  # nothing waiting, still connected
    pad.unplug()
    result = device.poll()
    assert not result.connected and result.lost == 'end of file (device closed)'
    clock.now = 1.0
    again = device.poll()
    assert not again.connected and again.lost is None  # missing now, reported once
    pad.plug()
    clock.now = 2.0
    assert device.poll().newly_connected


def test_events_read_before_the_loss_are_kept(setup):
    pad, device, clock = setup
    pad.plug(init=False)
    device.poll()
    pad.button(0, True)
    pad.write(b'\x00' * 3)  # and a partial record, never completed
    pad.unplug()
    results = [device.poll(), device.poll()]
    assert [e.number for r in results for e in r.events] == [0]
    assert results[-1].lost == 'end of file (device closed)'


def test_a_malformed_record_drops_the_device_and_it_is_reopened(setup):
    pad, device, clock = setup
    pad.plug(init=False)
    device.poll()
    good = encode_js_event(JsEvent(1, 1, False, 0))
    pad.write(good + struct.pack('<IhBB', 0, 0, 0x40, 0))
    result = device.poll()
    assert not result.connected and 'malformed record' in result.lost
    assert [e.number for e in result.events] == [0]
    clock.now = 1.0
    assert device.poll().newly_connected  # the FIFO is still there


def test_split_records_across_polls(setup):
    pad, device, clock = setup
    pad.plug(init=False)
    device.poll()
    record = encode_js_event(JsEvent(3, -100, True, 1))
    pad.write(record[:3])
    assert device.poll().events == []
    pad.write(record[3:])
    assert device.poll().events == [JsEvent(3, -100, True, 1)]


def test_a_path_that_cannot_be_read_is_retried(tmp_path):
    device = JoystickDevice(str(tmp_path), 0.5, clock=Clock())  # a directory: read fails
    result = device.poll()
    assert not result.connected and result.lost is None
    assert 'read failed' in device.status


def test_bad_construction():
    with pytest.raises(ValueError, match='device'):
        JoystickDevice('', 1.0)
    with pytest.raises(ValueError, match='reopen_interval'):
        JoystickDevice('/dev/input/js0', 0.0)
