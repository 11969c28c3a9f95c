"""The supervised handover to the navigator: the relay, the pad's and the keyboard's rules (no rclpy)."""

import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, strategies as st

from catheter_msgs.msg import Supervision
from catheter_teleop.commands import ACTION_ESTOP, BendCommand, TipCommand
from catheter_teleop.gamepad import MODE_BEND, MODE_TIP, GamepadController
from catheter_teleop.handover import AUTONOMY, IDLE, OPERATOR, NavigatorRelay
from catheter_teleop.keyboard import (CLEAR_FAULT_KEY, ESTOP_KEY, HANDOVER_KEY, HELP, HOME_KEY, MOTION_KEYS,
                                     SPEED_DOWN_KEYS, SPEED_UP_KEYS, STOP_KEY)
from catheter_teleop.mapping import load_mapping, parse_mapping
from catheter_teleop.shaping import SpeedSteps
from tests.teleop.following import FOLLOW, FollowedKeyboard
from tests.teleop.test_gamepad import DEADMAN, ESTOP, FULL, LIMITS, LT, LX, MODE, RT, RX, Rig

CONFIG = Path(__file__).resolve().parents[2] / 'catheter_teleop' / 'config'
HANDOVER = 5  # RB
NAV = BendCommand((0.01, -0.02), (0.03, 0.0), 0.0)  # a navigator command (rad/s)
ZERO = BendCommand.zero(2)
RATE = math.radians(10.0)


def test_the_states_are_the_messages():
    assert (IDLE, OPERATOR, AUTONOMY) == (Supervision.IDLE, Supervision.OPERATOR, Supervision.AUTONOMY)


def test_the_handover_logic_needs_no_rclpy():
    # tests/packaging lists the pure modules file by file; this one is new: checked here, transitively
    code = ('import sys, catheter_teleop.handover, catheter_teleop.commands, catheter_teleop.gamepad, '
            'catheter_teleop.keyboard; sys.exit("rclpy" in sys.modules)')
    assert subprocess.run([sys.executable, '-c', code], timeout=60).returncode == 0


def test_both_shipped_mappings_have_a_handover_button_of_its_own():
    for name in ('xbox', 'generic_2stick'):
        mapping = load_mapping(CONFIG / f'{name}.yaml')
        assert mapping.button('handover') == HANDOVER
        used = [b for role, b in mapping.buttons.items() if role != 'handover']
        used += [p.button for p in (mapping.insertion_forward, mapping.insertion_back) if p and p.button is not None]
        assert HANDOVER not in used


# --- the relay -----------------------------------------------------------------

def relay(timeout=0.2, insertion=True):
    return NavigatorRelay(2, timeout, LIMITS, insertion)


def test_a_fresh_command_is_relayed_a_stale_or_missing_one_is_a_zero():
    r = relay()
    assert r.command(0.0) == ZERO  # never received
    assert r.accept(NAV.u_rates, NAV.v_rates, 0.0, 10.0) is None
    assert r.command(10.0) == NAV and r.command(10.2) == NAV
    assert r.command(10.21) == ZERO  # stale
    assert r.command(9.9) == ZERO  # from the future: the clock jumped back
    assert r.accept(NAV.u_rates, NAV.v_rates, 0.0, 10.3) is None
    assert r.command(10.35) == NAV


@pytest.mark.parametrize('u, v, insertion, reason', [
    ([math.nan, 0.0], [0.0, 0.0], 0.0, 'not finite'),
    ([0.0, 0.0], [math.inf, 0.0], 0.0, 'not finite'),
    ([0.0, 0.0], [0.0, 0.0], -math.inf, 'not finite'),
    ([0.01], [0.01], 0.0, '1 u_rate and 1 v_rate values for 2 segments'),
    ([0.01, 0.0, 0.0], [0.01, 0.0, 0.0], 0.0, 'for 2 segments'),
    ([0.01, 0.0], [0.01], 0.0, '2 u_rate and 1 v_rate'),
])
def test_bad_navigator_commands_are_refused_and_relay_a_zero(u, v, insertion, reason):
    r = relay()
    r.accept(NAV.u_rates, NAV.v_rates, 0.0, 1.0)
    assert reason in r.accept(u, v, insertion, 1.01)
    assert r.command(1.02) == ZERO  # not the good command before it either
    assert r.refused == 1 and not r.fresh(1.02)


def test_a_command_faster_than_the_teleops_maximum_is_scaled_down_whole():
    r = relay()
    r.accept([2 * RATE, 0.0], [0.0, RATE], 0.001, 0.0)
    command = r.command(0.0)
    assert command.u_rates == pytest.approx((RATE, 0.0)) and command.v_rates == pytest.approx((0.0, RATE / 2))
    assert command.insertion_rate == pytest.approx(0.0005)
    r.accept([0.0, 0.0], [0.0, 0.0], 0.004, 0.0)  # twice max_insertion_speed
    assert r.command(0.0).insertion_rate == pytest.approx(0.002)


