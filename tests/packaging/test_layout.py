"""The layering of the packages, read from their code and package.xml files.

catheter_common is node plumbing (no model, no hardware); catheter_driver,
catheter_teleop, catheter_bags and catheter_link (the operator link) stand on catheter_common and catheter_msgs
only; catheter_harness (processes and a private node) on no other package;
catheter_kinematics is the model, the controller and its node;
catheter_navigation (vessel maps, the cannulate action) stands on the model,
never on the simulator; catheter_console (the operator's page) stands on
navigation and teleop, never on the simulator; catheter_sim (the simulated
handle and the physics) on the model and the vessel maps only, never on what
starts a graph; catheter_bringup (the demo, the scripted clinician, the task
scoring) on navigation and the harness, and starts the simulator as a
process, never importing it; catheter_evaluation (make eval) stands on top,
on the physics and the bring-up's scripted clinician. No cycle between
packages, and every package.xml names the catheter packages its code imports.
"""

import ast
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

from tools import bootstrap

ROOT = Path(__file__).resolve().parents[2]
PYTHON_PACKAGES = bootstrap.PYTHON_PACKAGES
PACKAGES = ('catheter_msgs',) + PYTHON_PACKAGES


def imported_modules(path):
    """Every module name a Python file imports, at any depth (functions included)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def package_imports(package):
    """module file -> the top-level names it imports, for every module of ``package``."""
    return {path: {name.split('.')[0] for name in imported_modules(path)}
            for path in sorted((ROOT / package / package).rglob('*.py'))}


def declared_dependencies(package):
    """The names of a package.xml's depend / exec_depend / build_depend entries."""
    root = ElementTree.parse(ROOT / package / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_depend', 'build_export_depend', 'test_depend')
    return {element.text.strip() for tag in tags for element in root.iter(tag)}


def catheter_imports(package):
    """The other catheter packages that ``package``'s code imports."""
    return {name for names in package_imports(package).values() for name in names
            if name in PACKAGES and name != package}


def test_every_package_is_an_ament_package():
    for package in PACKAGES:
        assert (ROOT / package / 'package.xml').is_file(), package
    for package in PYTHON_PACKAGES:
        assert (ROOT / package / 'setup.py').is_file(), package
        assert (ROOT / package / 'resource' / package).is_file(), package


@pytest.mark.parametrize('package', ['catheter_driver', 'catheter_teleop', 'catheter_bags', 'catheter_link'])
def test_driver_teleop_and_bags_stand_on_common_and_msgs_only(package):
    assert catheter_imports(package) <= {'catheter_common', 'catheter_msgs'}
    assert 'catheter_kinematics' not in declared_dependencies(package)


def test_the_harness_stands_on_no_other_package():
    assert catheter_imports('catheter_harness') == set()


def test_navigation_stands_on_the_model_not_on_the_simulator():
    assert catheter_imports('catheter_navigation') <= {'catheter_common', 'catheter_msgs', 'catheter_kinematics'}
    assert 'catheter_sim' not in declared_dependencies('catheter_navigation')


def test_the_console_stands_on_navigation_and_teleop_not_on_the_simulator():
    # the operator's: for a real handle as much as for the simulator
    assert catheter_imports('catheter_console') <= {'catheter_common', 'catheter_msgs', 'catheter_kinematics',
                                                    'catheter_navigation', 'catheter_teleop'}
    assert 'catheter_sim' not in declared_dependencies('catheter_console')
    for package in PYTHON_PACKAGES:   # nothing imports the console: it is a page, not a library
        assert package == 'catheter_console' or 'catheter_console' not in catheter_imports(package), package


def test_the_simulator_is_only_the_simulator():
    # the handle and the physics: nothing that starts a graph, scores a session or evaluates
    assert catheter_imports('catheter_sim') <= {'catheter_common', 'catheter_msgs', 'catheter_kinematics',
                                                'catheter_navigation'}
    rooms = {path.parent.name for path in (ROOT / 'catheter_sim' / 'catheter_sim').rglob('*.py')}
    assert rooms <= {'catheter_sim', 'handle', 'physics'}, sorted(rooms)


def test_the_bringup_starts_the_simulator_but_never_imports_it():
    assert catheter_imports('catheter_bringup') <= {'catheter_common', 'catheter_msgs', 'catheter_kinematics',
                                                    'catheter_navigation', 'catheter_harness'}
    assert 'catheter_sim' in declared_dependencies('catheter_bringup')   # exec_depend: the demo runs sim_node


def test_the_evaluation_stands_on_top_and_nothing_stands_on_it():
    assert catheter_imports('catheter_evaluation') <= {'catheter_common', 'catheter_msgs', 'catheter_kinematics',
                                                       'catheter_navigation', 'catheter_sim', 'catheter_bringup'}
    for package in PYTHON_PACKAGES:
        assert package == 'catheter_evaluation' or 'catheter_evaluation' not in catheter_imports(package), package


def test_common_imports_no_model_and_no_other_catheter_package():
    for path, names in package_imports('catheter_common').items():
        others = {n for n in names if n.startswith('catheter_') and n != 'catheter_common'}
        assert others <= {'catheter_msgs'}, f'{path.relative_to(ROOT)} imports {sorted(others)}'
    assert not {'catheter_kinematics', 'catheter_driver', 'catheter_teleop', 'catheter_sim'} \
        & declared_dependencies('catheter_common')


def test_package_xml_names_every_catheter_package_the_code_imports():
    for package in PYTHON_PACKAGES:
        missing = catheter_imports(package) - declared_dependencies(package)
        assert not missing, f'{package}/package.xml does not name {sorted(missing)}'


def test_no_import_cycle_between_packages():
    graph = {package: catheter_imports(package) for package in PYTHON_PACKAGES}
    done, path = set(), []

    def visit(package):
        if package in path:
            raise AssertionError('import cycle: ' + ' -> '.join(path[path.index(package):] + [package]))
        if package in done:
            return
        path.append(package)
        for dependency in sorted(graph.get(package, ())):
            visit(dependency)
        path.pop()
        done.add(package)

    for package in PYTHON_PACKAGES:
        visit(package)


def test_pure_modules_import_no_rclpy():
    """The logic the nodes adapt is testable without ROS: these modules never import rclpy."""
    pure = {
        'catheter_common': ['names.py', 'joint_command.py', 'config_files.py', 'catheter_state.py', 'tls.py'],
        'catheter_kinematics': ['model.py', 'control.py', 'loop.py', 'robot.py', 'insertion.py',
                                'inverse.py', 'frames.py', 'link_quality.py'],
        'catheter_driver': ['control_table.py', 'units.py', 'protocol.py', 'emulator.py',
                            'driver_core.py', 'calibration.py', 'faults.py', 'backoff.py'],
        'catheter_teleop': ['commands.py', 'gamepad.py', 'mapping.py', 'pad.py', 'shaping.py', 'js_event.py',
                            'handover.py', 'keyboard.py', 'device.py', 'fake_pad.py'],
        'catheter_navigation': ['vessel_map.py', 'lumen.py', 'planning.py', 'steering.py', 'cannulation.py',
                                'goal_record.py', 'scene_import.py', 'import_scene.py', 'access_path.py',
                                'approach.py'],
        'catheter_sim': ['handle/rack_dynamics.py', 'physics/simulation.py', 'physics/walls.py',
                         'physics/engine.py', 'physics/tracker.py'],
        'catheter_bringup': ['scoring/tasks.py', 'scripted/scripted_operator.py', 'figure.py', 'access_plan.py'],
        'catheter_evaluation': [p.name for p in (ROOT / 'catheter_evaluation' / 'catheter_evaluation').glob('*.py')],
        'catheter_bags': ['playback.py', 'recovery.py'],
        'catheter_harness': ['processes.py', 'domains.py', 'waiting.py', 'browser.py'],
        'catheter_console': ['access.py', 'views.py', 'state.py', 'controls.py', 'server.py'],
        'catheter_link': ['certs.py', 'relay.py', 'session_config.py', 'contract.py'],
    }
    for package, files in pure.items():
        for name in files:
            path = ROOT / package / package / name
            imports = {n.split('.')[0] for n in imported_modules(path)}
            assert 'rclpy' not in imports, f'{path.relative_to(ROOT)} imports rclpy'
