"""parse_joint_positions and check_travel: named joint vectors checked and reordered."""

import math

import numpy as np
import pytest

from catheter_common.joint_command import (TRAVEL_ROUNDING, BadCommand, check_travel,
                                           parse_joint_positions)

NAMES = ['rack_1', 'rack_2', 'rack_3']


def test_reorders_to_the_receivers_order():
    values = parse_joint_positions(['rack_3', 'rack_1', 'rack_2'], [3.0, 1.0, 2.0], NAMES)
    assert values.tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize('names, positions, match', [
    (NAMES, [1.0, 2.0], '3 names but 2 positions'),
    (['rack_1', 'rack_1', 'rack_3'], [1.0, 2.0, 3.0], 'duplicate'),
    (['rack_1', 'rack_2', 'rack_9'], [1.0, 2.0, 3.0], 'unknown'),
    (['rack_1', 'rack_2'], [1.0, 2.0], 'missing'),
    (NAMES, [1.0, math.nan, 3.0], 'rack_2: nan is not finite'),
    (NAMES, [1.0, 2.0, -math.inf], 'rack_3: -inf is not finite'),
    (NAMES, [1.0, 'x', 3.0], 'not a number'),
])
def test_refuses_with_a_reason(names, positions, match):
    with pytest.raises(BadCommand, match=match):
        parse_joint_positions(names, positions, NAMES)


def test_optional_axes_and_extra_joints_for_feedback():
    subset = parse_joint_positions(['rack_1'], [1.0], NAMES, allow_subset=True)
    assert subset[0] == 1.0 and np.isnan(subset[1:]).all()
    extra = parse_joint_positions(NAMES + ['insertion'], [1.0, 2.0, 3.0, 0.1], NAMES, ignore_unknown=True)
    assert extra.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(BadCommand, match='not finite'):  # an ignored joint is not checked, a known one is
        parse_joint_positions(NAMES + ['x'], [1.0, math.nan, 3.0, 0.0], NAMES, ignore_unknown=True)


def test_check_travel_refuses_a_joint_beyond_its_travel_and_lets_float_rounding_through():
    lower, upper = [-0.03, 0.0], [0.03, 0.01]
    check_travel(['rack_1', 'insertion'], [0.03 + 0.5 * TRAVEL_ROUNDING, math.nan], lower, upper)
    with pytest.raises(BadCommand, match=r'^beyond the travel: rack_1 -0\.031 m not in \[-0\.03, 0\.03\] m, '
                                         r'insertion 0\.02 m not in \[0, 0\.01\] m$'):
        check_travel(['rack_1', 'insertion'], [-0.031, 0.02], lower, upper)