def test_without_a_stage_the_navigators_insertion_is_dropped():
    r = relay(insertion=False)
    r.accept(NAV.u_rates, NAV.v_rates, 0.001, 0.0)
    assert r.command(0.0) == NAV


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=5, max_size=5))
def test_whatever_the_navigator_sends_the_relay_is_finite_and_within_the_limits(values):
    r = relay()
    r.accept(values[0:2], values[2:4], values[4], 0.0)
    command = r.command(0.0)
    for u, v in zip(command.u_rates, command.v_rates):
        assert math.isfinite(u) and math.isfinite(v) and math.hypot(u, v) <= LIMITS.max_bend_rate * (1 + 1e-9)
    assert abs(command.insertion_rate) <= LIMITS.max_insertion_speed * (1 + 1e-9)


# --- the pad ---------------------------------------------------------------------

class HandoverRig(Rig):
    """A Rig whose ticks pass the navigator's command (NAV unless told)."""

    def tick(self, state=FOLLOW, navigator=NAV):
        return super().tick(state, navigator)

    @property
    def state(self):
        return self.controller.supervision

    def handed_over(self, handover=True):
        """Deadman pressed (its zero in force), handover held, sticks at rest."""
        self.button(HANDOVER, handover)
        self.button(DEADMAN, True)
        self.engage_tick()
        return self


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_autonomy_relays_the_navigator_only_with_deadman_handover_and_sticks_at_rest(mode):
    rig = HandoverRig(mode=mode)
    rig.button(HANDOVER, True)  # no deadman: nothing
    assert rig.tick().commands == [] and rig.state == IDLE
    rig.button(DEADMAN, True)
    assert rig.tick().commands == [TipCommand() if mode == MODE_TIP else ZERO]  # arming
    assert rig.state == IDLE  # nothing moves yet
    out = rig.tick()
    # tip mode: the operator's tip stream ends on a zero before the relay takes bend_velocity
    assert out.commands == ([TipCommand(), NAV] if mode == MODE_TIP else [NAV])
    assert rig.state == AUTONOMY and 'handover: relaying' in out.notes[0]
    assert rig.tick().commands == [NAV]  # every tick, nothing on tip_velocity
    assert rig.tick(navigator=None).commands == [ZERO]  # nothing fresh: a zero


def test_no_autonomy_without_the_handover_button():
    rig = HandoverRig(mode=MODE_BEND).handed_over(handover=False)
    assert rig.tick().commands == [ZERO] and rig.state == IDLE  # the sticks' command at rest
    rig.axis(RX, FULL)
    assert rig.tick().commands == [BendCommand((0.0, pytest.approx(RATE)), (0.0, 0.0), 0.0)]
    assert rig.state == OPERATOR


def test_no_autonomy_with_a_mapping_without_a_handover_button():
    data = {'buttons': {'deadman': 4}, 'tip': {'x': {'axis': 0}, 'y': {'axis': 1}},
            'segments': [{'u': {'axis': 0}, 'v': {'axis': 1}}, {'u': {'axis': 3}, 'v': {'axis': 4}}]}
    rig = HandoverRig()
    rig.controller = GamepadController(parse_mapping(data), LIMITS, SpeedSteps([1.0], 0), MODE_BEND)
    rig.handed_over()
    assert rig.tick().commands == [ZERO] and rig.state == IDLE


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_releasing_the_handover_button_stops_the_relay_with_a_zero_at_once(mode):
    rig = HandoverRig(mode=mode).handed_over()
    assert rig.tick().commands[-1] == NAV
    rig.button(HANDOVER, False)
    out = rig.tick()
    # the relay's stream ends on a zero; the operator's (sticks at rest) goes on
    assert out.commands == ([ZERO, TipCommand()] if mode == MODE_TIP else [ZERO])
    assert rig.state == IDLE and 'handover button released' in out.notes[0]
    assert rig.controller.engaged  # the deadman is still held: the sticks work without a new press
    rig.button(HANDOVER, True)
    assert rig.tick().commands[-1] == NAV and rig.state == AUTONOMY


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_releasing_the_deadman_stops_the_relay_with_one_zero_then_silence(mode):
    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    rig.button(DEADMAN, False)
    out = rig.tick()
    assert out.commands == [ZERO]  # on bend_velocity, where the relay was, in either mode
    assert rig.state == IDLE and 'disengaged: deadman released' in out.notes
    assert rig.tick().commands == [] and rig.state == IDLE
    rig.button(DEADMAN, True)  # a fresh press arms again before the relay
    assert rig.tick().commands == [TipCommand() if mode == MODE_TIP else ZERO]
    assert rig.tick().commands[-1] == NAV


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_stick_motion_takes_over_on_that_very_tick_and_rest_hands_back(mode):
    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    rig.axis(LX, FULL)  # stick right
    out = rig.tick()
    if mode == MODE_TIP:
        assert out.commands == [ZERO, TipCommand(pytest.approx(0.005), 0.0, 0.0)]
    else:
        assert out.commands == [BendCommand((pytest.approx(RATE), 0.0), (0.0, 0.0), 0.0)]
    assert rig.state == OPERATOR and 'the operator took over' in out.notes[0]
    assert rig.tick().commands[-1] != NAV and rig.state == OPERATOR
    rig.axis(LX, 0)  # back at rest, the button still held: the navigator again
    assert rig.tick().commands[-1] == NAV and rig.state == AUTONOMY


