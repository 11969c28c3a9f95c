"""RackSimulator: speed-limited tracking within the travel."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_sim.handle.rack_dynamics import RackSimulator


def test_follows_target_at_max_speed():
    racks = RackSimulator(2, max_speed=0.01, travel=0.03)
    racks.command([0.005, -0.002])
    racks.step(0.1)  # 1 mm per 0.1 s at most
    np.testing.assert_allclose(racks.position, [0.001, -0.001])
    np.testing.assert_allclose(racks.velocity, [0.01, -0.01])
    for _ in range(10):
        racks.step(0.1)
    np.testing.assert_allclose(racks.position, [0.005, -0.002])
    np.testing.assert_allclose(racks.velocity, [0.0, 0.0])


def test_target_beyond_travel_is_clipped():
    racks = RackSimulator(2, max_speed=1.0, travel=0.03)
    assert racks.command([0.05, 0.0]).tolist() == [True, False]
    racks.step(1.0)
    assert racks.position[0] == pytest.approx(0.03)


@pytest.mark.parametrize('kwargs, match', [
    (dict(count=0, max_speed=1, travel=1), 'count'),
    (dict(count=2, max_speed=0, travel=1), 'max_speed'),
    (dict(count=2, max_speed=1, travel=-1), 'travel'),
    (dict(count=2, max_speed=1, travel=1, initial=[0.0]), 'initial'),
    (dict(count=2, max_speed=1, travel=1, initial=[0.0, float('nan')]), 'initial'),
])
def test_bad_construction_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RackSimulator(**kwargs)


def test_non_finite_target_is_refused_and_keeps_the_last_target():
    racks = RackSimulator(1, max_speed=1.0, travel=0.03)
    racks.command([0.01])
    with pytest.raises(ValueError):
        racks.command([float('inf')])
    racks.step(1.0)
    assert racks.position[0] == pytest.approx(0.01)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(0.0, 0.5)), min_size=1, max_size=30))
def test_no_command_sequence_leaves_travel_or_exceeds_speed(steps):
    racks = RackSimulator(1, max_speed=0.05, travel=0.03)
    for target, dt in steps:
        before = racks.position.copy()
        racks.command([target])
        racks.step(dt)
        assert abs(racks.position[0]) <= 0.03
        assert abs(racks.position[0] - before[0]) <= 0.05 * dt + 1e-15


def test_acceleration_is_limited_and_the_axis_stops_on_target_without_overshoot():
    racks = RackSimulator(1, max_speed=0.02, travel=0.03, max_accel=0.1)
    racks.command([0.004])
    positions, velocities = [], []
    for _ in range(400):
        racks.step(0.005)
        positions.append(racks.position[0])
        velocities.append(racks.velocity[0])
    assert max(positions) <= 0.004 + 1e-15                      # no overshoot
    assert positions[-1] == pytest.approx(0.004)
    speeds = np.diff([0.0] + positions) / 0.005
    arrival = int(np.argmax(np.isclose(positions, 0.004, rtol=0, atol=1e-12)))  # the step that lands
    assert np.all(np.abs(np.diff(speeds[:arrival])) <= 0.1 * 0.005 * (1 + 1e-9))   # |dv| <= a dt
    assert max(speeds) < 0.02                                    # 4 mm is too short to reach 20 mm/s at 0.1 m/s^2


def test_backlash_makes_the_rack_lag_a_reversal_by_the_play():
    racks = RackSimulator(1, max_speed=1.0, travel=0.03, backlash=0.001)
    racks.command([0.005])
    racks.step(1.0)
    assert racks.position[0] == pytest.approx(0.0045)   # pushed from behind: half the play behind
    racks.command([0.004])
    racks.step(1.0)
    assert racks.position[0] == pytest.approx(0.0045)   # a 1 mm reversal first crosses the play
    racks.command([0.003])
    racks.step(1.0)
    assert racks.position[0] == pytest.approx(0.0035)


def test_an_asymmetric_axis_stays_in_its_limits():
    stage = RackSimulator(1, max_speed=0.01, lower=-0.05, upper=0.3)
    assert stage.command([0.5]).tolist() == [True]
    for _ in range(100):
        stage.step(1.0)
    assert stage.position[0] == pytest.approx(0.3)


def test_effort_is_positive_and_grows_with_the_pull():
    racks = RackSimulator(2, max_speed=1.0, travel=0.03)
    racks.command([0.0005, 0.0])
    racks.step(1.0)
    effort = racks.effort()
    assert np.all(effort > 0) and effort[0] > effort[1]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(0.001, 0.1)), min_size=1, max_size=40),
       st.floats(0.01, 10.0), st.floats(0.0, 0.002))
def test_no_command_sequence_exceeds_travel_speed_or_acceleration(steps, accel, backlash):
    racks = RackSimulator(1, max_speed=0.05, travel=0.03, max_accel=accel, backlash=backlash)
    speed = 0.0
    for target, dt in steps:
        before = racks.drive[0]
        racks.command([target])
        racks.step(dt)
        new_speed = (racks.drive[0] - before) / dt
        assert abs(racks.drive[0]) <= 0.03 and abs(racks.position[0]) <= 0.03 + backlash
        assert abs(new_speed) <= 0.05 * (1 + 1e-9)
        # Speed changes by at most a dt, or drops to zero on arrival.
        assert abs(new_speed - speed) <= accel * dt * (1 + 1e-9) + 1e-12 or abs(racks.drive[0] - racks.target[0]) < 1e-15
        speed = racks.velocity[0]
