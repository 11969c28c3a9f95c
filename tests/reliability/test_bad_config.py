"""Bad parameters and calibration files are refused at start, naming the field.

Systematic over every node's parameter table: each parameter gets a value of
the wrong type, and each ranged one a value beyond its range; the node must
refuse to start with a ConfigurationError that names the parameter (which
``catheter_common.entry.run`` turns into exit code 2 and one line: checked once per node
as a process). Hand-picked values cover what a type or range cannot say
(lengths, order, names, files). Calibration files: every malformed field is
refused with a message naming the file and the field, and the driver then
refuses to enable, saying why.
"""

import os
import pty
import re

import pytest
import yaml
from rclpy.parameter import Parameter

from catheter_common.params import ConfigurationError
from catheter_console import console_node
from catheter_driver import driver_node
from catheter_driver.calibration import CalibrationError, load_calibration
from catheter_kinematics import kinematics_node
from catheter_kinematics.robot_parameters import ROBOT_PARAMETERS
from catheter_link import link_node
from catheter_link.certs import make_site
from catheter_navigation import navigator_node
from catheter_sim.handle import sim_node
from catheter_bringup.scoring import task_node
from catheter_bringup.scripted import scripted_operator_node
from catheter_teleop import joystick_node, keyboard_node
from tests.driver.driver_helpers import FakeBus

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']


def _kinematics_table():
    return {**ROBOT_PARAMETERS, **kinematics_node.CONTROL_PARAMETERS,
            **kinematics_node.INSERTION_PARAMETERS, **kinematics_node.FEEDBACK_PARAMETERS}


# node -> (factory(context, overrides, tmp_path), parameter table, base parameters)
def _driver(context, overrides, tmp_path):
    base = {'port': '/dev/null', 'calibration_file': str(tmp_path / 'calibration.yaml')}
    base.update(overrides)
    return driver_node.DriverNode(bus=FakeBus(4), context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in base.items()])


def _plain(cls, base=None):
    def make(context, overrides, tmp_path):
        values = dict(base or {})
        values.update(overrides)
        return cls(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
    return make


def _keyboard(context, overrides, tmp_path):
    master, slave = pty.openpty()
    try:
        return keyboard_node.KeyboardNode(terminal_fd=slave, context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])
    finally:
        os.close(master)
        os.close(slave)


def _link(context, overrides, tmp_path):
    """An operator's link_node with a valid site's files: only the override is wrong."""
    operator = make_site(tmp_path / 'site', {'robot': ['127.0.0.1'], 'operator': []}).hosts['operator']
    base = {'role': 'operator', 'endpoint': 'tls/127.0.0.1:7447', 'tls_ca': str(operator.ca),
            'tls_certificate': str(operator.certificate), 'tls_key': str(operator.key), **overrides}
    return link_node.LinkNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in base.items()])


NODES = {
    'driver_node': (_driver, driver_node.PARAMETERS),
    'kinematics_node': (_plain(kinematics_node.KinematicsNode), _kinematics_table()),
    'sim_node': (_plain(sim_node.SimNode), sim_node.PARAMETERS),
    'task_node': (_plain(task_node.TaskNode), {**ROBOT_PARAMETERS, **task_node.PARAMETERS}),
    'scripted_operator': (_plain(scripted_operator_node.ScriptedOperatorNode),
                          {**ROBOT_PARAMETERS, **scripted_operator_node.PARAMETERS}),
    'navigator_node': (_plain(navigator_node.NavigatorNode), {**ROBOT_PARAMETERS, **navigator_node.PARAMETERS}),
    'joystick_node': (_plain(joystick_node.JoystickNode, {'input': 'joy'}), joystick_node.PARAMETERS),
    'keyboard_node': (_keyboard, keyboard_node.PARAMETERS),
    # any free port: a console that is not refused must not need 8080
    'catheter_console': (_plain(console_node.ConsoleNode, {'port': 0}),
                         {**ROBOT_PARAMETERS, **console_node.PARAMETERS}),
    'link_node': (_link, link_node.PARAMS),
}


def wrong_type(default):
    if isinstance(default, str):
        return 42
    if isinstance(default, list) and default and isinstance(default[0], str):
        return [1, 2]
    return 'not-a-value'


def generated_cases():
    """(node, parameter, bad value, what) for every parameter of every node."""
    for node, (_, table) in NODES.items():
        for name, spec in table.items():
            yield pytest.param(node, name, wrong_type(spec.default), id=f'{node}-{name}-type')
            if spec.max is not None:
                beyond = spec.max + 1 if isinstance(spec.default, int) else spec.max * 2 + 1.0
                yield pytest.param(node, name, beyond, id=f'{node}-{name}-range')


