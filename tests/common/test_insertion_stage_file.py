"""catheter_common/config/insertion_stage.yaml: one file, one vocabulary, for every node with a stage.

kinematics_node, sim_node and driver_node name the insertion stage's
parameters alike (``insertion_*``) and mean the same by each; the shared
file sets them all, and the demo passes it to each of them.
"""

from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter

from catheter_common.config_files import INSERTION_STAGE_FILE, config_file
from catheter_common.names import INSERTION_JOINT
from catheter_driver import driver_node
from catheter_kinematics import kinematics_node
from catheter_navigation.vessel_map import load_scene
from catheter_bringup import demo
from catheter_sim.handle import sim_node
from tests.driver.driver_helpers import FakeBus

STAGE_FILE = Path(__file__).resolve().parents[2] / 'catheter_common' / 'config' / 'insertion_stage.yaml'

# node -> its parameter table (kinematics_node: the stage's own table)
TABLES = {
    'kinematics_node': kinematics_node.INSERTION_PARAMETERS,
    'sim_node': sim_node.PARAMETERS,
    'driver_node': driver_node.PARAMETERS,
}
SHARED = {'insertion_joint', 'insertion_limits', 'insertion_max_speed'}
# every insertion_* parameter, and the nodes that declare it
VOCABULARY = {
    'insertion_joint': set(TABLES),
    'insertion_limits': set(TABLES),
    'insertion_max_speed': set(TABLES),
    'insertion_max_acceleration': {'sim_node'},
    'insertion_initial_position': {'sim_node'},
    'insertion_following_window': {'kinematics_node'},
    'insertion_id': {'driver_node'},
    'insertion_direction': {'driver_node'},
    'insertion_travel_per_rev': {'driver_node'},
}


def stage_values():
    data = yaml.safe_load(STAGE_FILE.read_text())
    assert list(data) == ['/**'] and list(data['/**']) == ['ros__parameters'], data
    return data['/**']['ros__parameters']


def declared_by(name):
    return {node for node, table in TABLES.items() if name in table}


def test_every_key_of_the_file_is_a_declared_insertion_parameter():
    values = stage_values()
    assert SHARED <= set(values)
    for name in values:
        assert name.startswith('insertion_'), name
        assert declared_by(name), f'{name} is declared by no node'
    assert values['insertion_joint'] == INSERTION_JOINT


def test_the_values_pass_the_range_and_check_of_every_node_that_declares_them():
    for name, value in stage_values().items():
        for node in declared_by(name):
            spec = TABLES[node][name]
            assert type(value) is type(spec.default), (node, name, value)
            if spec.min is not None:
                assert spec.min <= value <= spec.max, (node, name, value)
            if spec.check is not None:
                assert spec.check(value) is None, (node, name, value, spec.check(value))


def test_every_insertion_parameter_means_one_thing_across_the_nodes():
    declared = {name for table in TABLES.values() for name in table if name.startswith('insertion_')}
    assert declared == set(VOCABULARY)
    for name, nodes in VOCABULARY.items():
        assert declared_by(name) == nodes, name
    for name in SHARED:
        defaults = {node: TABLES[node][name].default for node in TABLES}
        assert len({repr(d) for d in defaults.values()}) == 1, (name, defaults)
    assert all(TABLES[node]['insertion_joint'].default == '' for node in TABLES)  # '' = no stage
    for node, table in TABLES.items():
        assert not [n for n in table if n.startswith('stage_')], node


@pytest.fixture
def stage_context(ros_domain):
    """An rclpy context whose global arguments pass the stage file, as the demo does."""
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain,
               args=['test', '--ros-args', '--params-file', str(STAGE_FILE)])
    yield context
    rclpy.try_shutdown(context=context)


def test_the_file_fits_the_stage_to_each_node(stage_context, tmp_path):
    values = stage_values()
    lower, upper = values['insertion_limits']
    sim = sim_node.SimNode(context=stage_context)
    kinematics = kinematics_node.KinematicsNode(context=stage_context)
    driver = driver_node.DriverNode(bus=FakeBus(5), context=stage_context, parameter_overrides=[
        Parameter('port', value='/dev/null'),
        Parameter('calibration_file', value=str(tmp_path / 'calibration.yaml'))])
    try:
        assert sim.names[-1] == kinematics.insertion_joint == driver.names[-1] == INSERTION_JOINT
        assert (sim.axes.lower[-1], sim.axes.upper[-1]) == (lower, upper)
        assert sim.params.insertion_max_acceleration == values['insertion_max_acceleration']
        assert driver.ids[-1] == values['insertion_id']
        assert tuple(driver.core.settings.travel[-1]) == (lower, upper)
        for node in (sim, kinematics, driver):
            assert node.get_parameter('insertion_max_speed').value == values['insertion_max_speed']
    finally:
        for node in (sim, kinematics, driver):
            node.destroy_node()


@pytest.mark.parametrize('hardware, handle', [('sim', 'sim_node'), ('emulator', 'driver_node')])
def test_the_demo_passes_the_file_to_every_node_with_a_stage(tmp_path, hardware, handle):
    args = demo.parse_args(['--hardware', hardware])
    scene = load_scene(args.scene)
    processes = {p.executable: p for p in demo.graph_processes(args, scene, tmp_path)}
    assert config_file('catheter_common', INSERTION_STAGE_FILE).read_text() == STAGE_FILE.read_text()
    for name in (handle, 'kinematics_node'):
        ros_args = processes[name].ros_args
        assert ros_args[:1] == ['--params-file'] and Path(ros_args[1]).samefile(
            config_file('catheter_common', INSERTION_STAGE_FILE)), (name, ros_args)
        # the scene's own travel on top: what its plans keep within
        assert processes[name].params['insertion_limits'] == list(scene.insertion_limits)
        assert not [k for k in processes[name].params if k.startswith('stage_')]
    if hardware == 'emulator':
        ids = processes['dxl_emulator'].args
        assert ids[:6] == ['--ids', '1', '2', '3', '4', str(stage_values()['insertion_id'])]
