"""Fixtures of the physics tests: the default robot and its physical properties (physics.yaml)."""

import pytest

from catheter_kinematics.robot import default as default_robot
from catheter_sim.physics.properties import load_properties


@pytest.fixture(scope='module')
def robot():
    return default_robot()


@pytest.fixture(scope='module')
def properties(robot):
    return load_properties(robot.n_segments)
