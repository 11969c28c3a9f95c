"""The gamepad state machine, fed through PadState as the node feeds it."""

import math
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from catheter_teleop.js_event import JsEvent
from catheter_teleop.mapping import load_mapping
from catheter_teleop.pad import BadJoy, PadState
from catheter_teleop.shaping import SpeedSteps
from catheter_common.arming import PRESS_AGAIN_NOTE
from catheter_common.names import MODE_HOLD
from catheter_teleop.commands import ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, BendCommand, Limits, TipCommand
from catheter_teleop.gamepad import MODE_BEND, MODE_TIP, GamepadController
from tests.teleop.following import FOLLOW, catheter_state

XBOX = load_mapping(Path(__file__).resolve().parents[2] / 'catheter_teleop' / 'config' / 'xbox.yaml')
LIMITS = Limits(max_tip_speed=0.005, max_bend_rate=math.radians(10.0), max_insertion_speed=0.002)
DEADMAN, MODE, ESTOP, CLEAR, HOME, FASTER, SLOWER = 4, 6, 1, 2, 7, 3, 0
LX, LY, LT, RX, RY, RT = 0, 1, 2, 3, 4, 5
FULL = 32767


class Rig:
    """A controller and a pad, stepped tick by tick with device events.

    Its clock counts ticks (one tick: 1 s) and kinematics_node follows at once unless a tick
    says otherwise: a press moves ``timeout_ticks`` ticks after its first zero.
    """

    def __init__(self, mode=MODE_TIP, steps=(0.5, 1.0), initial_step=1, timeout_ticks=1):
        self.pad = PadState()
        self.controller = GamepadController(XBOX, LIMITS, SpeedSteps(steps, initial_step), mode,
                                            float(timeout_ticks))
        self.connected = True
        self.now = 0
        # The kernel's initial state: triggers at rest, everything else centred.
        self.events([JsEvent(0, -FULL if n in (LT, RT) else 0, True, n, True) for n in range(8)]
                    + [JsEvent(0, 0, False, n, True) for n in range(11)])
        assert self.tick().commands == []

    def events(self, events):
        for event in events:
            self.pad.apply_event(event)

    def button(self, number, down):
        self.pad.apply_event(JsEvent(0, int(down), False, number))

    def axis(self, number, raw):
        self.pad.apply_event(JsEvent(0, raw, True, number))

    def tick(self, state=FOLLOW, navigator=None):
        """One tick; ``state``: kinematics_node's catheter_state (FOLLOW: following, stamped now)."""
        self.now += 1
        if state is FOLLOW:
            state = catheter_state(MODE_BEND, self.now)
        return self.controller.step(self.pad.take(), self.connected, state, float(self.now), navigator)

    def engage_tick(self):
        """The tick of a deadman press: one zero alone (it re-arms kinematics_node; in force at the next)."""
        out = self.tick()
        assert out.commands == [TipCommand() if self.controller.mode == MODE_TIP else BendCommand.zero(2)]
        assert self.controller.engaged
        return out

    def lose(self):
        self.connected = False
        out = self.tick()
        self.pad.reset()
        return out


def test_nothing_moves_without_the_deadman():
    rig = Rig()
    rig.axis(LX, -FULL)
    assert rig.tick().commands == []
    rig.button(DEADMAN, True)
    rig.engage_tick()
    out = rig.tick()
    assert out.commands == [TipCommand(x=pytest.approx(-0.005), y=0.0, z=0.0)]  # stick left: -x
    assert rig.controller.engaged


def test_a_press_sends_zeros_until_catheter_state_shows_one_in_force_then_the_sticks():
    rig = Rig(timeout_ticks=3)
    rig.axis(LX, -FULL)
    rig.button(DEADMAN, True)
    assert [rig.tick().commands for _ in range(3)] == [[TipCommand()]] * 3
    assert rig.tick().commands == [TipCommand(x=pytest.approx(-0.005), y=0.0, z=0.0)]
    rig.button(DEADMAN, False)
    assert rig.tick().commands == [TipCommand()]
    rig.button(DEADMAN, True)                     # released while arming: the next press arms anew
    rig.tick()
    rig.button(DEADMAN, False)
    assert rig.tick().commands == [TipCommand()]
    rig.button(DEADMAN, True)
    assert [rig.tick().commands for _ in range(3)] == [[TipCommand()]] * 3


MOVING = [TipCommand(x=pytest.approx(-0.005), y=0.0, z=0.0)]


