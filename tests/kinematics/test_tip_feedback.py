"""The closed loop on tip_pose (tip_feedback.py) and kinematics_node's loop with it, without ROS.

The plant: a catheter whose true transmission differs from the model's
(stretching tendons, the distal pull), the racks following their command at
once, and a tracker; an outside push can move its tip (a drift).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from catheter_common.names import FRAME_BASE, FRAME_TIP
from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS
from catheter_kinematics.loop import build_loop
from catheter_kinematics.model import CatheterModel, quaternion_from_rotation
from catheter_kinematics.robot import DEFAULTS, default, from_dict
from catheter_kinematics.tip_feedback import FeedbackSettings, TipFeedback

DT = 0.01
NS = 1_000_000_000
TRUE = {**DEFAULTS, 'transmission_gains': [0.5, 0.6, 0.45, 0.5], 'bend_carryover': [0.3, 0.0]}
PARAMS = {name: spec.default for name, spec in CONTROL_PARAMETERS.items()}
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _ns(seconds):
    return int(round(seconds * NS))


# -- TipFeedback alone ---------------------------------------------------------

def _closed(settings=FeedbackSettings(smoothing=0.0), at=(0.0, 0.0, 0.1)):
    feedback = TipFeedback(settings)
    for k in range(settings.rejoin):
        assert feedback.measure(at, IDENTITY, _ns(0.025 * k)) is None
    return feedback, _ns(0.025 * (settings.rejoin - 1))


def test_no_tip_pose_no_correction():
    feedback = TipFeedback(FeedbackSettings())
    assert not feedback.closed
    assert feedback.correction(np.zeros(3), False, DT, _ns(1.0)) is None


def test_the_correction_pulls_the_tip_back_to_where_the_hold_began_bounded():
    feedback, now = _closed()
    assert feedback.closed
    assert np.array_equal(feedback.correction(np.zeros(3), False, DT, now), np.zeros(3))  # rests where it is
    feedback.measure((0.001, 0.0, 0.1), IDENTITY, now + _ns(0.025))      # pushed 1 mm along +x
    correction = feedback.correction(np.zeros(3), False, DT, now + _ns(0.03))
    s = feedback.settings
    assert correction[0] == pytest.approx(-s.gain * (0.001 - s.deadband))
    assert correction[1] == correction[2] == 0.0
    feedback.measure((0.0, 0.004, 0.1), IDENTITY, now + _ns(0.05))        # far: the speed is capped
    correction = feedback.correction(np.zeros(3), False, DT, now + _ns(0.055))
    assert np.linalg.norm(correction) == pytest.approx(s.max_speed)


def test_without_a_stage_only_the_error_across_the_tips_axis_is_corrected():
    """The bends cannot move the tip along its own axis: an axial error is not wound up."""
    feedback = TipFeedback(FeedbackSettings(smoothing=0.0), axial=False)
    for k in range(feedback.settings.rejoin):
        feedback.measure((0.0, 0.0, 0.1), IDENTITY, _ns(0.025 * k))
    now = _ns(0.025 * (feedback.settings.rejoin - 1))
    feedback.correction(np.zeros(3), False, DT, now)
    feedback.measure((0.001, 0.0, 0.102), IDENTITY, now + _ns(0.025))   # 1 mm along +x, 2 mm along the axis
    correction = feedback.correction(np.zeros(3), False, DT, now + _ns(0.03))
    s = feedback.settings
    assert correction[0] == pytest.approx(-s.gain * (0.001 - s.deadband))
    assert correction[1] == 0.0 and correction[2] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(feedback.reference, [0.0, 0.0, 0.102], atol=1e-12)   # it followed along z


def test_an_error_within_the_deadband_is_left_alone():
    feedback, now = _closed()
    feedback.correction(np.zeros(3), False, DT, now)
    feedback.measure((0.00015, 0.0, 0.1), IDENTITY, now + _ns(0.025))
    assert np.array_equal(feedback.correction(np.zeros(3), False, DT, now + _ns(0.03)), np.zeros(3))


def test_the_reference_moves_with_the_command_in_the_measured_tips_frame():
    quarter_turn = quaternion_from_rotation(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    feedback = TipFeedback(FeedbackSettings(smoothing=0.0, rejoin=1, deadband=0.0))
    feedback.measure((0.0, 0.0, 0.1), quarter_turn, 0)
    feedback.correction(np.array([0.01, 0.0, 0.0]), True, 0.1, _ns(0.01))   # 1 mm along the tip's x: base +y
    np.testing.assert_allclose(feedback.reference, [0.0, 0.001, 0.1], atol=1e-12)


@pytest.mark.parametrize('fault, why', [
    (lambda f, now: f.measure((math.nan, 0.0, 0.1), IDENTITY, now), 'refused'),
    (lambda f, now: f.measure((0.0, 0.0, 0.1), (0.0, 0.0, 0.0, 0.0), now), 'refused'),
    (lambda f, now: f.measure((0.05, 0.0, 0.1), IDENTITY, now), 'jumped 50.0 mm'),
    (lambda f, now: f.check(now + _ns(1.0)), 'stale'),
])
def test_a_bad_or_stale_tip_pose_opens_the_loop_and_consistent_samples_close_it_again(fault, why):
    feedback, now = _closed()
    fault(feedback, now + _ns(0.025))
    assert not feedback.closed and why in feedback.fault
    assert feedback.events[-1][0] == 'warn' and why in feedback.events[-1][1]
    assert feedback.correction(np.zeros(3), False, DT, now + _ns(0.03)) is None
    later = now + _ns(2.0)
    for k in range(feedback.settings.rejoin + 1):   # after a jump, the first sample back is one more
        feedback.measure((0.002, 0.0, 0.1), IDENTITY, later + _ns(0.025 * k))
    assert feedback.closed and feedback.events[-1][0] == 'info'
    # closed again on the tip where it is: the first correction is zero, nothing jumps
    assert np.array_equal(feedback.correction(np.zeros(3), False, DT, later + _ns(0.16)), np.zeros(3))


@pytest.mark.parametrize('field, value', [('gain', 0.0), ('timeout', -1.0), ('max_jump', math.nan),
                                          ('deadband', -1e-3), ('rejoin', 0)])
def test_bad_settings_are_refused_naming_them(field, value):
    with pytest.raises(ValueError, match=field):
        FeedbackSettings(**{field: value})


# -- the loop with a plant ---------------------------------------------------------

class Plant:
    """The true catheter: the racks where they are commanded, the true transmission's tip, a push."""

    def __init__(self):
        self.truth = CatheterModel(from_dict(TRUE))
        self.racks = np.zeros(4)
        self.push = np.zeros(3)

    def tip(self):
        pose = self.truth.tip_pose(self.truth.configuration_from_racks(self.racks)).copy()
        pose[:3, 3] += self.push
        return pose


