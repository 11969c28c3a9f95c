"""The ``targets`` parameter of task_node and the scripted clinician (a session of the demo's, one access's
targets): only those are scored and steered into, in the scene's order; a name that is no target branch of
the scene stops the node naming ``targets`` (exit code 2). In process."""

import pytest
from rclpy.parameter import Parameter

from catheter_common.params import ConfigurationError
from catheter_bringup.scoring.task_node import TaskNode
from catheter_bringup.scripted.scripted_operator_node import ScriptedOperatorNode


def build(node_class, context, **params):
    node = node_class(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    node.destroy_node()
    return node


def test_only_the_sessions_targets_are_scored_and_steered_into(context):
    task = build(TaskNode, context, scene='aaa', access='aorta', targets='right_renal, left_renal')
    assert task.tracker.targets == ['left_renal', 'right_renal']
    operator = build(ScriptedOperatorNode, context, scene='aaa', access='aorta', targets='celiac_trunk')
    assert [w.target for w in operator.operator.waypoints] == ['celiac_trunk']
    every = build(TaskNode, context, scene='aaa', access='aorta')
    assert every.tracker.targets == every.scene.targets and len(every.scene.targets) == 5


@pytest.mark.parametrize('node_class', [TaskNode, ScriptedOperatorNode])
def test_a_name_that_is_no_target_stops_the_node_naming_targets(context, node_class):
    with pytest.raises(ConfigurationError, match=r"^parameter targets: \['renal'\] are not target branches"):
        build(node_class, context, scene='aaa', targets='renal')
    with pytest.raises(ConfigurationError, match='^parameter targets: .*twice'):
        build(node_class, context, scene='aaa', targets='left_renal,left_renal')
