"""config/kinematics.yaml holds exactly the node's defaults, so the two never drift apart."""

from pathlib import Path

import pytest
import yaml

from catheter_kinematics.kinematics_node import (
    CONTROL_PARAMETERS, FEEDBACK_PARAMETERS, INSERTION_PARAMETERS, ROBOT_PARAMETERS)

CONFIG = Path(__file__).parents[2] / 'catheter_kinematics' / 'config' / 'kinematics.yaml'


def test_config_file_equals_the_declared_defaults():
    values = yaml.safe_load(CONFIG.read_text())['kinematics_node']['ros__parameters']
    declared = {**ROBOT_PARAMETERS, **CONTROL_PARAMETERS, **INSERTION_PARAMETERS, **FEEDBACK_PARAMETERS}
    assert set(values) == set(declared)
    for name, spec in declared.items():
        if isinstance(spec.default, str) or (isinstance(spec.default, list)
                                             and isinstance(spec.default[0], str)):
            assert values[name] == spec.default, name
        else:
            assert values[name] == pytest.approx(spec.default, rel=1e-15), name
        assert type(values[name]) is type(spec.default), name
        if isinstance(spec.default, list):
            assert all(type(a) is type(b) for a, b in zip(values[name], spec.default)), name
