"""catheter_kinematics.loop: kinematics_node's tick without ROS, as the offline replay uses it."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_kinematics import loop as loop_module, robot as robot_description
from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS
from catheter_kinematics.model import CatheterModel
from catheter_msgs.msg import CatheterState

MS = 1_000_000
PARAMS = {name: spec.default for name, spec in CONTROL_PARAMETERS.items()}


def _loop(**overrides):
    model = CatheterModel(robot_description.default())
    return loop_module.build_loop(model, {**PARAMS, **overrides})


def _arm(loop, now):
    """A zero command, as a teleop sends on a deadman press: motion may follow."""
    assert loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, stamp=now, now=now) is None
    assert loop.armed


def test_modes_are_the_message_constants():
    for name in ('WAITING', 'HOLD', 'TIP', 'BEND', 'HOMING'):
        assert getattr(loop_module, f'MODE_{name}') == getattr(CatheterState, f'MODE_{name}')


def test_nothing_before_feedback_then_the_first_tick_starts_where_the_racks_are():
    loop = _loop()
    assert loop.step(10 * MS) is None
    racks = np.array([0.0002, -0.0001, 0.00015, 0.00005])
    loop.set_measured(racks)
    tick = loop.step(20 * MS)
    np.testing.assert_allclose(tick.rack_command, racks, atol=1e-15)
    assert tick.stamp == 20 * MS and tick.mode == loop_module.MODE_WAITING
    assert loop.step(30 * MS).mode == loop_module.MODE_HOLD  # no command: hold, no motion


def test_a_command_moves_until_its_timeout_then_the_racks_hold():
    loop = _loop(command_timeout=0.05)
    loop.set_measured(np.zeros(4))
    loop.step(0)
    _arm(loop, 1 * MS)
    assert loop.accept_bend_velocity([0.3, 0.0], [0.0, 0.0], 0.0, stamp=5 * MS, now=5 * MS) is None
    positions = [loop.step(t * MS).rack_command for t in range(10, 100, 10)]
    moving, held = positions[:5], positions[5:]   # fresh up to 55 ms, stale from 60 ms
    assert all(np.any(a != b) for a, b in zip(moving, moving[1:]))
    assert all(np.array_equal(held[0], p) for p in held)
    assert loop.mode == loop_module.MODE_HOLD


def test_a_command_stamped_in_the_future_counts_from_its_arrival():
    loop = _loop()
    _arm(loop, 90 * MS)
    loop.accept_tip_velocity([0.001, 0.0, 0.0], 'catheter_tip', stamp=500 * MS, now=100 * MS)
    assert loop.command.time == 100 * MS
    loop.accept_tip_velocity([0.001, 0.0, 0.0], 'catheter_tip', stamp=0, now=120 * MS)
    assert loop.command.time == 120 * MS  # unstamped


@pytest.mark.parametrize('call, reason', [
    (lambda loop: loop.accept_tip_velocity([0.0, 0.0, 0.0], 'map', 0, 0), "frame 'map'"),
    (lambda loop: loop.accept_tip_velocity([np.nan, 0.0, 0.0], 'catheter_base', 0, 0), 'not finite'),
    (lambda loop: loop.accept_tip_velocity([1.0, 0.0, 0.0], 'catheter_base', 0, 0), 'max_tip_speed'),
    (lambda loop: loop.accept_bend_velocity([0.1], [0.1], 0.0, 0, 0), '1 u_rate and 1 v_rate'),
    (lambda loop: loop.accept_bend_velocity([50.0, 0.0], [0.0, 0.0], 0.0, 0, 0), 'max_bend_rate'),
    (lambda loop: loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 1.0, 0, 0), 'insertion_rate'),
])
def test_bad_commands_are_refused_with_a_reason_and_change_nothing(call, reason):
    loop = _loop()
    assert reason in call(loop)
    assert loop.command is None


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match='controller: parameter segment_weights'):
        _loop(segment_weights=[1.0])
    model = CatheterModel(robot_description.default())
    with pytest.raises(ValueError, match="'insertion_joint': 'rack_1'"):
        loop_module.build_loop(model, PARAMS, {'insertion_joint': 'rack_1'})


def test_an_insertion_stage_is_one_more_joint_driven_by_the_insertion_rate():
    model = CatheterModel(robot_description.default())
    loop = loop_module.build_loop(model, PARAMS, {
        'insertion_joint': 'insertion', 'insertion_limits': [-0.05, 0.30],
        'insertion_max_speed': 0.01, 'insertion_following_window': 0.005})
    loop.set_measured([0.0, 0.0, 0.0, 0.0, 0.02])
    assert loop.step(0).rack_command[-1] == 0.02
    _arm(loop, 1 * MS)
    loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.004, stamp=5 * MS, now=5 * MS)
    tick = loop.step(10 * MS)
    assert tick.rack_command[-1] == pytest.approx(0.02 + 0.004 * 0.01)
    assert tick.commanded.insertion == tick.rack_command[-1] and tick.measured.insertion == 0.02


# --- the re-arm rule: after start and after a timeout, motion needs a zero first ----------

def _moving(loop, now):
    return loop.accept_tip_velocity([0.002, 0.0, 0.0], 'catheter_base', stamp=now, now=now)


def test_after_start_a_non_zero_command_is_ignored_until_a_zero_arrives():
    loop = _loop()
    loop.set_measured(np.zeros(4))
    start = loop.step(0).rack_command
    for t in range(10, 200, 10):  # a stream that was already flowing when the node started
        assert _moving(loop, t * MS) is None  # not a refusal of bad input: held
        np.testing.assert_array_equal(loop.step(t * MS).rack_command, start)
    assert loop.mode == loop_module.MODE_HOLD and not loop.armed and loop.ignored == 19
    assert ('held', ('tip_velocity', loop_module.WAITING_FOR_ZERO)) in loop.events
    loop.events.clear()
    _arm(loop, 200 * MS)
    assert loop.waiting == 0 and any('armed again' in detail for _, detail in loop.events)
    _moving(loop, 205 * MS)
    assert np.any(loop.step(210 * MS).rack_command != start)
    assert loop.mode == loop_module.MODE_TIP


def test_a_timeout_in_motion_disarms_so_a_stream_that_comes_back_does_not_move():
    loop = _loop(command_timeout=0.05)
    loop.set_measured(np.zeros(4))
    loop.step(0)
    _arm(loop, 0)
    for t in range(10, 50, 10):
        _moving(loop, t * MS)
        loop.step(t * MS)
    # the link is cut: no command from 40 ms on; the timeout holds and disarms
    held = [loop.step(t * MS).rack_command for t in range(50, 200, 10)]
    assert all(np.array_equal(held[-1], p) for p in held[5:]) and not loop.armed  # from 100 ms
    assert any('command timeout in motion' in str(detail) for _, detail in loop.events)
    # the link is back, the operator still holds the deadman: nothing moves
    for t in range(200, 400, 10):
        _moving(loop, t * MS)
        np.testing.assert_array_equal(loop.step(t * MS).rack_command, held[-1])
    # released (a zero), pressed again: moves
    _arm(loop, 400 * MS)
    _moving(loop, 410 * MS)
    assert np.any(loop.step(420 * MS).rack_command != held[-1])


def test_a_stale_zero_does_not_arm_and_a_released_deadman_disarms_quietly():
    loop = _loop(command_timeout=0.05)
    loop.set_measured(np.zeros(4))
    loop.step(0)
    loop.accept_tip_velocity([0.0, 0.0, 0.0], 'catheter_base', stamp=100 * MS, now=300 * MS)
    assert not loop.armed and loop.command is None
    _arm(loop, 300 * MS)
    loop.events.clear()
    loop.step(400 * MS)  # the zero aged out: disarmed, but a zero ending is no news
    assert not loop.armed and loop.events == []


def test_a_disarmed_loop_still_homes_and_a_non_zero_command_stops_the_homing():
    loop = _loop()
    loop.set_measured(np.array([0.0005, 0.0, 0.0, 0.0]))
    loop.step(0)
    assert loop.start_homing()
    assert loop.step(10 * MS).mode == loop_module.MODE_HOMING
    _moving(loop, 15 * MS)  # the operator grabs the stick: stop homing, and hold (not armed)
    first = loop.step(20 * MS).rack_command
    np.testing.assert_array_equal(loop.step(30 * MS).rack_command, first)
    assert loop.mode == loop_module.MODE_HOLD


command_events = st.lists(st.tuples(
    st.sampled_from(['zero', 'move', 'nothing']),
    st.integers(1, 30)), min_size=1, max_size=60)  # what arrives, then how many ms until the next tick


@settings(max_examples=60, deadline=None)
@given(command_events)
def test_the_racks_move_only_after_a_fresh_zero_since_start_or_the_last_timeout(events):
    """Against a reference of the rule: any move without a zero since the last timeout holds."""
    timeout_ms = 50
    loop = _loop(command_timeout=timeout_ms / 1000)
    loop.set_measured(np.zeros(4))
    previous = loop.step(0).rack_command
    now = 0
    armed, last_command = False, None  # the reference: armed, and when the last accepted command came
    for kind, gap in events:
        if kind == 'zero':
            loop.accept_tip_velocity([0.0, 0.0, 0.0], 'catheter_base', stamp=now, now=now)
            armed, last_command = True, now
        elif kind == 'move':
            _moving(loop, now)
            if armed:
                last_command = now
        now += gap * MS
        fresh = last_command is not None and now - last_command <= timeout_ms * MS
        if not fresh:
            armed, last_command = False, None
        racks = loop.step(now).rack_command
        if not (armed and fresh):
            np.testing.assert_array_equal(racks, previous)
        assert loop.armed == armed
        previous = racks


def test_feedback_that_stops_disarms_so_a_restarted_driver_needs_a_fresh_press():
    loop = _loop(command_timeout=0.05)
    loop.set_measured(np.zeros(4), now=0)
    loop.step(0)
    _arm(loop, 0)
    for t in range(10, 80, 10):  # commands keep coming; joint_states stop after 0 ms
        _moving(loop, t * MS)
        loop.step(t * MS)
    assert not loop.armed and loop.mode == loop_module.MODE_HOLD
    loop.set_measured(np.zeros(4), now=100 * MS)  # the driver is back
    held = loop.step(100 * MS).rack_command
    _moving(loop, 105 * MS)
    np.testing.assert_array_equal(loop.step(110 * MS).rack_command, held)
    _arm(loop, 115 * MS)
    _moving(loop, 118 * MS)
    loop.set_measured(np.zeros(4), now=118 * MS)
    assert np.any(loop.step(120 * MS).rack_command != held)