def test_without_catheter_state_nothing_moves():
    rig = Rig(timeout_ticks=2)
    rig.axis(LX, -FULL)
    rig.button(DEADMAN, True)
    assert [rig.tick(None).commands for _ in range(50)] == [[TipCommand()]] * 50
    assert rig.controller.arming.pressing
    assert rig.tick().commands == MOVING         # kinematics_node appears, following one of the zeros


def test_a_state_from_before_the_press_or_not_following_does_not_arm():
    # an acknowledged zero is not a zero taken: only catheter_state says so
    rig = Rig(timeout_ticks=2)
    rig.axis(LX, -FULL)
    rig.button(DEADMAN, True)
    stale = catheter_state(MODE_BEND, 0.5)       # an older command in force
    assert [rig.tick(stale).commands for _ in range(5)] == [[TipCommand()]] * 5
    assert [rig.tick(catheter_state(MODE_HOLD, rig.now + 1)).commands for _ in range(5)] == [[TipCommand()]] * 5
    assert rig.tick().commands == MOVING


def test_kinematics_node_holding_after_the_press_needs_a_fresh_press():
    rig = Rig()
    rig.axis(LX, -FULL)
    rig.button(DEADMAN, True)
    rig.engage_tick()
    assert rig.tick().commands == MOVING
    notes = []
    for _ in range(5):    # a command timeout (a cut link): the teleop never presses again by itself
        out = rig.tick(catheter_state(MODE_HOLD, rig.now + 1))
        assert out.commands == MOVING
        notes += out.notes
    assert notes == [PRESS_AGAIN_NOTE]
    rig.button(DEADMAN, False)
    rig.tick()
    rig.button(DEADMAN, True)
    rig.engage_tick()
    assert rig.tick().commands == MOVING


@given(st.lists(st.sampled_from(['follow', 'none', 'hold', 'stale']), max_size=40), st.integers(1, 6))
def test_motion_only_once_catheter_state_shows_a_zero_of_the_press_in_force(states, ticks):
    rig = Rig(timeout_ticks=ticks)
    rig.axis(LX, -FULL)
    rig.button(DEADMAN, True)
    pressed = rig.now + 1
    for name in states + ['follow'] * (ticks + 1):
        state = {'follow': FOLLOW, 'none': None, 'hold': catheter_state(MODE_HOLD, rig.now + 1),
                 'stale': catheter_state(MODE_BEND, pressed - 1)}[name]
        if rig.tick(state).commands != [TipCommand()]:
            assert name == 'follow' and rig.now >= pressed + ticks
            return
    pytest.fail('never moved')


def test_a_command_timeout_must_be_positive():
    with pytest.raises(ValueError, match='command_timeout'):
        GamepadController(XBOX, LIMITS, SpeedSteps([1.0], 0), command_timeout=0.0)


def test_tip_mode_maps_the_left_stick_to_the_tip_frame():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)  # stick right: Joy -1, scale -1 -> +x
    rig.engage_tick()
    (command,) = rig.tick().commands
    assert command == TipCommand(pytest.approx(0.005), 0.0, 0.0)
    rig.axis(LX, 0)
    rig.axis(LY, -FULL // 2)  # half up
    (command,) = rig.tick().commands
    half = (0.5 - XBOX.deadzone) / (1 - XBOX.deadzone) * 0.005
    assert command == TipCommand(0.0, pytest.approx(half, rel=1e-3), 0.0)


def test_segment_mode_one_stick_per_segment():
    rig = Rig(mode=MODE_BEND)
    rig.button(DEADMAN, True)
    rig.axis(LY, -FULL)  # left up: segment 1 +v
    rig.axis(RX, FULL)  # right stick right: segment 2 +u
    rig.engage_tick()
    (command,) = rig.tick().commands
    rate = math.radians(10.0)
    assert command == BendCommand((0.0, pytest.approx(rate)), (pytest.approx(rate), 0.0), 0.0)


def test_deadzone_gives_zero_commands_but_keeps_the_stream_alive():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, 2000)  # about 6 %, inside the 12 % deadzone
    assert rig.tick().commands == [TipCommand()]
    assert rig.tick().commands == [TipCommand()]


def test_release_gives_one_zero_then_silence():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)
    rig.engage_tick()
    assert rig.tick().commands[0].x > 0
    rig.button(DEADMAN, False)
    out = rig.tick()
    assert out.commands == [TipCommand()]
    assert 'disengaged: deadman released' in out.notes
    assert rig.tick().commands == []


