"""tf2_msgs for the venv: built by make setup from tools/interfaces/tf2_msgs, the same
TFMessage as a Jazzy install's, and invisible to a colcon workspace and rosdep."""

import argparse
import json
import sys
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from catkin_pkg.packages import find_packages

from tools import bootstrap

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
SOURCE = ROOT / 'tools' / 'interfaces' / 'tf2_msgs'
# tf2_msgs/msg/TFMessage of ROS 2 Jazzy (`ros2 topic info -v /tf` on a Jazzy install)
JAZZY_TF_MESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def test_the_venvs_tfmessage_is_jazzys():
    from tf2_msgs.msg import TFMessage
    assert TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'}
    description = Path(get_package_share_directory('tf2_msgs')) / 'msg' / 'TFMessage.json'
    hashes = {h['type_name']: h['hash_string'] for h in json.loads(description.read_text())['type_hashes']}
    assert hashes['tf2_msgs/msg/TFMessage'] == JAZZY_TF_MESSAGE_HASH


def test_bootstrap_builds_it_with_catheter_msgs_through_one_step():
    sources = [source for _, source in bootstrap.INTERFACE_PACKAGES]
    assert sources == [ROOT / 'catheter_msgs', SOURCE]
    steps = [step for step, _ in bootstrap.INTERFACE_PACKAGES]
    assert len(set(steps)) == len(steps)
    for step in steps:
        assert (VENV / '.catheter-setup' / step).is_file(), step  # built, and stamped


def _colcon_packages(base_path):
    """The package names colcon's crawl finds under ``base_path`` (what `colcon build` would build)."""
    from colcon_core.package_discovery import add_package_discovery_arguments, discover_packages
    from colcon_core.package_identification import get_package_identification_extensions
    parser = argparse.ArgumentParser()
    add_package_discovery_arguments(parser)
    arguments = parser.parse_args(['--base-paths', str(base_path)])
    return {d.name for d in discover_packages(arguments, get_package_identification_extensions())}


def _rosdep_packages(base_path):
    """The package names `rosdep install --from-paths` finds (it crawls with catkin_pkg)."""
    return {package.name for package in find_packages(str(base_path)).values()}


def test_colcon_and_rosdep_skip_tools():
    for marker in ('COLCON_IGNORE', 'AMENT_IGNORE', 'CATKIN_IGNORE'):
        assert (ROOT / 'tools' / marker).is_file(), marker
    for crawl in (_colcon_packages, _rosdep_packages):
        assert 'tf2_msgs' not in crawl(ROOT), crawl.__name__
        assert 'catheter_kinematics' in crawl(ROOT), crawl.__name__
        # below the markers the package is there: it is they that hide it
        assert crawl(SOURCE.parent) == {'tf2_msgs'}, crawl.__name__
