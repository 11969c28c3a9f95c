"""Tracing rack_commands and goal writes back to the command that caused them."""

import math

import numpy as np
import pytest

from bench import matching
from catheter_kinematics import robot
from catheter_kinematics.model import CatheterModel

MODEL = CatheterModel(robot.default())


def _racks(q):
    return MODEL.racks_from_configuration(np.asarray(q, dtype=float))


def test_the_pattern_goes_round_and_closes():
    steps = []
    for number in range(len(matching.PATTERN)):
        u, v = matching.bend_rates(matching.direction_of(number), 0.5, 2)
        steps.append(np.column_stack([u, v]).ravel())
    assert np.allclose(np.sum(steps, axis=0), 0.0)   # back where it started
    assert matching.direction_of(len(matching.PATTERN) - 1) is None   # the deadman zero
    assert matching.timed([0, 7, 8, 9]).tolist() == [True, True, False, True]


@pytest.mark.parametrize('direction', range(matching.DIRECTIONS))
def test_each_direction_is_decoded_from_two_rack_commands(direction):
    decoder = matching.DirectionDecoder(MODEL)
    q = np.array([0.01, -0.02, 0.03, 0.005])
    u, v = matching.bend_rates(direction, 0.5, 2)
    step = np.column_stack([u, v]).ravel() * 0.0093   # any dt: only the direction counts
    found, cosine = decoder.decode(_racks(q), _racks(q + step))
    assert found == direction and cosine == pytest.approx(1.0)


def test_a_hold_or_a_foreign_step_decodes_to_nothing():
    decoder = matching.DirectionDecoder(MODEL)
    q = np.zeros(4)
    assert decoder.decode(_racks(q), _racks(q))[0] is None
    assert decoder.decode(_racks(q), _racks([0.01, 0.0, -0.01, 0.0]))[0] is None


def test_the_command_in_force_is_the_newest_of_its_direction():
    publish = np.arange(20) * 10.0
    # at t = 125 commands 0..12 are out; the pattern has 9 entries: 12 is direction 3
    assert matching.command_in_force(3, 125.0, publish) == 12
    assert matching.command_in_force(2, 125.0, publish) == 11
    assert matching.command_in_force(4, 125.0, publish) == 4   # 13 is not out yet
    assert matching.command_in_force(None, 125.0, publish) == -1
    assert matching.command_in_force(5, 5.0, publish) == -1


def test_first_reflections_count_superseded_commands_by_their_successor():
    publish = np.array([0.0, 10.0, 20.0, 30.0])
    # outputs at 15 (command 0), 35 (command 2: command 1 was superseded), 45 (command 3)
    latencies, exact = matching.first_reflections([0, -1, 2, 3], [15.0, 25.0, 35.0, 45.0], publish)
    assert latencies.tolist() == [15.0, 25.0, 15.0, 15.0]
    assert exact.tolist() == [True, False, True, True]
    # with a margin, the commands too close to the end are left out
    latencies, _ = matching.first_reflections([0, 2, 3], [15.0, 35.0, 45.0], publish, end_margin=20.0)
    assert math.isnan(latencies[3]) and latencies[1] == 25.0


def test_goal_writes_match_the_newest_rack_command_with_their_ticks():
    rack_times = [10.0, 20.0, 30.0]
    rack_ticks = [[1, 2], [3, 4], [1, 2]]
    numbers = [5, 6, 7]
    found = matching.goal_commands([25.0, 35.0, 15.0, 95.0, 5.0], [[3, 4], [1, 2], [1, 2], [1, 2], [1, 2]],
                                   rack_times, rack_ticks, numbers, window=70.0)
    assert found.tolist() == [6, 7, 5, 7, -1]
    found = matching.goal_commands([95.0], [[1, 2]], rack_times, rack_ticks, numbers, window=10.0)
    assert found.tolist() == [-1]   # older than the window