# What a type or a range cannot say.
CHOSEN = [
    ('driver_node', 'ids', [1, 1, 2, 3]), ('driver_node', 'ids', [1, 2, 3]),
    ('driver_node', 'directions', [1, 0, 1, 1]), ('driver_node', 'actuator_names', []),
    ('driver_node', 'baud', 12345), ('driver_node', 'operating_mode', 'velocity'),
    ('driver_node', 'port', ''), ('driver_node', 'estop_action', 'explode'),
    ('kinematics_node', 'segment_weights', [0.0, 1.0]), ('kinematics_node', 'bend_limits', [4.0, 0.5]),
    ('kinematics_node', 'segment_lengths', [0.07, -0.05]), ('kinematics_node', 'actuator_names', ['a', 'a', 'b', 'c']),
    ('kinematics_node', 'pitch_radii', [-0.001, 0.001]), ('kinematics_node', 'insertion_joint', 'rack_1'),
    ('kinematics_node', 'actuator_segments', [1, 1, 3, 3]),
    ('kinematics_node', 'bend_carryover', [0.5, 0.5]), ('kinematics_node', 'tip_feedback', 'tracker'),
    ('sim_node', 'actuator_names', ['rack_1', '']), ('sim_node', 'initial_positions', [0.0, 0.0]),
    ('sim_node', 'insertion_limits', [0.3, -0.05]), ('sim_node', 'tip_pose_noise', [0.001]),
    ('sim_node', 'tip_pose_noise', [-0.001, 0.0]),
    ('task_node', 'scene', 'heart'), ('task_node', 'scene', '/nonexistent/scene.yaml'),
    ('navigator_node', 'scene', 'heart'), ('navigator_node', 'scene', '/nonexistent/map.yaml'),
    ('navigator_node', 'map', 'heart'),
    ('scripted_operator', 'scene', 'heart'),
    ('joystick_node', 'mapping', 'no_such_pad'), ('joystick_node', 'input', 'serial'),
    ('joystick_node', 'speed_steps', [1.0, 0.5]), ('joystick_node', 'speed_steps', [0.5, 2.0]),
    ('joystick_node', 'initial_speed_step', 5), ('joystick_node', 'initial_mode', 'fast'),
    ('keyboard_node', 'speed_steps', []), ('keyboard_node', 'home_service', ''),
    ('catheter_console', 'host', '0.0.0.0'),   # off loopback without a token: the error names both
    ('catheter_console', 'token', 'short'), ('catheter_console', 'scene', 'heart'),
    ('catheter_console', 'estop_service', ''),
]


def _refused(context, tmp_path, node, name, value):
    factory = NODES[node][0]
    with pytest.raises(ConfigurationError) as refused:
        made = factory(context, {name: value}, tmp_path)
        made.destroy_node()   # only reached when it was not refused: the test fails
    assert re.search(rf'\b{name}\b', str(refused.value)), \
        f'{node} refused {name} = {value!r} without naming it: {refused.value}'


@pytest.mark.parametrize('node, name, value', list(generated_cases()))
def test_every_parameter_with_a_wrong_type_or_out_of_range_is_refused_naming_it(
        context, tmp_path, node, name, value):
    _refused(context, tmp_path, node, name, value)


@pytest.mark.parametrize('node, name, value', CHOSEN,
                         ids=[f'{n}-{p}-{i}' for i, (n, p, _) in enumerate(CHOSEN)])
def test_bad_values_a_range_cannot_say_are_refused_naming_them(context, tmp_path, node, name, value):
    _refused(context, tmp_path, node, name, value)


PROCESS_CASES = [
    ('driver_node', {'max_goal_step': 1.0}, 'max_goal_step'),
    ('kinematics_node', {'command_timeout': -1.0}, 'command_timeout'),
    ('sim_node', {'travel': 'wide'}, 'travel'),
    ('task_node', {'points_per_segment': 0}, 'points_per_segment'),
    ('joystick_node', {'mapping': ''}, 'mapping'),
    ('scripted_operator', {'rate': 0.0}, 'rate'),
    ('navigator_node', {'default_timeout': 0.0}, 'default_timeout'),
    ('catheter_console', {'host': '0.0.0.0'}, 'token'),
]