def _run(feedback, seconds, command, plant=None, loop=None, tracker=None, time=0.0):
    """Step loop and plant at 100 Hz for ``seconds``; ``command(loop, now)`` sends the operator's input."""
    loop = loop or build_loop(CatheterModel(default()), PARAMS, None, feedback)
    plant = plant or Plant()
    tips = []
    for k in range(int(round(seconds / DT))):
        now = _ns(time + k * DT)
        command(loop, now)
        loop.set_measured(plant.racks, now)
        tick = loop.step(now)
        if tick is not None:
            plant.racks = tick.rack_command.copy()
        pose = plant.tip()
        tips.append(pose[:3, 3].copy())
        if tracker is None or tracker(k):
            loop.accept_tip_pose(pose[:3, 3], quaternion_from_rotation(pose[:3, :3]), now)
    return loop, plant, np.array(tips)


def _tip(velocity, frame=FRAME_BASE):
    return lambda loop, now: loop.accept_tip_velocity(velocity, frame, now, now)


def test_while_the_operator_holds_still_a_push_on_the_tip_is_taken_back():
    pushes = {}
    for name, feedback in (('open', None), ('closed', FeedbackSettings())):
        loop, plant, _ = _run(feedback, 0.5, _tip([0.0, 0.0, 0.0]))
        where = plant.tip()[:3, 3].copy()
        plant.push = np.array([0.002, -0.001, 0.0])   # something moves the tip 2.2 mm, and stays
        _, _, tips = _run(None, 3.0, _tip([0.0, 0.0, 0.0]), plant, loop, time=0.5)
        pushes[name] = float(np.linalg.norm(tips[-1] - where))
    assert pushes['open'] == pytest.approx(math.hypot(0.002, 0.001))
    assert pushes['closed'] <= 1.5 * FeedbackSettings().deadband   # left inside the deadband


