"""The tracker at the tip (catheter_sim.physics.tracker): rate, latency, seeded noise. No ROS."""

import math

import numpy as np
import pytest

from catheter_sim.physics.tracker import Tracker

STEP = 0.01   # s: sim_node's default rate, 100 Hz


def _pose(x=0.0):
    pose = np.eye(4)
    pose[:3, 3] = (x, 0.0, 0.1)
    return pose


def _run(tracker, seconds=1.0):
    """(time reported, time taken, pose) of every sample over ``seconds`` of 100 Hz steps."""
    out = []
    for k in range(int(round(seconds / STEP))):
        time = k * STEP
        out += [(time, taken, pose) for taken, pose in tracker.update(time, _pose(time))]
    return out


def test_by_default_every_step_reports_the_true_pose_at_once():
    samples = _run(Tracker())
    assert len(samples) == 100
    for time, taken, pose in samples:
        assert taken == time and np.array_equal(pose, _pose(time))


def test_a_40_hz_tracker_samples_40_times_a_second_on_its_own_grid():
    samples = _run(Tracker(rate=40.0), seconds=2.0)
    assert len(samples) == 80
    gaps = np.diff([taken for _, taken, _ in samples])
    assert gaps.min() >= 0.02 - 1e-9 and gaps.max() <= 0.03 + 1e-9
    assert np.mean(gaps) == pytest.approx(0.025, abs=0.001)


def test_the_grid_does_not_drift_at_wall_clock_times():
    """Times in s since the epoch, as sim_node's clock gives them: after an hour of 100 Hz steps
    every sample is still at the first step at or after a tick of the first sample's grid."""
    tracker, start = Tracker(rate=40.0), 1.77e9
    taken = []
    for k in range(360_000):
        taken += [t for t, _ in tracker.update(start + k * STEP, _pose())]
    ticks = (np.array(taken) - taken[0]) / 0.025
    assert len(taken) == 144_000
    assert np.all(ticks - np.floor(ticks + 1e-4) < STEP / 0.025)   # within a step after its tick


def test_latency_delays_each_sample_which_keeps_the_time_it_was_taken():
    samples = _run(Tracker(rate=40.0, latency=0.05), seconds=1.0)
    for time, taken, pose in samples:
        assert time - taken == pytest.approx(0.05, abs=STEP + 1e-9) and time >= taken + 0.05 - 1e-9
        assert np.array_equal(pose, _pose(taken))   # the pose of when it was taken


def test_the_noise_has_its_standard_deviations_and_a_seed_repeats_it():
    tracker = Tracker(position_noise=0.00014, angle_noise=math.radians(0.5), seed=7)
    errors, angles = [], []
    for k in range(4000):
        (_, pose), = tracker.update(k * STEP, _pose())
        rotation = pose[:3, :3]
        assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)   # still a rotation
        errors.append(pose[:3, 3] - _pose()[:3, 3])
        angles.append(math.acos(np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0)))
    assert np.std(errors, axis=0) == pytest.approx([0.00014] * 3, rel=0.05)
    # |N(0, s)| has RMS s
    assert math.sqrt(np.mean(np.square(angles))) == pytest.approx(math.radians(0.5), rel=0.05)
    again = Tracker(position_noise=0.00014, angle_noise=math.radians(0.5), seed=7)
    other = Tracker(position_noise=0.00014, angle_noise=math.radians(0.5), seed=8)
    first = [again.update(k * STEP, _pose())[0][1] for k in range(3)]
    tracker = Tracker(position_noise=0.00014, angle_noise=math.radians(0.5), seed=7)
    assert all(np.array_equal(a, tracker.update(k * STEP, _pose())[0][1]) for k, a in enumerate(first))
    assert not np.array_equal(first[0], other.update(0.0, _pose())[0][1])


def test_time_going_back_starts_afresh():
    tracker = Tracker(rate=40.0, latency=0.05)
    _run(tracker, seconds=0.5)
    assert tracker.update(0.0, _pose()) == []        # taken now, reported after the latency
    assert [taken for taken, _ in tracker.update(0.05, _pose())] == [0.0]


@pytest.mark.parametrize('bad', [{'rate': -1.0}, {'position_noise': math.nan}, {'angle_noise': -0.1},
                                 {'latency': math.inf}])
def test_a_bad_setting_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Tracker(**bad)