def test_any_stick_or_a_pedal_takes_over_even_one_the_mode_does_not_use():
    for axis, value in ((RX, FULL), (RT, FULL), (LT, FULL)):  # right stick in tip mode; the triggers
        rig = HandoverRig(mode=MODE_TIP).handed_over()
        rig.tick()
        rig.axis(axis, value)
        assert rig.tick().commands[-1] != NAV and rig.state == OPERATOR, axis
        rig.axis(axis, -FULL if axis in (LT, RT) else 0)
        assert rig.tick().commands[-1] == NAV


def test_a_stick_inside_its_deadzone_does_not_take_over():
    rig = HandoverRig().handed_over()
    rig.axis(LX, 2000)  # about 6 %, inside the 12 % deadzone
    assert rig.tick().commands[-1] == NAV and rig.state == AUTONOMY


def test_moving_sticks_at_the_press_are_the_operator_even_while_arming():
    rig = HandoverRig(mode=MODE_BEND, timeout_ticks=2)
    rig.button(HANDOVER, True)
    rig.axis(LX, FULL)
    rig.button(DEADMAN, True)
    assert rig.tick().commands == [ZERO] and rig.state == OPERATOR


def test_the_press_zeros_come_before_the_relay_until_catheter_state_shows_one_in_force():
    rig = HandoverRig(mode=MODE_BEND, timeout_ticks=2)
    rig.button(HANDOVER, True)
    rig.button(DEADMAN, True)
    assert [rig.tick(s).commands for s in (FOLLOW, None, None, None, FOLLOW)] == [[ZERO]] * 4 + [[NAV]]


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_estop_mode_switch_and_a_lost_pad_end_the_relay_on_bend_velocity(mode):
    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    rig.button(ESTOP, True)
    out = rig.tick()
    assert out.commands == [ZERO] and out.actions == [ACTION_ESTOP] and rig.state == IDLE
    assert rig.tick().commands == []

    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    rig.button(MODE, True)
    assert rig.tick().commands == [ZERO] and rig.state == IDLE

    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    assert rig.lose().commands == [ZERO] and rig.state == IDLE

    rig = HandoverRig(mode=mode).handed_over()
    rig.tick()
    assert rig.controller.disengage('bad Joy message').commands == [ZERO] and rig.state == IDLE


def test_a_navigator_command_of_the_wrong_length_is_never_relayed():
    rig = HandoverRig(mode=MODE_BEND).handed_over()
    assert rig.tick(navigator=BendCommand((0.1,), (0.1,), 0.0)).commands == [ZERO]


