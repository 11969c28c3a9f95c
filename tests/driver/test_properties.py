"""Invariants, with hypothesis: packet framing, and goals that never jump (fake bus)."""

import numpy as np
from hypothesis import given, settings, strategies as st

from catheter_common.joint_command import BadCommand
from catheter_common.names import HandleState
from catheter_driver import driver_core as core, protocol as p
from catheter_driver.bus import BusConfig
from catheter_driver.units import RackConverter, pitch_radius
from tests.driver.driver_helpers import FakeBus

RADIUS = pitch_radius(0.0005, 20)
_TICKS_PER_METRE = RackConverter(RADIUS, [1, -1, 1, -1], [2048] * 4).ticks_per_metre
MAX_STEP_TICKS = 0.002 * _TICKS_PER_METRE + 1   # max_step, and a tick of rounding
TRAVEL_TICKS = 0.03 * _TICKS_PER_METRE + 1


def _enabled_driver(tmp_path_factory, goals_on_command=False):
    """A calibrated, enabled DriverCore on a FakeBus of 4 servos (travel 30 mm, max_step 2 mm)."""
    bus = FakeBus(4)
    settings_ = core.DriverSettings(
        names=['a', 'b', 'c', 'd'], ids=bus.ids, radius=RADIUS, directions=[1, -1, 1, -1],
        travel=0.03, max_step=0.002, bus_config=BusConfig(), operating_mode='current_based_position',
        calibration_file=str(tmp_path_factory.mktemp('cal') / 'calibration.yaml'), status_period=0.0,
        goals_on_command=goals_on_command)
    driver = core.DriverCore(bus, settings_, log=lambda *a: None)
    driver.connect(0.0)
    assert driver.calibrate()[0] and driver.enable(True)[0]
    return bus, driver


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 252), st.integers(0, 255), st.binary(max_size=40), st.binary(max_size=12),
       st.integers(1, 7))
def test_framer_recovers_every_packet_from_noise_and_chunks(dxl_id, inst, params, junk, chunk):
    packet = p.instruction_packet(dxl_id, inst, params)
    stream = junk.replace(b'\xff\xff\xfd', b'') + packet
    framer, found = p.Framer(), []
    for start in range(0, len(stream), chunk):
        found += framer.feed(stream[start:start + chunk])
    good = [f for f in found if f.crc_ok]
    assert good and good[-1].dxl_id == dxl_id and good[-1].instruction == inst
    assert good[-1].params == params


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.lists(st.floats(-0.2, 0.2), min_size=4, max_size=4),
                          st.lists(st.integers(-3000, 3000), min_size=4, max_size=4)),
                min_size=1, max_size=15))
def test_goals_stay_on_the_travel_and_within_max_step_of_the_present_position(tmp_path_factory,
                                                                              steps):
    bus, driver = _enabled_driver(tmp_path_factory)
    for now, (command, shaft_offset) in enumerate(steps, start=1):
        try:
            driver.command(np.array(command))
        except BadCommand:
            pass   # beyond the travel: refused, the last target holds
        bus.position = 2048 + np.array(shaft_offset)
        bus.goals.clear()
        driver.cycle(float(now))
        assert len(bus.goals) == 1
        goal = bus.goals[0]
        present = bus.position
        clamped_present = np.clip(present - 2048, -TRAVEL_TICKS, TRAVEL_TICKS) + 2048
        assert np.all(np.abs(goal - 2048) <= TRAVEL_TICKS)
        assert np.all(np.abs(goal - clamped_present) <= MAX_STEP_TICKS)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(
    st.tuples(st.just('command'), st.lists(st.one_of(st.floats(-0.03, 0.03), st.floats(-0.2, 0.2)),
                                           min_size=4, max_size=4)),
    st.tuples(st.sampled_from(['cycle', 'failed_cycle']),
              st.lists(st.integers(-3000, 3000), min_size=4, max_size=4))),
    min_size=1, max_size=30))
def test_goals_written_on_arrival_stay_on_the_travel_and_within_max_step_and_none_is_left_stale(
        tmp_path_factory, events):
    """Event stepping: goals are written when a command arrives, between cycles at any time;
    every write keeps the limits of the last measured position, none follows a failed feedback
    read (the shafts moved on unseen), and a cycle without such a write writes the goals again
    (a lost Sync Write is never left standing)."""
    bus, driver = _enabled_driver(tmp_path_factory, goals_on_command=True)
    read = bus.position.copy()         # what the driver last measured
    wrote_since_cycle = False
    last_read_failed = False
    for now, (kind, values) in enumerate(events, start=1):
        bus.goals.clear()
        if kind == 'command':
            try:
                driver.command(np.array(values), float(now))
            except BadCommand:
                pass   # beyond the travel: refused, the last target holds
            assert len(bus.goals) <= 1
            assert not (bus.goals and last_read_failed), 'goals from a stale position'
            wrote_since_cycle |= bool(bus.goals)
        else:
            bus.position = 2048 + np.array(values)
            bus.failing_reads = last_read_failed = kind == 'failed_cycle'
            driver.cycle(float(now))
            bus.failing_reads = False
            if last_read_failed:
                assert not bus.goals, 'goals after a failed feedback read'
                continue
            read = bus.position.copy()
            if not wrote_since_cycle and driver.state == HandleState.ENABLED:   # not a fault yet
                assert len(bus.goals) == 1, 'a cycle after no write on arrival refreshes the goals'
            wrote_since_cycle = False
        for goal in bus.goals:
            clamped_read = np.clip(read - 2048, -TRAVEL_TICKS, TRAVEL_TICKS) + 2048
            assert np.all(np.abs(goal - 2048) <= TRAVEL_TICKS)
            assert np.all(np.abs(goal - clamped_read) <= MAX_STEP_TICKS)
