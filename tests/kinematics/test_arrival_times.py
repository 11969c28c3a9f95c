"""Every limit of kinematics_node's loop holds over any time window, whatever the arrival times.

With event stepping (the default) a command steps the loop when it arrives, so steps come
at arbitrary times: bursts 0.1 ms apart, long gaps, timer ticks in between. Each step
integrates the time since the previous one, so over any window [t_i, t_j] no rack moves
further than its speed limit allows in t_j - t_i; travel, bend limits and the following
window hold at every step. Checked with hypothesis over random arrival times, rates and
bursts, for event and timer stepping, with and without an insertion stage (no ROS).
"""

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from catheter_kinematics import loop as loop_module, robot as robot_description
from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS, INSERTION_PARAMETERS
from catheter_kinematics.model import CatheterModel

MS = 1_000_000
SLACK = 1e-12  # m or rad of rounding
PARAMS = {name: spec.default for name, spec in CONTROL_PARAMETERS.items()}
STAGE_PARAMETERS = {**{name: spec.default for name, spec in INSERTION_PARAMETERS.items()},
         'insertion_joint': 'insertion'}
MODEL = CatheterModel(robot_description.default())
TRAVEL = MODEL.robot.array('travel')
SPEED = MODEL.robot.array('max_speed')
N_RACKS = MODEL.robot.n_actuators

# gaps between events, ns: bursts (0.1 ms and less), about a period, long pauses
gaps = st.one_of(st.integers(1, 100_000), st.integers(1 * MS, 30 * MS), st.integers(30 * MS, 400 * MS))
tip = st.tuples(st.just('tip'), st.lists(st.floats(-0.028, 0.028), min_size=3, max_size=3),
                st.sampled_from(['catheter_base', 'catheter_tip']))
bend = st.tuples(st.just('bend'), st.lists(st.floats(-5.0, 5.0), min_size=5, max_size=5), st.just(''))
zero = st.tuples(st.just('zero'), st.just([]), st.just(''))
timer = st.tuples(st.just('timer'), st.just([]), st.just(''))
feedback = st.tuples(st.just('feedback'), st.just([]), st.just(''))
events = st.lists(st.tuples(gaps, st.one_of(tip, bend, zero, zero, timer, timer, feedback)),
                  min_size=1, max_size=60)


def _accept(loop, kind, values, frame, now):
    if kind == 'tip':
        return loop.accept_tip_velocity(values, frame, now, now)
    if kind == 'bend':
        return loop.accept_bend_velocity(values[:2], values[2:4], values[4] * 0.002, now, now)
    return loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, now, now)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sequence=events, rate=st.sampled_from([10.0, 100.0, 500.0, 1000.0]),
       event_stepping=st.booleans(), has_stage=st.booleans(), blocked=st.booleans())
def test_no_arrival_times_move_a_rack_faster_or_further_than_its_limits(
        sequence, rate, event_stepping, has_stage, blocked):
    loop = loop_module.build_loop(MODEL, {**PARAMS, 'rate': rate}, STAGE_PARAMETERS if has_stage else None)
    stage_limits = loop.insertion_limits
    now = 1_000 * MS
    start = np.zeros(N_RACKS + (1 if has_stage else 0))
    loop.set_measured(start, now)
    ticks = [loop.step(now)]             # (the timer's first tick: starts from the measured racks)
    for gap, (kind, values, frame) in sequence:
        now += gap
        tick = None
        if kind == 'timer':
            tick = loop.step(now)
        elif kind == 'feedback':
            if not blocked:   # the servos follow; blocked: they never move (the window binds)
                loop.set_measured(ticks[-1].rack_command, now)
        else:
            assert _accept(loop, kind, values, frame, now) is None
            if event_stepping:
                tick = loop.step_for_command(now)
        if tick is None:
            continue
        racks = tick.rack_command[:N_RACKS]
        assert np.all(np.isfinite(tick.rack_command))
        assert np.all(np.abs(racks) <= TRAVEL + SLACK)
        assert np.all(MODEL.bend_angles(loop.configuration) <= MODEL.max_bend + SLACK)
        if blocked:
            window = PARAMS['following_window']
            assert np.all(np.abs(loop.racks - loop.measured) <= window + SLACK)
        for earlier in ticks:   # every window that ends at this tick
            elapsed = (tick.stamp - earlier.stamp) * 1e-9
            moved = np.abs(racks - earlier.rack_command[:N_RACKS])
            assert np.all(moved <= SPEED * elapsed * (1 + 1e-9) + SLACK), (elapsed, moved)
            if has_stage:
                advance = abs(tick.rack_command[-1] - earlier.rack_command[-1])
                assert advance <= stage_limits.speed * elapsed * (1 + 1e-9) + SLACK
        if has_stage:
            assert stage_limits.lower - SLACK <= tick.rack_command[-1] <= stage_limits.upper + SLACK
        ticks.append(tick)