@given(st.lists(st.tuples(st.booleans(), st.booleans(), st.sampled_from([0, 2000, FULL // 2, -FULL])),
                min_size=1, max_size=30))
def test_the_navigator_moves_only_with_deadman_handover_and_sticks_at_rest(steps):
    rig = HandoverRig(mode=MODE_BEND)
    for deadman, handover, stick in steps:
        rig.button(DEADMAN, deadman)
        rig.button(HANDOVER, handover)
        rig.axis(LX, stick)
        out = rig.tick()
        relayed = NAV in out.commands
        assert relayed == (rig.state == AUTONOMY)
        if relayed:
            assert deadman and handover and abs(stick) <= 0.12 * FULL and rig.controller.engaged
            assert not any(isinstance(c, TipCommand) for c in out.commands)
        if rig.state == OPERATOR:
            assert rig.controller.engaged and abs(stick) > 0.12 * FULL


# --- the keyboard -------------------------------------------------------------------

@pytest.fixture
def keys():
    return FollowedKeyboard(2, LIMITS, SpeedSteps([0.5, 1.0], 1), key_timeout=0.6, repeat_timeout=0.15)


def hold(keys, until, start=0.0, period=0.03):
    """The handover key autorepeating from ``start`` to ``until``, ticking after each."""
    t = start
    outs = []
    while t <= until + 1e-9:
        keys.on_key(HANDOVER_KEY, t)
        outs.append(keys.tick(t, navigator=NAV))
        t += period
    return outs


def test_the_handover_key_is_free_and_listed():
    assert HANDOVER_KEY not in MOTION_KEYS
    assert HANDOVER_KEY not in (STOP_KEY, ESTOP_KEY, CLEAR_FAULT_KEY, HOME_KEY, *SPEED_UP_KEYS, *SPEED_DOWN_KEYS)
    assert 'n (hold)' in HELP and 'navigator' in HELP


def test_keyboard_handover_relays_while_the_key_repeats_and_stops_with_a_zero(keys):
    assert keys.on_key(HANDOVER_KEY, 0.0).commands == [ZERO]  # a zero at once, as a first motion key
    assert keys.tick(0.0, navigator=NAV).commands == [ZERO] and keys.supervision == IDLE  # arming
    out = keys.tick(0.02, navigator=NAV)
    assert out.commands == [NAV] and keys.supervision == AUTONOMY
    assert keys.tick(0.04, navigator=None).commands == [ZERO]  # nothing fresh: a zero
    assert keys.tick(0.59, navigator=NAV).commands == [NAV]  # the first press holds for key_timeout
    for t in (0.5, 0.55):  # the terminal's autorepeat
        keys.on_key(HANDOVER_KEY, t)
    assert keys.tick(0.69, navigator=NAV).commands == [NAV]
    out = keys.tick(0.71, navigator=NAV)  # 0.15 s after the last repeat: released
    assert out.commands == [ZERO] and keys.supervision == IDLE
    assert keys.tick(0.8, navigator=NAV).commands == []


def test_keyboard_a_motion_key_takes_over_at_once_and_the_relay_resumes_after_it(keys):
    hold(keys, 0.3)
    assert keys.supervision == AUTONOMY
    out = keys.on_key('i', 0.31)  # segment 2 +v: on bend_velocity too, so no zero first
    assert out.commands == [] and 'the operator took over' in out.notes[0]
    assert keys.tick(0.31, navigator=NAV).commands == [BendCommand((0.0, 0.0), (0.0, pytest.approx(RATE)), 0.0)]
    assert keys.supervision == OPERATOR
    keys.on_key(HANDOVER_KEY, 0.5)  # the handover key again (held and repeating), motion still live
    keys.on_key(HANDOVER_KEY, 0.85)
    assert keys.tick(0.9, navigator=NAV).commands[-1] != NAV and keys.supervision == OPERATOR
    assert keys.tick(0.92, navigator=NAV).commands == [NAV] and keys.supervision == AUTONOMY  # 'i' expired


def test_keyboard_a_tip_key_ends_the_relay_on_a_zero_first(keys):
    hold(keys, 0.3)
    assert keys.on_key('w', 0.31).commands == [ZERO]
    assert keys.tick(0.31, navigator=NAV).commands == [TipCommand(0.0, 0.005, 0.0)]
    assert keys.supervision == OPERATOR
    hold(keys, 1.2, start=0.5)  # 'w' expires at 0.91 with the handover key repeating: the relay again
    assert keys.supervision == AUTONOMY
    keys.on_key('w', 1.3)
    keys.tick(1.3, navigator=NAV)
    out = keys.tick(1.95, navigator=NAV)  # both expired: one zero on the topic in use
    assert out.commands == [TipCommand()] and keys.supervision == IDLE


def test_keyboard_the_tick_a_tip_key_expires_under_a_held_handover_key(keys):
    keys.on_key('w', 0.0)
    keys.tick(0.0)
    keys.on_key(HANDOVER_KEY, 0.5)
    out = keys.tick(0.6, navigator=NAV)
    assert out.commands == [TipCommand(), NAV] and keys.supervision == AUTONOMY


@pytest.mark.parametrize('key, actions', [('x', []), (' ', [ACTION_ESTOP]), ('0', ['home'])])
def test_keyboard_stop_keys_end_the_handover(keys, key, actions):
    hold(keys, 0.2)
    out = keys.on_key(key, 0.25)
    assert out.commands == [ZERO] and out.actions == actions and keys.supervision == IDLE
    assert keys.tick(0.26, navigator=NAV).commands == []


def test_keyboard_stop_while_handed_over(keys):
    hold(keys, 0.2)
    assert keys.stop().commands == [ZERO] and keys.supervision == IDLE and not keys.moving


def test_keyboard_relays_nothing_of_the_wrong_length(keys):
    keys.on_key(HANDOVER_KEY, 0.0)
    keys.tick(0.0)
    assert keys.tick(0.02, navigator=BendCommand((0.1,), (0.1,), 0.0)).commands == [ZERO]
