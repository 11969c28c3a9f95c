"""driver_node in-process with a fake bus injected: the adapter alone, no processes."""

import math

import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from catheter_common.params import ConfigurationError
from catheter_driver.driver_node import DriverNode
from tests.driver.driver_helpers import FakeBus

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']


def make_node(context, tmp_path, **overrides):
    params = {'port': '/dev/null', 'calibration_file': str(tmp_path / 'calibration.yaml'),
              **overrides}
    return DriverNode(bus=FakeBus(4), context=context,
                      parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_bad_commands_never_reach_the_injected_bus(context, tmp_path):
    node = make_node(context, tmp_path)
    try:
        assert node.core.calibrate()[0] and node.core.enable(True)[0]
        bus = node.bus
        bus.goals.clear()
        node.on_rack_command(JointState(name=NAMES, position=[math.nan, 0.0, 0.0, 0.0]))
        node.on_rack_command(JointState(name=NAMES[:3], position=[0.001, 0.0, 0.0]))
        node.on_cycle()
        assert node.command_input.refused == 2
        assert [g.tolist() for g in bus.goals] == [[2048] * 4]        # holds
        node.on_rack_command(JointState(name=NAMES, position=[0.001, 0.0, 0.0, -0.001]))
        node.on_cycle()
        assert bus.goals[-1].tolist() == [2048 + 130, 2048, 2048, 2048 - 130]
    finally:
        node.destroy_node()


def test_mismatched_lengths_fail_fast_naming_the_parameter(context, tmp_path):
    with pytest.raises(ConfigurationError, match="parameter 'directions': 3 values"):
        make_node(context, tmp_path, directions=[1, 1, -1])
