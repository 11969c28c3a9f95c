"""Keyboard teleop logic: key decoding, motion timeouts, speed steps, e-stop, home."""

import math

import pytest

from catheter_teleop.commands import ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, BendCommand, Limits, TipCommand
from catheter_teleop.keyboard import HELP, KeyboardController, KeyDecoder
from catheter_teleop.shaping import SpeedSteps
from tests.teleop.following import FollowedKeyboard, catheter_state

LIMITS = Limits(max_tip_speed=0.005, max_bend_rate=math.radians(10.0), max_insertion_speed=0.002)
RATE = math.radians(10.0)


@pytest.fixture
def keys():
    return FollowedKeyboard(2, LIMITS, SpeedSteps([0.5, 1.0], 1), key_timeout=0.6, repeat_timeout=0.15)


def test_decoder_keeps_plain_keys_and_arrows_and_drops_other_escapes():
    decoder = KeyDecoder()
    assert decoder.feed(b'wa \x1b[A\x1b[D') == ['w', 'a', ' ', 'up', 'left']
    assert decoder.feed(b'\x1b[18~i') == ['i']  # F7: its digits are not keys
    assert decoder.feed(b'\x1b') == [] and decoder.feed(b'[B') == ['down']  # split across reads
    assert decoder.feed(b'\x1bOPk') == ['k']  # F1 (SS3)
    assert decoder.feed(b'\x1bx') == []  # Alt-x
    assert decoder.feed(b'\x1b[' + b'1' * 40 + b'w')[-1:] == ['w']  # a runaway sequence is bounded


def test_a_tap_moves_for_the_key_timeout_then_one_zero(keys):
    assert keys.on_key('w', 0.0).commands == [TipCommand()]  # a zero first: it re-arms kinematics_node
    assert keys.tick(0.0).commands == [TipCommand()]  # ... and zeros until catheter_state shows one in force
    assert keys.tick(0.1).commands == [TipCommand(0.0, 0.005, 0.0)]
    assert keys.tick(0.59).commands == [TipCommand(0.0, 0.005, 0.0)]
    assert keys.tick(0.6).commands == [TipCommand()]
    assert keys.tick(0.7).commands == []


def test_the_first_key_sends_zeros_until_catheter_state_shows_one_in_force_then_moves():
    keys = FollowedKeyboard(2, LIMITS, SpeedSteps([0.5, 1.0], 1), command_timeout=0.06)
    assert keys.on_key('w', 0.0).commands == [TipCommand()]
    assert [keys.tick(t).commands for t in (0.02, 0.04, 0.06)] == [[TipCommand()]] * 3
    assert keys.tick(0.08).commands == [TipCommand(0.0, 0.005, 0.0)]
    assert keys.on_key('x', 0.1).commands == [TipCommand()]   # stopped: the next key arms again
    keys.on_key('w', 0.2)
    assert keys.tick(0.22).commands == [TipCommand()]


def test_the_first_key_keeps_sending_zeros_until_kinematics_node_follows(keys):
    # no catheter_state, one in hold, then one following the press: only the last arms
    assert keys.on_key('w', 0.0).commands == [TipCommand()]
    assert [keys.tick(t, None).commands for t in (0.02, 0.04, 0.06)] == [[TipCommand()]] * 3
    assert keys.tick(0.08, catheter_state('hold', 0.08)).commands == [TipCommand()]
    assert keys.tick(0.1).commands == [TipCommand(0.0, 0.005, 0.0)]


def test_the_node_clock_stamps_the_press_not_the_key_clock():
    keys = FollowedKeyboard(2, LIMITS, SpeedSteps([0.5, 1.0], 1), command_timeout=0.2)
    keys.on_key('w', 0.0)
    assert keys.tick(0.0, catheter_state('bend', 100.0), clock=100.0).commands == [TipCommand()]
    assert keys.tick(0.1, catheter_state('bend', 100.1), clock=100.1).commands == [TipCommand()]
    assert keys.tick(0.2, catheter_state('bend', 100.2), clock=100.2).commands == [TipCommand(0.0, 0.005, 0.0)]


def test_autorepeat_keeps_moving_and_stops_soon_after_release(keys):
    keys.on_key('d', 0.0)
    keys.tick(0.0)
    for t in (0.5, 0.53, 0.56, 0.59):  # autorepeat after the terminal's delay
        keys.on_key('d', t)
    assert keys.tick(0.7).commands == [TipCommand(0.005, 0.0, 0.0)]
    assert keys.tick(0.74).commands == [TipCommand()]  # 0.15 s after the last repeat


def test_segment_and_insertion_keys(keys):
    keys.on_key('t', 0.0)
    assert keys.tick(0.0).commands == [BendCommand.zero(2)]  # the press's zero
    assert keys.tick(0.02).commands == [BendCommand((0.0, 0.0), (pytest.approx(RATE), 0.0), 0.0)]
    keys.on_key('l', 0.1)
    assert keys.tick(0.1).commands == [BendCommand((0.0, pytest.approx(RATE)), (0.0, 0.0), 0.0)]
    keys.on_key('v', 0.2)
    assert keys.tick(0.2).commands == [BendCommand((0.0, 0.0), (0.0, 0.0), -0.002)]


def test_switching_topic_stops_the_old_stream_first(keys):
    keys.on_key('w', 0.0)
    out = keys.on_key('i', 0.1)
    assert out.commands == [TipCommand()]
    assert isinstance(keys.tick(0.1).commands[0], BendCommand)


def test_estop_stop_and_home_stop_at_once(keys):
    for key, actions in ((' ', [ACTION_ESTOP]), ('x', []), ('0', [ACTION_HOME])):
        keys.on_key('w', 0.0)
        out = keys.on_key(key, 0.1)
        assert out.commands == [TipCommand()] and out.actions == actions
        assert keys.tick(0.2).commands == []
    assert keys.on_key('c', 0.0).actions == [ACTION_CLEAR_FAULT]
    keys.on_key('i', 0.0)
    assert keys.stop().commands == [BendCommand.zero(2)] and keys.stop().commands == []


def test_speed_steps_apply_to_the_live_motion(keys):
    keys.on_key('a', 0.0)
    keys.tick(0.0)
    assert 'speed scale 0.5' in keys.on_key('-', 0.1).notes
    assert keys.tick(0.2).commands == [TipCommand(-0.0025, 0.0, 0.0)]
    keys.on_key('=', 0.3)
    assert keys.tick(0.3).commands == [TipCommand(-0.005, 0.0, 0.0)]


def test_unknown_keys_and_missing_segments_do_nothing():
    keys = KeyboardController(1, LIMITS, SpeedSteps([1.0], 0))
    for key in ('Q', '\x03', 'A', '9', 'é'):
        assert keys.on_key(key, 0.0).commands == []
    out = keys.on_key('i', 0.0)  # segment 2 of a 1-segment catheter
    assert 'no segment 2' in out.notes[0] and keys.tick(0.0).commands == []


def test_help_lists_the_keys():
    assert 'e-stop' in HELP and 'segment 2' in HELP


def test_bad_timeouts():
    with pytest.raises(ValueError, match='repeat_timeout'):
        KeyboardController(2, LIMITS, SpeedSteps([1.0], 0), repeat_timeout=0.0)


def test_insertion_keys_do_nothing_without_a_stage():
    keys = KeyboardController(2, LIMITS, SpeedSteps([1.0], 0), insertion=False)
    out = keys.on_key('r', 0.0)
    assert 'no insertion stage' in out.notes[0] and keys.tick(0.0).commands == []