def test_a_burst_of_commands_moves_no_further_than_the_speed_limit_allows_in_its_time():
    loop = loop_module.build_loop(MODEL, PARAMS)
    now = 1_000 * MS
    loop.set_measured(np.zeros(N_RACKS), now)
    first = loop.step(now)
    loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, now + 1, now + 1)
    stamps = [now + 1 * MS + k * 100_000 for k in range(100)]   # 100 commands 0.1 ms apart
    for stamp in stamps:
        assert loop.accept_bend_velocity([5.0, 5.0], [-5.0, 5.0], 0.0, stamp, stamp) is None
        last = loop.step_for_command(stamp)
        assert last is not None and last.stamp == stamp
    moved = np.abs(last.rack_command - first.rack_command)
    elapsed = (stamps[-1] - now) * 1e-9
    assert moved.max() > 0.0
    assert np.all(moved <= SPEED * elapsed * (1 + 1e-9) + SLACK)


def test_event_stepping_steps_once_per_new_command_and_never_without_time_passing():
    loop = loop_module.build_loop(MODEL, PARAMS)
    now = 1_000 * MS
    assert loop.step_for_command(now) is None          # no feedback yet: nothing to step
    loop.set_measured(np.zeros(N_RACKS), now)
    loop.step(now)
    loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, now, now)
    assert loop.step_for_command(now) is None          # no time passed (a stepped sim clock)
    assert loop.step(now + 10 * MS) is not None        # the timer's tick takes that command
    assert loop.step_for_command(now + 11 * MS) is None  # nothing new since
    loop.accept_bend_velocity([0.5, 0.0], [0.0, 0.0], 0.0, now + 12 * MS, now + 12 * MS)
    tick = loop.step_for_command(now + 12 * MS)
    assert tick is not None and tick.mode == loop_module.MODE_BEND
    # a refused or ignored command is no new command
    assert loop.accept_bend_velocity([float('nan'), 0.0], [0.0, 0.0], 0.0, now + 13 * MS,
                                     now + 13 * MS) is not None
    assert loop.step_for_command(now + 13 * MS) is None


def test_a_stream_that_resumes_after_the_timeout_before_any_tick_waits_for_a_fresh_press():
    """The re-arm rule holds even when the first command after a gap arrives before the timer
    has stepped past the timeout: the command in force is judged at the arrival, not later."""
    loop = loop_module.build_loop(MODEL, PARAMS)
    timeout = int(loop.command_timeout * 1e9)
    now = 1_000 * MS
    loop.set_measured(np.zeros(N_RACKS), now)
    loop.step(now)
    loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, now, now)        # a press: armed
    loop.step_for_command(now + 1 * MS)
    moving = now + 2 * MS
    loop.accept_bend_velocity([0.5, 0.0], [0.0, 0.0], 0.0, moving, moving)
    assert loop.step_for_command(moving + 1 * MS).mode == loop_module.MODE_BEND
    # the stream stops; the next motion arrives just past the timeout, with no step between
    resumed = moving + timeout + 1 * MS
    loop.set_measured(np.zeros(N_RACKS), resumed)
    loop.accept_bend_velocity([0.5, 0.0], [0.0, 0.0], 0.0, resumed, resumed)
    tick = loop.step(resumed + 1 * MS)
    assert tick is None or tick.mode == loop_module.MODE_HOLD, 'moved without a fresh press'
    assert not loop.armed and loop.ignored == 1
