"""The insertion stage axis: travel, speed and following limits never crossed."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from catheter_kinematics.insertion import InsertionAxis, InsertionLimits

LIMITS = InsertionLimits(lower=-0.05, upper=0.2, speed=0.01, following_window=0.002)


def test_integrates_the_rate_and_stops_at_the_travel():
    axis = InsertionAxis(LIMITS, 0.0)
    assert axis.step(0.005, 0.1) == []
    assert axis.position == pytest.approx(0.0005)
    axis.position = 0.1995
    assert axis.step(0.01, 0.1) == ['insertion.travel']
    assert axis.position == pytest.approx(0.2)
    assert axis.step(-0.005, 0.1) == [] and axis.position < 0.2   # can move away from the limit


def test_speed_and_following_window():
    axis = InsertionAxis(LIMITS, 0.0)
    assert axis.step(1.0, 0.1) == ['insertion.speed']
    assert axis.position == pytest.approx(0.001)
    for _ in range(10):  # the stage is stuck at 0: the command leads it by at most the window
        axis.step(0.01, 0.1, measured=0.0)
    assert axis.position == pytest.approx(0.002)
    axis.step(-0.01, 0.1, measured=0.0)
    assert axis.position == pytest.approx(0.001)


@pytest.mark.parametrize('bad, match', [
    (dict(lower=0.1, upper=0.0, speed=0.01, following_window=0.001), 'insertion_limits'),
    (dict(lower=0.0, upper=0.1, speed=0.0, following_window=0.001), 'insertion_max_speed'),
    (dict(lower=0.0, upper=0.1, speed=0.01, following_window=0.0), 'following_window'),
])
def test_bad_limits_are_refused_naming_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        InsertionLimits(**bad)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.0, 1.0),
                          st.one_of(st.none(), st.floats(-0.1, 0.3))), max_size=40))
def test_no_rate_sequence_leaves_the_travel_or_exceeds_the_speed(steps):
    axis = InsertionAxis(LIMITS, 0.0)
    for rate, dt, measured in steps:
        before = axis.position
        axis.step(rate, dt, measured)
        assert LIMITS.lower <= axis.position <= LIMITS.upper and math.isfinite(axis.position)
        assert abs(axis.position - before) <= LIMITS.speed * dt + 1e-15