def test_closed_loop_the_tip_goes_where_it_is_sent_despite_a_wrong_model():
    ends = {}
    for name, feedback in (('open', None), ('closed', FeedbackSettings())):
        loop, plant, _ = _run(feedback, 0.3, _tip([0.0, 0.0, 0.0]))
        start = plant.tip()[:3, 3].copy()
        _run(None, 2.0, _tip([0.003, 0.0, 0.0], FRAME_TIP), plant, loop, time=0.3)   # 6 mm along the tip's x
        _, _, tips = _run(None, 2.0, _tip([0.0, 0.0, 0.0]), plant, loop, time=2.3)
        ends[name] = float(np.linalg.norm(tips[-1] - start))
    assert abs(ends['open'] - 0.006) > 0.001                      # the wrong model sends it elsewhere
    assert ends['closed'] == pytest.approx(0.006, abs=1.5 * FeedbackSettings().deadband)


def test_the_bend_mode_stays_open_loop():
    bend = lambda loop, now: loop.accept_bend_velocity([0.2, -0.1], [0.1, 0.3], 0.0, now, now)  # noqa: E731
    _, open_plant, _ = _run(None, 1.0, bend)
    plant = Plant()
    plant.push = np.array([0.002, 0.0, 0.0])   # the tracker sees an error the bend mode must not correct
    _, closed_plant, _ = _run(FeedbackSettings(), 1.0, bend, plant)
    np.testing.assert_array_equal(open_plant.racks, closed_plant.racks)


FAULTS = st.sampled_from(['good', 'good', 'good', 'nan', 'jump', 'silent'])
COMMANDS = st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-0.03, 0.03),
                     st.sampled_from([FRAME_BASE, FRAME_TIP]), st.integers(1, 40))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(COMMANDS, min_size=1, max_size=8), st.lists(FAULTS, min_size=1, max_size=12), st.integers(0, 2**16))
def test_closed_loop_keeps_every_limit_under_random_commands_and_tracker_faults(commands, faults, seed):
    rng = np.random.default_rng(seed)
    model = CatheterModel(default())
    loop = build_loop(model, PARAMS, None, FeedbackSettings())
    plant = Plant()
    robot = model.robot
    travel = robot.array('travel') - robot.array('backlash') / 2
    speed = robot.array('max_speed')
    limit = model.max_bend
    previous = np.zeros(4)
    k = 0
    loop.accept_tip_velocity([0.0, 0.0, 0.0], FRAME_BASE, 0, 0)   # the deadman press
    for x, y, z, frame, steps in commands:
        for _ in range(steps):
            now = _ns(k * DT)
            loop.accept_tip_velocity([x, y, z], frame, now, now)
            loop.set_measured(plant.racks, now)
            tick = loop.step(now)
            if tick is not None:
                racks = tick.rack_command
                assert np.all(np.abs(racks) <= travel + 1e-12)
                assert np.all(np.abs(racks - previous) <= speed * DT * (1 + 1e-9) + 1e-12)
                bends = np.hypot(loop.configuration[0::2], loop.configuration[1::2])
                assert np.all(bends <= limit + 1e-9)
                previous = racks.copy()
                plant.racks = racks.copy()
            pose = plant.tip()
            fault = faults[k % len(faults)]
            if fault == 'nan':
                loop.accept_tip_pose([math.nan, 0.0, 0.0], IDENTITY, now)
            elif fault == 'jump':
                loop.accept_tip_pose(pose[:3, 3] + rng.normal(0.0, 0.05, 3), quaternion_from_rotation(pose[:3, :3]), now)
            elif fault == 'good':
                loop.accept_tip_pose(pose[:3, 3] + rng.normal(0.0, 1.4e-4, 3),
                                     quaternion_from_rotation(pose[:3, :3]), now)
            k += 1
