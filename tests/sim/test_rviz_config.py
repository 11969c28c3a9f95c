"""catheter_sim/config/catheter.rviz: an rviz2 config of the catheter's frames and task_node's markers.

rviz2 is not on PyPI, so this reads the file as rviz2 does (YAML) and checks
what it must say against the stack's own names and QoS.
"""

from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from catheter_common.names import FRAME_BASE, FRAME_INSERTION, FRAME_TIP, segment_tip_frame
from catheter_common.qos import STATE_QOS
from catheter_bringup.scoring import markers

CONFIG = Path(__file__).resolve().parents[2] / 'catheter_sim' / 'config' / 'catheter.rviz'
MARKER_NAMESPACES = {'scene', 'backbone', 'tip'}  # catheter_bringup.scoring.markers's docstring

# rviz2's spelling of the QoS policies in a display's Topic property
DURABILITY = {DurabilityPolicy.TRANSIENT_LOCAL: 'Transient Local', DurabilityPolicy.VOLATILE: 'Volatile'}
RELIABILITY = {ReliabilityPolicy.RELIABLE: 'Reliable', ReliabilityPolicy.BEST_EFFORT: 'Best Effort'}


@pytest.fixture(scope='module')
def config():
    return yaml.safe_load(CONFIG.read_text())


def _displays(config, class_name):
    return [d for d in config['Visualization Manager']['Displays'] if d['Class'] == class_name]


def test_the_fixed_frame_is_the_catheter_base(config):
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == FRAME_BASE
    assert manager['Transformation']['Current']['Class'] == 'rviz_default_plugins/TF'
    assert {'Panels', 'Visualization Manager', 'Window Geometry'} <= set(config)


def test_a_tf_display_shows_the_frames_with_names_and_small_markers(config):
    [tf] = _displays(config, 'rviz_default_plugins/TF')
    assert tf['Enabled'] is True and tf['Value'] is True
    assert tf['Show Names'] is True and tf['Show Axes'] is True
    assert tf['Frames']['All Enabled'] is True
    assert 0 < tf['Marker Scale'] <= 0.2  # 0.1: axes of 1 cm, for segments of 5-7 cm
    # the tree it starts from is the one kinematics_node publishes (with a stage)
    tree, names = tf['Tree'], []
    while tree:
        [(name, tree)] = tree.items()
        names.append(name)
    assert names == [FRAME_BASE, FRAME_INSERTION, segment_tip_frame(1), segment_tip_frame(2), FRAME_TIP]


def _display_of(config, class_name, topic):
    [display] = [d for d in _displays(config, class_name) if d['Topic']['Value'] == topic]
    return display


def test_the_marker_display_reads_task_nodes_latched_visualization(config):
    display = _display_of(config, 'rviz_default_plugins/MarkerArray', '/visualization')
    topic = display['Topic']
    assert topic['Value'] == '/visualization'
    # task_node publishes with STATE_QOS: a volatile subscriber would miss the latched scene
    assert topic['Durability Policy'] == DURABILITY[STATE_QOS.durability] == 'Transient Local'
    assert topic['Reliability Policy'] == RELIABILITY[STATE_QOS.reliability]
    assert topic['History Policy'] == 'Keep Last' and topic['Depth'] >= 1
    assert set(display['Namespaces']) == MARKER_NAMESPACES
    assert all(display['Namespaces'].values())
    for namespace in MARKER_NAMESPACES:
        assert f'``{namespace}``' in markers.__doc__, namespace


@pytest.mark.parametrize('class_name, topic', [('rviz_default_plugins/Path', '/backbone'),
                                               ('rviz_default_plugins/MarkerArray', '/contact_markers')])
def test_the_physics_displays_read_sim_nodes_latched_shape_and_contacts(config, class_name, topic):
    topic_settings = _display_of(config, class_name, topic)['Topic']
    assert topic_settings['Durability Policy'] == DURABILITY[STATE_QOS.durability]
    assert topic_settings['Reliability Policy'] == RELIABILITY[STATE_QOS.reliability]


def test_a_grid_lies_in_the_catheter_base(config):
    [grid] = _displays(config, 'rviz_default_plugins/Grid')
    assert grid['Reference Frame'] == FRAME_BASE
    assert grid['Enabled'] is True


def test_it_is_installed_with_the_package():
    share = Path(get_package_share_directory('catheter_sim'))
    assert (share / 'config' / 'catheter.rviz').is_file()