def test_a_bad_map_stops_the_navigator_with_exit_code_2_naming_the_field(graph, tmp_path):
    map_file = tmp_path / 'map.yaml'
    map_file.write_text(yaml.safe_dump({
        'name': 'bad', 'vessels': [{'name': 'aorta', 'start': [0, 0, 0], 'end': [0, 0, 0.2], 'radius': 0.01}],
        'branches': [{'name': 'renal', 'parent': 'aorta', 'height': 0.1, 'distal_angle_deg': 200.0,
                      'radius': 0.003, 'length': 0.08}]}))
    process = graph.start('navigator_node', params={'scene': str(map_file)}, expect_exit=True)
    assert process.wait(timeout=30.0) == 2, process.output()
    lines = [line for line in process.output().splitlines() if 'configuration error' in line]
    assert len(lines) == 1 and "'scene'" in lines[0] and 'branches[0] (renal).distal_angle_deg' in lines[0], \
        process.output()


def test_the_old_map_parameter_is_used_for_one_release_with_a_warn_naming_scene(graph):
    process = graph.start('navigator_node', params={'map': 'heart'}, expect_exit=True)
    assert process.wait(timeout=30.0) == 2, process.output()
    output = process.output()
    assert "parameter 'map' is renamed 'scene'" in output and "parameter 'map' (heart)" in output, output


@pytest.mark.parametrize('executable, params, named', PROCESS_CASES, ids=[c[0] for c in PROCESS_CASES])
def test_a_bad_parameter_stops_the_process_with_exit_code_2_and_a_line_naming_it(
        graph, executable, params, named):
    process = graph.start(executable, params=params, expect_exit=True)
    assert process.wait(timeout=30.0) == 2, process.output()
    lines = [line for line in process.output().splitlines() if 'configuration error' in line]
    assert len(lines) == 1 and f"'{named}'" in lines[0], process.output()


# --- calibration files ---------------------------------------------------------------------

GOOD = {'version': 1, 'operating_mode': 'current_based_position',
        'actuators': {n: {'id': i + 1, 'zero_ticks': 2048} for i, n in enumerate(NAMES)}}


def _with(change):
    document = yaml.safe_load(yaml.safe_dump(GOOD))
    change(document)
    return document


CALIBRATIONS = [
    ('missing file', None, 'no calibration file'),
    ('not yaml', '{: [', 'cannot read'),
    ('a list', [1, 2], 'top level'),
    ('version', lambda d: d.update(version=2), 'version'),
    ('no version', lambda d: d.pop('version'), 'version'),
    ('operating mode', lambda d: d.update(operating_mode='extended_position'), 'operating_mode'),
    ('actuators a list', lambda d: d.update(actuators=[1]), 'actuators'),
    ('actuator missing', lambda d: d['actuators'].pop('rack_3'), 'actuators.rack_3'),
    ('actuator not a mapping', lambda d: d['actuators'].update(rack_2=5), 'actuators.rack_2'),
    ('id of another servo', lambda d: d['actuators']['rack_4'].update(id=9), 'actuators.rack_4.id'),
    ('id a string', lambda d: d['actuators']['rack_1'].update(id='one'), 'actuators.rack_1.id'),
    ('id a bool', lambda d: d['actuators']['rack_1'].update(id=True), 'actuators.rack_1.id'),
    ('zero ticks a float', lambda d: d['actuators']['rack_2'].update(zero_ticks=2048.5),
     'actuators.rack_2.zero_ticks'),
    ('zero ticks missing', lambda d: d['actuators']['rack_3'].pop('zero_ticks'),
     'actuators.rack_3.zero_ticks'),
]


def _write(tmp_path, content):
    path = tmp_path / 'calibration.yaml'
    if content is None:
        return path
    if isinstance(content, str):
        path.write_text(content)
    else:
        document = content if not callable(content) else _with(content)
        path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize('what, content, field', CALIBRATIONS, ids=[c[0] for c in CALIBRATIONS])
def test_a_bad_calibration_file_is_refused_naming_the_file_and_the_field(tmp_path, what, content,
                                                                         field):
    path = _write(tmp_path, content)
    with pytest.raises(CalibrationError) as refused:
        load_calibration(str(path), NAMES, [1, 2, 3, 4], 'current_based_position')
    assert str(path) in str(refused.value) and field in str(refused.value), str(refused.value)


@pytest.mark.parametrize('what, content, field', CALIBRATIONS[3:], ids=[c[0] for c in CALIBRATIONS[3:]])
def test_the_driver_with_a_bad_calibration_file_refuses_to_enable_naming_the_field(
        context, tmp_path, what, content, field):
    path = _write(tmp_path, content)
    node = _driver(context, {'calibration_file': str(path)}, tmp_path)
    try:
        assert not node.core.calibrated and field in node.core.calibration_problem
        ok, message = node.core.enable(True)
        assert not ok and field in message, message
    finally:
        node.destroy_node()
