"""Resolved-rate steps and their limits (no ROS): unit and property tests."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from catheter_common.names import FRAME_TIP
from catheter_kinematics import robot as robot_module
from catheter_kinematics.control import (BacklashCompensator, ControllerSettings,
                                         ResolvedRateController)
from catheter_kinematics.model import CatheterModel

DT = 0.01  # s, the node's default period
SLACK = 1e-12  # m or rad of rounding allowed on a limit


def _controller(changes=None, **settings):
    model = CatheterModel(robot_module.from_dict(changes or {}))
    return ResolvedRateController(model, ControllerSettings(**settings))


DEFAULT = _controller()
# Racks with a short travel, so that travel binds before the bend limits do.
SHORT_TRAVEL = _controller({'rack_travel': 0.0003, 'backlash': 0.00005})
THREE_SEGMENTS = _controller({
    'segment_lengths': [0.05, 0.04, 0.03], 'segment_offsets': [0.0, 0.7, -0.3],
    'pitch_radii': [0.0008, 0.0007, 0.0006], 'bend_limits': [0.6, 0.5, 0.9],
    'actuator_names': [f'rack_{i + 1}' for i in range(6)],
    'actuator_segments': [1, 1, 2, 2, 3, 3],
    'actuator_angles': [0.0, math.pi / 2, 0.3, 2.0, 0.0, math.pi / 2],
    'actuator_directions': [1, -1, 1, 1, -1, 1], 'transmission_gains': [1.0, 0.8, 1.0, 0.6, 1.0, 1.0],
    'backlash': 0.0, 'rack_travel': 0.0004, 'rack_speed_limit': [0.001, 0.0005, 0.002, 0.001, 0.001, 0.001]})
# Calibrated to stretching, pretensioned tendons (the racks go far, bend more per mm near straight),
# with a travel that binds.
PRETENSIONED = _controller({'transmission_gains': [0.1, 0.11, 0.13, 0.14], 'bend_carryover': [0.6, 0.0],
                            'backlash': 0.0002, 'pretension_stretch': 0.00014, 'rack_travel': 0.004})
CONTROLLERS = [DEFAULT, SHORT_TRAVEL, THREE_SEGMENTS, PRETENSIONED]


def _travel(controller):
    return controller.model.robot.array('travel')


def _speed(controller):
    return controller.model.robot.array('max_speed')


def _angle_deg(a, b):
    return math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


# -- unit tests -------------------------------------------------------------------

def test_small_tip_velocity_moves_the_tip_that_way():
    model = DEFAULT.model
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = rng.uniform(-0.3, 0.3, 4)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        _, before, J = model.tip_position_and_jacobian(q)
        # keep to the well-conditioned directions: without an insertion stage the
        # tip can hardly move along its axis (smallest singular value ~ 0)
        U = np.linalg.svd(J)[0]
        reachable = U[:, :2] @ (U[:, :2].T @ direction)
        result = DEFAULT.tip_velocity_step(q, 0.001 * reachable, DT)
        moved = model.tip_pose(result.configuration)[:3, 3] - before
        assert _angle_deg(moved, reachable) < 2.0
        assert result.active_limits == ()


def test_tip_frame_velocity_is_turned_into_the_base_frame():
    model = DEFAULT.model
    q = np.array([0.2, -0.1, 0.3, 0.2])
    rotation = model.tip_pose(q)[:3, :3]
    in_tip = DEFAULT.tip_velocity_step(q, [0.002, -0.001, 0.0], DT, frame=FRAME_TIP)
    in_base = DEFAULT.tip_velocity_step(q, rotation @ [0.002, -0.001, 0.0], DT)
    np.testing.assert_allclose(in_tip.configuration, in_base.configuration, atol=1e-15)


def test_tip_frame_is_the_base_frame_when_straight():
    in_tip = DEFAULT.tip_velocity_step(np.zeros(4), [0.002, 0.001, 0.0], DT, frame=FRAME_TIP)
    in_base = DEFAULT.tip_velocity_step(np.zeros(4), [0.002, 0.001, 0.0], DT)
    np.testing.assert_allclose(in_tip.configuration, in_base.configuration, atol=1e-15)


def test_unknown_frame_is_refused():
    with pytest.raises(ValueError, match="unknown frame 'map'"):
        DEFAULT.tip_velocity_step(np.zeros(4), [0.01, 0, 0], DT, frame='map')


def test_distal_segment_does_most_of_a_fine_steering_motion():
    result = DEFAULT.tip_velocity_step(np.zeros(4), [0.001, 0.0, 0.0], DT)
    bends = DEFAULT.model.bend_angles(result.configuration)
    segment_weights = DEFAULT.model.lengths  # tip motion per rad differs; compare per length
    assert bends[1] / segment_weights[1] > bends[0] / segment_weights[0]


def test_at_the_bend_limit_the_tip_slides_along_it_and_can_move_back():
    model = DEFAULT.model
    limit = model.max_bend[1]
    q = np.array([0.0, 0.0, limit, 0.0])  # distal segment at its limit along its +u
    # push outwards and sideways: the outward part is dropped, the sideways part stays
    _, _, J = model.tip_position_and_jacobian(q)
    outward, sideways = J[:, 2], J[:, 3]
    result = DEFAULT.tip_velocity_step(q, 0.02 * (outward + sideways) / np.linalg.norm(sideways), DT)
    bends = model.bend_angles(result.configuration)
    assert bends[1] <= limit + SLACK
    assert abs(result.configuration[3]) > 1e-4  # it slid
    assert 'segment_2.bend_angle' in result.active_limits
    back = DEFAULT.tip_velocity_step(q, -0.005 * outward / np.linalg.norm(outward), DT)
    assert model.bend_angles(back.configuration)[1] < limit - 1e-4


def test_rack_speed_limit_scales_without_turning():
    rates = np.array([50.0, -20.0, 10.0, 30.0])  # rad/s, far beyond the rack speed
    result = DEFAULT.bend_rate_step(np.zeros(4), rates, DT)
    dq = result.configuration
    assert _angle_deg(dq, rates) < 1e-6
    assert np.max(np.abs(result.racks) / (_speed(DEFAULT) * DT)) == pytest.approx(1.0)
    assert any(name.endswith('.speed') for name in result.active_limits)


def test_following_window_stops_wind_up():
    # a blocked servo: the measured racks stay at zero
    q = np.zeros(4)
    measured = np.zeros(4)
    window = DEFAULT.settings.following_window
    for _ in range(200):
        result = DEFAULT.bend_rate_step(q, [1.0, 0.0, 0.0, 0.0], DT, measured_racks=measured)
        q = result.configuration
    assert np.max(np.abs(result.racks)) <= window + SLACK
    assert 'following' in result.active_limits
    # and going back is allowed at once
    back = DEFAULT.bend_rate_step(q, [-1.0, 0.0, 0.0, 0.0], DT, measured_racks=measured)
    assert back.configuration[0] < q[0]


def test_homing_reaches_straight_at_a_bounded_speed():
    q = np.array([0.5, -0.2, -0.3, 0.4])
    speed = DEFAULT.settings.home_speed
    for _ in range(1000):
        new = DEFAULT.homing_step(q, DT).configuration
        assert np.max(np.abs(DEFAULT.model.bend_angles(new) - DEFAULT.model.bend_angles(q))) \
            <= speed * DT + SLACK
        q = new
    assert np.all(q == 0.0)


def test_a_state_outside_a_limit_never_moves_further_out():
    limit = DEFAULT.model.max_bend[0]
    q = np.array([limit + 0.1, 0.0, 0.0, 0.0])
    out = DEFAULT.bend_rate_step(q, [1.0, 1.0, 0.0, 0.0], DT)
    assert DEFAULT.model.bend_angles(out.configuration)[0] <= limit + 0.1 + SLACK
    back = DEFAULT.bend_rate_step(q, [-1.0, 0.0, 0.0, 0.0], DT)
    assert back.configuration[0] < q[0]


@pytest.mark.parametrize('bad', [[math.nan, 0, 0], [0, math.inf, 0], [0, 0, -math.inf], [0, 0]])
def test_bad_tip_velocity_raises(bad):
    with pytest.raises(ValueError, match='tip velocity'):
        DEFAULT.tip_velocity_step(np.zeros(4), bad, DT)


@pytest.mark.parametrize('dt', [0.0, -0.01, math.nan, math.inf])
def test_bad_period_raises(dt):
    with pytest.raises(ValueError, match='dt'):
        DEFAULT.bend_rate_step(np.zeros(4), np.zeros(4), dt)


def test_bad_measured_racks_raise():
    with pytest.raises(ValueError, match='measured racks'):
        DEFAULT.bend_rate_step(np.zeros(4), np.ones(4), DT, measured_racks=[0, 0, math.nan, 0])


def test_backlash_compensation_stays_within_speed_and_travel():
    controller = SHORT_TRAVEL
    compensator = BacklashCompensator(controller.model)
    half_band = controller.model.robot.array('backlash') / 2
    q = np.zeros(4)
    command = np.zeros(4)
    for step in range(600):
        sign = 1.0 if (step // 150) % 2 == 0 else -1.0
        result = controller.bend_rate_step(q, sign * np.array([1.0, -1.0, 0.5, 0.3]), DT)
        new_command = compensator.command(controller.model.racks_from_configuration(q),
                                          result.racks, DT)
        assert np.all(np.abs(new_command - command) <= _speed(controller) * DT + SLACK)
        assert np.all(np.abs(new_command) <= _travel(controller) + SLACK)
        q, command = result.configuration, new_command
    # every rack has reversed at least once: each offset sits at one side of its band
    np.testing.assert_allclose(np.abs(compensator.offset), half_band)


# -- property tests -----------------------------------------------------------------

huge = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)
commands = st.one_of(
    st.tuples(st.just('tip'), st.lists(huge, min_size=3, max_size=3),
              st.sampled_from(['catheter_base', 'catheter_tip'])),
    st.tuples(st.just('bend'), st.lists(huge, min_size=6, max_size=6), st.just('')),
    st.tuples(st.just('home'), st.just([]), st.just('')),
)
periods = st.floats(min_value=1e-4, max_value=1.0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(controller_index=st.integers(0, len(CONTROLLERS) - 1),
       sequence=st.lists(st.tuples(commands, periods), min_size=1, max_size=40),
       blocked=st.booleans())
def test_no_command_sequence_crosses_a_limit(controller_index, sequence, blocked):
    controller = CONTROLLERS[controller_index]
    model = controller.model
    travel, speed = _travel(controller), _speed(controller)
    q = np.zeros(model.n_dof)
    racks = model.racks_from_configuration(q)
    measured = racks.copy()
    for (mode, values, frame), dt in sequence:
        if mode == 'tip':
            result = controller.tip_velocity_step(q, values, dt, frame=frame, measured_racks=measured)
        elif mode == 'bend':
            rates = (values * 3)[:model.n_dof]
            result = controller.bend_rate_step(q, rates, dt, measured_racks=measured)
        else:
            result = controller.homing_step(q, dt, measured_racks=measured)
        assert np.all(np.isfinite(result.configuration))
        assert np.all(np.abs(result.racks) <= travel + SLACK)
        assert np.all(model.bend_angles(result.configuration) <= model.max_bend + SLACK)
        assert np.all(np.abs(result.racks - racks) <= speed * dt * (1 + 1e-9) + SLACK)
        np.testing.assert_allclose(result.racks, model.racks_from_configuration(result.configuration))
        q, racks = result.configuration, result.racks
        if not blocked:
            measured = racks.copy()
    # wherever the sequence ended (at limits, ahead of blocked racks), the way
    # back towards straight is open
    if np.any(q != 0.0):
        back = controller.homing_step(q, DT, measured_racks=measured).configuration
        assert np.max(np.abs(back)) < np.max(np.abs(q))  # no norm: q may be 1e-308


non_finite = st.sampled_from([math.nan, math.inf, -math.inf])


@settings(max_examples=25, deadline=None)
@given(controller_index=st.integers(0, len(CONTROLLERS) - 1),
       position=st.integers(0, 5), bad=non_finite, mode=st.sampled_from(['tip', 'bend', 'dt']))
def test_non_finite_input_never_reaches_the_output(controller_index, position, bad, mode):
    controller = CONTROLLERS[controller_index]
    n = controller.model.n_dof
    q = np.full(n, 0.05)
    before = q.copy()
    with pytest.raises(ValueError, match='not finite|dt'):
        if mode == 'tip':
            velocity = [0.001, 0.0, 0.0]
            velocity[position % 3] = bad
            controller.tip_velocity_step(q, velocity, DT)
        elif mode == 'bend':
            rates = [0.1] * n
            rates[position % n] = bad
            controller.bend_rate_step(q, rates, DT)
        else:
            controller.homing_step(q, bad)
    assert np.array_equal(q, before)


# -- the backlash take-up through the loop --------------------------------------------

def _loop_with_play(share, model=None):
    from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS
    from catheter_kinematics.loop import build_loop
    params = {name: spec.default for name, spec in CONTROL_PARAMETERS.items()}
    loop = build_loop(model or PRETENSIONED.model, {**params, 'backlash_take_up_share': share})
    loop.set_measured(np.zeros(4), 0)
    loop.step(0)
    loop.accept_bend_velocity([0.0, 0.0], [0.0, 0.0], 0.0, 0, 0)   # the deadman press
    return loop


def _drive(loop, rates, steps, start):
    """Bend-rate commands for ``steps`` periods, the servos where commanded; the rack commands."""
    commands = []
    for k in range(start, start + steps):
        now = int(round(k * DT * 1e9))
        loop.accept_bend_velocity(rates[0::2], rates[1::2], 0.0, now, now)
        tick = loop.step(now)
        loop.set_measured(tick.rack_command, now)
        commands.append(tick.rack_command.copy())
    return np.array(commands)


def test_a_rack_reversing_at_full_speed_takes_up_its_play_first():
    """A rack that reverses at its speed limit (beyond its pretension band): with no share
    the whole speed goes to the tendon map and the play is never taken up (the tendons a play
    behind the model); with a share the step slows, keeps its direction, and the play is
    taken up at that share of the speed."""
    model = PRETENSIONED.model
    half = model.robot.array('backlash')[0] / 2
    speed = model.robot.array('max_speed')[0]
    rates = np.array([3.0, 0.0, 0.0, 0.0])   # far above rack_1's speed limit
    for share in (0.0, 0.8):
        loop = _loop_with_play(share, model)
        _drive(loop, rates, 100, 1)
        assert loop.backlash.offset[0] == pytest.approx(half)
        q_before = loop.configuration.copy()
        periods = int(math.ceil(2 * half / (0.8 * speed * DT) - 1e-9))   # 25
        commands = _drive(loop, -rates, periods, 101)
        assert np.all(np.abs(np.diff(commands[:, 0])) <= speed * DT * (1 + 1e-9) + SLACK)
        moved = loop.configuration - q_before
        assert moved[0] < 0 and np.all(moved[1:] == 0.0)   # the commanded direction
        if share == 0.0:
            assert loop.backlash.offset[0] == pytest.approx(half)   # starved: never taken up
            assert 'rack_1.speed' in loop.active_limits
            continue
        assert loop.backlash.offset[0] == pytest.approx(-half)     # taken up at 0.8 of the speed
        assert 'rack_1.speed' in loop.active_limits
        # the step went on at the rest of the speed: 0.2 of it while the play was taken up
        assert -moved[0] * model.tendon_matrix[0, 0] == pytest.approx(0.2 * speed * DT * periods, rel=0.05)
        _drive(loop, -rates, 5, 101 + periods)   # taken up: the step has the whole speed again
        assert loop.backlash.offset[0] == pytest.approx(-half)
        assert not loop.backlash.slowing.any()


def test_take_up_share_out_of_range_is_refused():
    for bad in (-0.1, 1.0, math.nan):
        with pytest.raises(ValueError, match='backlash_take_up_share'):
            _loop_with_play(bad)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sequence=st.lists(st.tuples(st.sampled_from(['tip', 'bend']),
                                   st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
                                   st.integers(1, 30)), min_size=1, max_size=8),
       share=st.sampled_from([0.0, 0.5, 0.8, 0.95]))
def test_the_take_up_keeps_every_limit_and_is_never_starved(sequence, share):
    """Through the loop, with play and pretension: the compensated racks stay within their
    travel and speed, the bends within their limits, and every period a rack's take-up gets
    at least ``share`` of its speed (or what it needs)."""
    loop = _loop_with_play(share)
    model = loop.model
    robot = model.robot
    travel, speed, half = robot.array('travel'), robot.array('max_speed'), robot.array('backlash') / 2
    previous = np.zeros(4)
    k = 1
    for mode, values, steps in sequence:
        values = np.array(values)
        for _ in range(steps):
            now = int(round(k * DT * 1e9))
            if mode == 'tip':
                loop.accept_tip_velocity(0.01 * values[:3], 'catheter_base', now, now)
            else:
                loop.accept_bend_velocity(values[0::2], values[1::2], 0.0, now, now)
            offset = loop.backlash.offset.copy()
            tick = loop.step(now)
            command = tick.rack_command
            assert np.all(np.abs(command) <= travel + SLACK)
            assert np.all(np.abs(command - previous) <= speed * DT * (1 + 1e-9) + SLACK)
            assert np.all(model.bend_angles(loop.configuration) <= model.max_bend + SLACK)
            needed = np.abs(loop.backlash._side * half - offset)
            taken = np.abs(loop.backlash.offset - offset)
            assert np.all(taken >= np.minimum(needed, share * speed * DT) - SLACK)
            loop.set_measured(command, now)
            previous = command.copy()
            k += 1


def test_homing_with_play_still_ends_exactly_straight():
    """A homing step shortened for a take-up is not the last one: homing ends at q = 0.

    A small bend (one homing step from straight), its racks still advancing: homing
    reverses them all, and its one step is shortened for their take-up."""
    loop = _loop_with_play(0.8)
    _drive(loop, np.array([0.05, 0.0, 0.0, 0.0]), 2, 1)
    assert 0 < loop.model.bend_angles(loop.configuration)[0] < loop.controller.settings.home_speed * DT
    assert loop.start_homing()
    for k in range(3, 200):
        now = int(round(k * DT * 1e9))
        tick = loop.step(now)
        loop.set_measured(tick.rack_command, now)
        if k == 3:
            assert loop.homing and np.any(loop.configuration)   # shortened: not there yet
        if not loop.homing:
            break
    assert not loop.homing and not np.any(loop.configuration)
    assert ('info', 'homed: straight') in loop.events
