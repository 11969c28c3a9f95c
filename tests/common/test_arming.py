"""catheter_common.arming and .stamps: a press read off catheter_state. No ROS."""

from types import SimpleNamespace

import pytest
from hypothesis import given, settings, strategies as st

from catheter_common.arming import (PRESS_AGAIN_NOTE, REARM_AFTER, REARM_NOTE, Press, press_lost,
                                    zero_in_force)
from catheter_common.names import MODE_BEND, MODE_HOLD, MODE_HOMING, MODE_TIP, MODE_WAITING
from catheter_common.stamps import stamp_seconds

TIMEOUT = 0.2


def _state(mode, seconds):
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return SimpleNamespace(mode=mode, header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)))


def test_a_stamp_in_seconds():
    assert stamp_seconds(SimpleNamespace(sec=12, nanosec=500_000_000)) == 12.5


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_a_zero_is_in_force_in_a_following_mode_a_command_timeout_after_the_press(mode):
    assert zero_in_force(_state(mode, 100.2), 100.0, TIMEOUT)
    assert not zero_in_force(_state(mode, 100.1), 100.0, TIMEOUT)   # may follow an older command


@pytest.mark.parametrize('mode', [MODE_WAITING, MODE_HOLD, MODE_HOMING])
def test_no_zero_is_in_force_while_kinematics_node_does_not_follow(mode):
    assert not zero_in_force(_state(mode, 200.0), 100.0, TIMEOUT)
    assert not zero_in_force(None, 100.0, TIMEOUT)


def test_a_press_is_lost_when_kinematics_node_holds_later():
    assert press_lost(_state(MODE_HOLD, 100.3), 100.0, TIMEOUT)
    assert not press_lost(_state(MODE_HOLD, 100.1), 100.0, TIMEOUT)
    assert not press_lost(_state(MODE_BEND, 105.0), 100.0, TIMEOUT)
    assert not press_lost(None, 100.0, TIMEOUT)


# --- Press: the rule as a client runs it, tick by tick (times in s) ---

def _ticks(press, states, start=10.0, period=0.02, moving=True):
    """zero_due at each tick of ``states`` (None, or a mode stamped at the tick)."""
    due = []
    for index, mode in enumerate(states):
        now = start + index * period
        due.append(press.zero_due(None if mode is None else _state(mode, now), now, moving))
    return due


def test_a_press_sends_zeros_until_catheter_state_shows_one_in_force():
    press = Press(TIMEOUT)
    assert not press.zero_due(_state(MODE_BEND, 10.0), 10.0)     # nothing before a press
    press.start()
    # a kinematics_node that follows at once: in force a command timeout after the first zero
    due = _ticks(press, [MODE_BEND] * 14)
    assert due == [True] * 10 + [False] * 4
    assert press.armed and not press.pressing and press.pressed_at == 10.0
    press.stop()
    assert not press.zero_due(_state(MODE_BEND, 20.0), 20.0) and press.pressed_at is None


def test_without_catheter_state_nothing_moves():
    press = Press(TIMEOUT)
    press.start()
    assert all(_ticks(press, [None] * 200))
    assert press.pressing


def test_a_state_stamped_before_the_press_in_force_does_not_count():
    press = Press(TIMEOUT)
    press.start()
    old = _state(MODE_BEND, 9.95)   # an older command in force (a release zero, another client)
    assert all(press.zero_due(old, 10.0 + 0.02 * i) for i in range(30))


def test_kinematics_node_holding_in_motion_presses_again_after_rearm_after_once():
    press = Press(TIMEOUT)
    press.start()
    _ticks(press, [MODE_BEND] * 11)
    assert press.armed
    held, notes = [], []
    for i in range(30):   # a command timeout on a starved machine: kinematics_node holds
        now = 10.22 + 0.02 * i
        held.append(press.zero_due(_state(MODE_HOLD, now), now))
        notes.append(press.note)
    first = held.index(True)
    assert 0.02 * first >= REARM_AFTER > 0.02 * (first - 1)
    assert all(held[first:])                       # the zeros of a fresh press
    assert notes.count(REARM_NOTE) == 1 and notes[first] == REARM_NOTE
    assert press.rearms == 1 and press.pressing and press.pressed_at == pytest.approx(10.22 + 0.02 * first)


def test_holding_while_at_rest_is_no_loss():
    press = Press(TIMEOUT)
    press.start()
    _ticks(press, [MODE_BEND] * 11)
    assert not any(press.zero_due(_state(MODE_HOLD, 11.0 + 0.02 * i), 11.0 + 0.02 * i, moving=False)
                   for i in range(50))
    assert press.note is None and press.rearms == 0


def test_a_teleop_press_never_presses_again_by_itself():
    press = Press(TIMEOUT, rearm=False)
    press.start()
    _ticks(press, [MODE_BEND] * 11)
    notes, due = [], []
    for i in range(50):
        due.append(press.zero_due(_state(MODE_HOLD, 11.0 + 0.02 * i), 11.0 + 0.02 * i))
        notes.append(press.note)
    assert not any(due) and press.lost
    assert notes.count(PRESS_AGAIN_NOTE) == 1 and notes.count(None) == 49
    press.start()                                   # the operator's fresh press
    assert not press.lost and press.zero_due(_state(MODE_HOLD, 12.0), 12.0)


def test_a_command_timeout_must_be_positive():
    with pytest.raises(ValueError, match='command_timeout'):
        Press(0.0)


# a catheter_state at a tick: none, or a mode with a lag (s) behind the tick
STATES = st.one_of(st.none(), st.tuples(st.sampled_from([MODE_BEND, MODE_TIP, MODE_HOLD, MODE_WAITING]),
                                         st.floats(0.0, 0.5)))


@settings(max_examples=300, deadline=None)
@given(st.lists(STATES, max_size=80), st.booleans(), st.floats(0.05, 1.0))
def test_motion_only_after_a_state_shows_a_zero_of_the_press_in_force(states, rearm, timeout):
    """Whatever catheter_state says, the first motion of a press (and of each re-arm) follows a
    state in a following mode stamped a command timeout after that press's first zero."""
    press = Press(timeout, rearm=rearm)
    press.start()
    pressed_at, seen = None, None   # the press's first zero; the newest state that shows it in force
    for index, sample in enumerate(states):
        now = 10.0 + 0.02 * index
        state = None if sample is None else _state(sample[0], now - sample[1])
        if press.zero_due(state, now):
            if pressed_at is None or press.pressed_at != pressed_at:
                pressed_at, seen = press.pressed_at, None
            continue
        if seen is None:
            assert pressed_at is not None, 'motion before the first zero'
            assert zero_in_force(state, pressed_at, timeout)
            seen = state
