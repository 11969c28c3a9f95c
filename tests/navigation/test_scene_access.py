"""The access a node's scene is built for (catheter_navigation.scene_choice): navigator_node, task_node and
the scripted clinician take ``access`` beside ``scene`` and refuse one the scene does not allow, naming it."""

import pytest
import yaml
from rclpy.parameter import Parameter

from catheter_common.params import ConfigurationError
from catheter_navigation.navigator_node import NavigatorNode
from catheter_navigation.scene_choice import SceneChoiceError, access_wall_name, load_scene_for
from catheter_bringup.scoring.task_node import TaskNode
from catheter_bringup.scripted.scripted_operator_node import ScriptedOperatorNode
from tests.navigation.curved_scenes import curved_scene_data, with_tapering_radii


@pytest.fixture
def curved_file(tmp_path):
    path = tmp_path / 'scene_curved.yaml'
    path.write_text(yaml.safe_dump(with_tapering_radii(curved_scene_data())))
    return str(path)


def test_a_scene_is_built_for_the_access_named_or_the_files_first(curved_file):
    groin = load_scene_for(curved_file, '')
    assert groin.access == 'left_iliac' and not groin.access_from_above
    above = load_scene_for(curved_file, 'aorta')
    assert above.access == 'aorta' and above.access_from_above and above.insertion_limits == (0.0, 0.20)
    with pytest.raises(SceneChoiceError, match=r"'femoral' is not an access the scene curved allows "
                                               r"\(\['left_iliac', 'aorta'\]\)") as refused:
        load_scene_for(curved_file, 'femoral')
    assert refused.value.field == 'access'
    with pytest.raises(SceneChoiceError) as refused:
        load_scene_for('heart', 'aorta')
    assert refused.value.field == 'scene'
    with pytest.raises(SceneChoiceError, match='allows') as refused:
        load_scene_for('cranial_phantom', 'aorta')     # the bench phantom: from the groin only
    assert refused.value.field == 'access'


@pytest.mark.parametrize('node_class', [NavigatorNode, TaskNode, ScriptedOperatorNode])
def test_every_node_that_loads_the_scene_takes_the_access_and_refuses_a_bad_one_naming_it(
        context, curved_file, node_class):
    node = node_class(context=context, parameter_overrides=[Parameter('scene', value=curved_file),
                                                            Parameter('access', value='aorta')])
    try:
        scene = node.scene if hasattr(node, 'scene') else node.operator.scene
        assert scene.access == 'aorta' and scene.access_from_above
    finally:
        node.destroy_node()
    with pytest.raises(ConfigurationError, match=r"parameter 'access'.*'femoral' is not an access"):
        node_class(context=context, parameter_overrides=[Parameter('scene', value=curved_file),
                                                         Parameter('access', value='femoral')])


def test_the_wall_the_shaft_rests_on_is_the_access_branch_from_the_groin_and_the_vessels_access_part_from_above(
        curved_file):
    assert access_wall_name(load_scene_for(curved_file)) == 'left_iliac'
    assert access_wall_name(load_scene_for(curved_file, 'aorta')) == 'aorta_access'
    assert access_wall_name(load_scene_for('rings')) == ''