def test_a_deadman_held_through_a_reconnect_does_not_resume():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)
    rig.tick()
    assert rig.lose().commands == [TipCommand()]
    assert rig.lose().commands == []
    rig.connected = True
    # The pad comes back with the deadman still held and the stick pushed.
    rig.events([JsEvent(0, FULL if n == LX else 0, True, n, True) for n in range(8)]
               + [JsEvent(0, int(n == DEADMAN), False, n, True) for n in range(11)])
    for _ in range(3):
        assert rig.tick().commands == []
    rig.button(DEADMAN, False)
    assert rig.tick().commands == []
    rig.button(DEADMAN, True)
    rig.engage_tick()
    assert rig.tick().commands[0].x > 0


def test_estop_counts_even_in_the_tick_the_pad_is_lost():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.tick()
    rig.button(ESTOP, True)
    out = rig.lose()
    assert out.actions == [ACTION_ESTOP]
    assert out.commands == [TipCommand()]


def test_buttons_act_once_per_press():
    rig = Rig()
    rig.button(CLEAR, True)
    assert rig.tick().actions == [ACTION_CLEAR_FAULT]
    assert rig.tick().actions == []  # held: no repeat
    rig.button(CLEAR, False)
    rig.button(CLEAR, True)  # a second press between two ticks
    assert rig.tick().actions == [ACTION_CLEAR_FAULT]
    rig.button(HOME, True)
    rig.button(HOME, False)  # a tap shorter than a tick is not lost
    assert rig.tick().actions == [ACTION_HOME]


def test_estop_and_home_disengage_and_need_a_fresh_deadman_press():
    for button, action in ((ESTOP, ACTION_ESTOP), (HOME, ACTION_HOME)):
        rig = Rig()
        rig.button(DEADMAN, True)
        rig.tick()
        rig.button(button, True)
        out = rig.tick()
        assert out.actions == [action] and out.commands == [TipCommand()]
        assert rig.tick().commands == []
        rig.button(DEADMAN, False)
        rig.button(DEADMAN, True)
        assert rig.tick().commands == [TipCommand()]


def test_mode_switch_stops_the_old_stream_and_needs_a_fresh_press():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)
    rig.engage_tick()
    rig.button(MODE, True)
    out = rig.tick()
    assert out.commands == [TipCommand()]
    assert rig.controller.mode == MODE_BEND
    assert rig.tick().commands == []
    rig.button(DEADMAN, False)
    rig.tick()
    rig.button(DEADMAN, True)
    rig.engage_tick()
    (command,) = rig.tick().commands
    assert isinstance(command, BendCommand) and command.u_rates[0] > 0


def test_speed_steps_scale_the_output():
    rig = Rig(steps=(0.25, 0.5, 1.0), initial_step=2)
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)
    rig.engage_tick()
    assert rig.tick().commands[0].x == pytest.approx(0.005)
    rig.button(SLOWER, True)
    out = rig.tick()
    assert 'speed scale 0.5' in out.notes and out.commands[0].x == pytest.approx(0.0025)
    rig.button(SLOWER, False)
    rig.button(SLOWER, True)
    assert rig.tick().commands[0].x == pytest.approx(0.00125)
    rig.button(FASTER, True)
    assert rig.tick().commands[0].x == pytest.approx(0.0025)


def test_triggers_drive_insertion_in_both_modes():
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(RT, FULL)  # fully pressed
    rig.engage_tick()
    assert rig.tick().commands == [TipCommand(0.0, 0.0, pytest.approx(0.002))]
    rig.axis(LT, FULL)
    assert rig.tick().commands == [TipCommand()]  # both: cancel
    rig.axis(RT, -FULL)
    assert rig.tick().commands[0].z == pytest.approx(-0.002)


