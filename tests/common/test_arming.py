"""catheter_common.arming and .stamps: a press read off catheter_state. No ROS."""

from types import SimpleNamespace

import pytest

from catheter_common.arming import press_lost, zero_in_force
from catheter_common.names import MODE_BEND, MODE_HOLD, MODE_HOMING, MODE_TIP, MODE_WAITING
from catheter_common.stamps import stamp_seconds

TIMEOUT = 0.2


def _state(mode, seconds):
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return SimpleNamespace(mode=mode, header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)))


def test_a_stamp_in_seconds():
    assert stamp_seconds(SimpleNamespace(sec=12, nanosec=500_000_000)) == 12.5


@pytest.mark.parametrize('mode', [MODE_BEND, MODE_TIP])
def test_a_zero_is_in_force_in_a_following_mode_a_command_timeout_after_the_press(mode):
    assert zero_in_force(_state(mode, 100.2), 100.0, TIMEOUT)
    assert not zero_in_force(_state(mode, 100.1), 100.0, TIMEOUT)   # may follow an older command


@pytest.mark.parametrize('mode', [MODE_WAITING, MODE_HOLD, MODE_HOMING])
def test_no_zero_is_in_force_while_kinematics_node_does_not_follow(mode):
    assert not zero_in_force(_state(mode, 200.0), 100.0, TIMEOUT)
    assert not zero_in_force(None, 100.0, TIMEOUT)


def test_a_press_is_lost_when_kinematics_node_holds_later():
    assert press_lost(_state(MODE_HOLD, 100.3), 100.0, TIMEOUT)
    assert not press_lost(_state(MODE_HOLD, 100.1), 100.0, TIMEOUT)
    assert not press_lost(_state(MODE_BEND, 105.0), 100.0, TIMEOUT)
    assert not press_lost(None, 100.0, TIMEOUT)
