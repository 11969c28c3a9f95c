"""task_node as a process: evaluates the scene from catheter_state, publishes progress and markers."""

import math

import pytest
from visualization_msgs.msg import MarkerArray

from catheter_common.qos import STATE_QOS
from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_msgs.msg import CatheterState, SegmentState, TaskProgress
from catheter_sim.scenes.scene import load_scene
from catheter_sim.scripted.planning import plan_branch_entry


def catheter_state(q, insertion):
    message = CatheterState(mode=CatheterState.MODE_HOLD, insertion_measured=float(insertion))
    message.header.frame_id = 'catheter_base'
    message.measured = [SegmentState(u=float(q[2 * i]), v=float(q[2 * i + 1]), length=0.05) for i in range(len(q) // 2)]
    message.commanded = message.measured
    return message


@pytest.fixture
def task_node(graph, probe):
    graph.start('task_node', params={'scene': 'aorta', 'rate': 20.0})
    progress = probe.collect('task_progress', TaskProgress, qos=STATE_QOS)
    markers = probe.collect('visualization', MarkerArray, qos=STATE_QOS)
    states = probe.publisher('catheter_state', CatheterState, qos=STATE_QOS)
    probe.wait_for_subscribers('catheter_state', timeout=20.0)
    return progress, markers, states


def test_straight_catheter_reaches_nothing_then_the_planned_pose_enters_the_left_renal(task_node, probe):
    progress, markers, states = task_node
    states.publish(catheter_state([0.0] * 4, 0.05))
    first = progress.wait_for(timeout=10.0, what='task_progress')
    assert list(first.targets) == ['left_renal', 'right_renal', 'superior_mesenteric']
    assert not any(first.reached) and not first.done and list(first.inside) == []
    scene = load_scene('aorta')
    model = CatheterModel(default())
    q, insertion = plan_branch_entry(model, scene, scene.branches[0])
    states.publish(catheter_state(q, insertion))
    entered = progress.wait_for(lambda m: m.reached[0], timeout=10.0, what='left_renal reached')
    assert list(entered.reached) == [True, False, False]
    assert list(entered.inside) == ['left_renal']
    assert math.isfinite(entered.reached_after[0]) and math.isnan(entered.reached_after[1])
    view = markers.wait_for(timeout=5.0).markers
    assert {m.ns for m in view} == {'scene', 'backbone', 'tip'}
    assert all(m.header.frame_id == 'catheter_base' for m in view)


def test_an_unknown_scene_fails_fast_naming_the_parameter(graph):
    process = graph.start('task_node', params={'scene': 'heart'}, expect_exit=True)
    assert process.wait(timeout=20.0) == 2
    assert "parameter 'scene'" in process.output()