def test_a_trigger_never_seen_at_rest_does_nothing():
    rig = Rig(mode=MODE_BEND)
    rig.lose()  # then a Joy source that reports 0 (half pressed) for untouched triggers
    rig.connected = True
    rig.pad.apply_joy([0.0] * 6, [0] * 11)
    rig.pad.apply_joy([0.0] * 6, [int(n == DEADMAN) for n in range(11)])
    assert rig.tick().commands == [BendCommand.zero(2)]
    rig.pad.apply_joy([0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [int(n == DEADMAN) for n in range(11)])
    rig.tick()  # RT seen at rest: armed
    rig.pad.apply_joy([0.0, 0.0, 0.0, 0.0, 0.0, -1.0], [int(n == DEADMAN) for n in range(11)])
    assert rig.tick().commands[0].insertion_rate == pytest.approx(0.002)


def test_short_joy_arrays_mean_no_motion():
    rig = Rig()
    rig.pad.reset()
    rig.pad.apply_joy([1.0], [0])
    rig.pad.apply_joy([1.0], [1])  # button 0 pressed: not the deadman (4), which is missing
    assert rig.tick().commands == []
    rig.pad.apply_joy([], [0, 0, 0, 0, 1])  # deadman pressed, no axes at all
    assert rig.tick().commands == [TipCommand()]


def test_the_first_joy_message_is_not_a_press():
    pad = PadState()
    pad.apply_joy([0.0], [0, 0, 0, 0, 1])
    assert pad.take().pressed == frozenset()
    pad.apply_joy([0.0], [0, 0, 0, 0, 0])
    pad.apply_joy([0.0], [0, 0, 0, 0, 1])
    assert pad.take().pressed == {4}


@pytest.mark.parametrize('axes, buttons, match', [
    ([math.nan], [0], r'axes\[0\]'),
    ([0.0, math.inf], [0], r'axes\[1\]'),
    ([1.5], [0], 'not in'),
    ([0.0], [0, 2], r'buttons\[1\] = 2'),
    ([0.0], [-1], r'buttons\[0\]'),
])
def test_bad_joy_changes_nothing(axes, buttons, match):
    pad = PadState()
    pad.apply_joy([0.5], [1])
    with pytest.raises(BadJoy, match=match):
        pad.apply_joy(axes, buttons)
    assert pad.take().axes == (0.5,)


def test_events_beyond_the_mapping_are_harmless():
    rig = Rig()
    rig.button(200, True)
    rig.axis(250, FULL)
    assert rig.tick().commands == []
    rig.button(DEADMAN, True)
    assert rig.tick().commands == [TipCommand()]


# --- invariants ------------------------------------------------------------

pad_events = st.one_of(
    st.builds(lambda n, v, i: JsEvent(0, v, True, n, i), st.sampled_from([0, 1, 2, 3, 4, 5, 7, 40]),
              st.integers(-32768, 32767), st.booleans()),
    st.builds(lambda n, v, i: JsEvent(0, v, False, n, i), st.sampled_from([0, 1, 2, 3, 4, 6, 7, 9]),
              st.integers(0, 1), st.booleans()),
)
ticks = st.lists(st.tuples(st.lists(pad_events, max_size=4), st.booleans()), min_size=1, max_size=40)


def magnitude(command):
    if isinstance(command, TipCommand):
        return math.hypot(command.x, command.y), abs(command.z)
    lateral = max(math.hypot(u, v) for u, v in zip(command.u_rates, command.v_rates))
    return lateral, abs(command.insertion_rate)


@settings(max_examples=150, deadline=None)
@given(ticks, st.sampled_from([MODE_TIP, MODE_BEND]))
def test_motion_only_with_the_deadman_held_and_never_beyond_the_limits(sequence, mode):
    rig = Rig(mode=mode)
    for events, connected in sequence:
        rig.events(events)
        rig.connected = connected
        snapshot_held = rig.pad.take()
        was_engaged = rig.controller.engaged
        out = rig.controller.step(snapshot_held, connected)
        if rig.controller.engaged and not was_engaged:  # a press: a zero first, alone
            assert len(out.commands) == 1 and out.commands[0].is_zero
        if not connected:
            rig.pad.reset()
        for command in out.commands:
            lateral, insertion = magnitude(command)
            limit = LIMITS.max_tip_speed if isinstance(command, TipCommand) else LIMITS.max_bend_rate
            assert lateral <= limit + 1e-12
            assert insertion <= LIMITS.max_insertion_speed + 1e-12
            if not command.is_zero:
                assert connected and snapshot_held.held(DEADMAN)
        # Silence, or at most one zero, while the deadman is not held.
        if not (connected and snapshot_held.held(DEADMAN)):
            assert len(out.commands) <= 1 and all(c.is_zero for c in out.commands)
            assert not rig.controller.engaged


@settings(max_examples=100, deadline=None)
@given(ticks)
def test_after_a_loss_nothing_moves_before_a_real_press(sequence):
    rig = Rig()
    rig.button(DEADMAN, True)
    rig.axis(LX, FULL)
    rig.tick()
    rig.lose()
    rig.connected = True
    pressed_since = False
    for events, _ in sequence:
        # Only INIT events (a reconnect's state report) and axis motion: never a real press.
        rig.events([JsEvent(0, e.value, e.is_axis, e.number, True) if e.is_button else e for e in events])
        out = rig.tick()
        pressed_since = pressed_since or rig.controller.engaged
        assert all(c.is_zero for c in out.commands) and not pressed_since
