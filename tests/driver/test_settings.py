"""catheter_driver.settings: driver_node's parameters -> the core's settings, without a node."""

import math
import os
from types import SimpleNamespace

import pytest

from catheter_common.names import DEFAULT_ACTUATORS, INSERTION_JOINT
from catheter_common.params import ConfigurationError
from catheter_driver import control_table as ct
from catheter_driver.driver_node import PARAMETERS
from catheter_driver.settings import driver_settings

DEFAULTS = {name: spec.default for name, spec in PARAMETERS.items()}
STAGE_PARAMETERS = {'insertion_joint': INSERTION_JOINT}


def settings(**overrides):
    return driver_settings({**DEFAULTS, **overrides})


def test_defaults_are_four_racks_on_a_5_mm_pinion():
    s = settings()
    assert list(s.names) == list(DEFAULT_ACTUATORS) and list(s.ids) == [1, 2, 3, 4]
    assert s.radius == [pytest.approx(0.005)] * 4          # 0.5 mm module x 20 teeth / 2
    assert s.directions == [1, 1, 1, 1]
    assert s.travel == [(-0.03, 0.03)] * 4 and s.max_step == 0.002
    assert s.operating_mode == 'current_based_position'
    assert s.bus_config.operating_mode == ct.OperatingMode.CURRENT_BASED_POSITION
    assert s.calibration_file == os.path.expanduser('~/.ros/catheter_driver/calibration.yaml')
    assert not s.calibration_file.startswith('~')
    assert s.error_tolerance == 0.5 and s.status_period == pytest.approx(0.5)  # 2 Hz
    assert not s.estop_torque_off


def test_units_profile_velocity_current_watchdog_and_return_delay_counts():
    bus = settings().bus_config
    # 0.05 m/s on a 5 mm pitch radius = 10 rad/s = 95.5 rev/min, / 0.229 rev/min per count
    assert bus.profile_velocity == (417,) * 4
    assert bus.current_limit == 1000                        # 1.0 A in 1 mA counts
    assert bus.bus_watchdog == 5                            # 0.1 s in 20 ms counts
    assert bus.return_delay_time == 0
    bus = settings(current_limit=0.25, watchdog_timeout=0.03, return_delay=9, max_speed=0.0,
                   estop_action='torque_off', operating_mode='extended_position').bus_config
    assert bus.current_limit == 250
    assert bus.bus_watchdog == 2                            # rounded up: never shorter
    assert bus.return_delay_time == 4                       # 2 us counts
    assert bus.profile_velocity == (0,) * 4                 # 0 = the servo's Velocity Limit
    assert bus.operating_mode == ct.OperatingMode.EXTENDED_POSITION
    assert settings(estop_action='torque_off').estop_torque_off


def test_a_stage_is_one_more_actuator_with_its_own_lead_travel_and_speed():
    s = settings(**STAGE_PARAMETERS, insertion_id=7, insertion_direction=-1,
                 insertion_limits=[-0.01, 0.2])
    assert list(s.names) == list(DEFAULT_ACTUATORS) + [INSERTION_JOINT]
    assert list(s.ids) == [1, 2, 3, 4, 7]
    assert s.directions == [1, 1, 1, 1, -1]
    assert s.radius[-1] == pytest.approx(0.008 / (2 * math.pi))   # 8 mm per revolution
    assert s.travel[-1] == (-0.01, 0.2)
    # 0.01 m/s on an 8 mm lead = 75 rev/min, / 0.229 rev/min per count = 327.5
    assert s.bus_config.profile_velocity == (417, 417, 417, 417, 328)
    assert list(s.lower) == [-0.03] * 4 + [-0.01] and list(s.upper) == [0.03] * 4 + [0.2]


def test_no_stage_when_the_joint_is_empty_whatever_the_other_stage_values():
    s = settings(insertion_joint='', insertion_id=1)   # the ID would clash, but no stage
    assert list(s.ids) == [1, 2, 3, 4]


def test_accepts_the_namespace_that_declare_parameters_returns():
    assert settings() == driver_settings(SimpleNamespace(**DEFAULTS))


@pytest.mark.parametrize('overrides, parameter', [
    ({'ids': [1, 2, 3]}, 'ids'),
    ({'directions': [1, 1, 1, 1, 1]}, 'directions'),
    ({**STAGE_PARAMETERS, 'insertion_id': 3}, 'insertion_id'),
    ({'insertion_joint': 'rack_2'}, 'insertion_joint'),
    ({'pinion_teeth': 6, 'pinion_module': 1e-5, 'max_speed': 0.1}, 'max_speed'),
    ({**STAGE_PARAMETERS, 'insertion_travel_per_rev': 1e-4, 'insertion_max_speed': 0.2},
     'insertion_max_speed'),
])
def test_each_bad_combination_names_its_parameter(overrides, parameter):
    with pytest.raises(ConfigurationError, match=rf"parameter '{parameter}'"):
        settings(**overrides)
