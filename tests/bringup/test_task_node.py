"""task_node as a process: evaluates the scene from catheter_state, or from the physical backbone and
contact_state when they come, publishes progress and markers, refuses bad input."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from visualization_msgs.msg import MarkerArray

from catheter_common.qos import STATE_QOS
from catheter_kinematics.model import CatheterModel, quaternion_from_rotation
from catheter_kinematics.robot import default
from catheter_msgs.msg import CatheterState, ContactState, SegmentState, TaskProgress
from catheter_navigation.planning import plan_branch_entry
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.scoring import task_node as task_node_module
from catheter_bringup.scoring.markers import quaternion_z_to
from tests.bringup.test_tasks import lumen_backbone


def catheter_state(q, insertion):
    message = CatheterState(mode=CatheterState.MODE_HOLD, insertion_measured=float(insertion))
    message.header.frame_id = 'catheter_base'
    message.measured = [SegmentState(u=float(q[2 * i]), v=float(q[2 * i + 1]), length=0.05) for i in range(len(q) // 2)]
    message.commanded = message.measured
    return message


def backbone_path(points, tip_quaternion, frame='catheter_base'):
    """A ``backbone`` as sim_node publishes it: poses base to tip, the tip's orientation (x, y, z, w)."""
    message = Path()
    message.header.frame_id = frame
    for i, point in enumerate(points):
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(c) for c in point)
        x, y, z, w = tip_quaternion if i == len(points) - 1 else (0.0, 0.0, 0.0, 1.0)
        pose.pose.orientation.x, pose.pose.orientation.y = float(x), float(y)
        pose.pose.orientation.z, pose.pose.orientation.w = float(z), float(w)
        message.poses.append(pose)
    return message


def contact_state(max_force=0.0, max_penetration=0.0, frame='catheter_base'):
    message = ContactState(total_force=max_force, max_force=max_force, max_penetration=max_penetration)
    message.header.frame_id = frame
    return message


@pytest.fixture
def task_node(graph, probe):
    graph.start('task_node', params={'scene': 'cranial_phantom', 'rate': 20.0})
    progress = probe.collect('task_progress', TaskProgress, qos=STATE_QOS)
    markers = probe.collect('visualization', MarkerArray, qos=STATE_QOS)
    states = probe.publisher('catheter_state', CatheterState, qos=STATE_QOS)
    probe.wait_for_subscribers('catheter_state', timeout=20.0)
    return progress, markers, states


def test_straight_catheter_reaches_nothing_then_the_planned_pose_enters_the_left_renal(task_node, probe):
    progress, markers, states = task_node
    states.publish(catheter_state([0.0] * 4, 0.05))
    first = progress.wait_for(timeout=10.0, what='task_progress')
    assert list(first.targets) == ['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric']
    assert not any(first.reached) and not first.done and list(first.inside) == []
    scene = load_scene('cranial_phantom')
    model = CatheterModel(default())
    q, insertion = plan_branch_entry(model, scene, scene.branches[0])
    states.publish(catheter_state(q, insertion))
    entered = progress.wait_for(lambda m: m.reached[0], timeout=10.0, what='left_renal reached')
    assert list(entered.reached) == [True, False, False, False]
    assert list(entered.inside) == ['left_renal']
    assert math.isfinite(entered.reached_after[0]) and math.isnan(entered.reached_after[1])
    view = markers.wait_for(timeout=5.0).markers
    assert {m.ns for m in view} == {'scene', 'backbone', 'tip'}
    assert all(m.header.frame_id == 'catheter_base' for m in view)


@pytest.fixture
def physical_inputs(task_node, probe):
    backbones = probe.publisher('backbone', Path, qos=STATE_QOS)
    contacts = probe.publisher('contact_state', ContactState, qos=STATE_QOS)
    probe.wait_for_subscribers('backbone', timeout=20.0)
    probe.wait_for_subscribers('contact_state', timeout=20.0)
    return backbones, contacts


def test_a_physical_backbone_is_scored_with_the_lumen_rule_and_the_wall_contacts(task_node, physical_inputs, probe):
    progress, markers, states = task_node
    backbones, contacts = physical_inputs
    scene = load_scene('cranial_phantom')
    model = CatheterModel(default())
    # The model's free-space pose for the left renal: its tip is in the branch, but the backbone
    # crosses the aortic wall on the way. Once physical, a catheter_state saying the same is ignored.
    q, insertion = plan_branch_entry(model, scene, scene.branches[0])
    contacts.publish(contact_state(max_force=0.4, max_penetration=0.0004))
    tip = model.forward_kinematics(q, insertion)[-1]
    backbones.publish(backbone_path(model.backbone_points(q, 20, insertion), quaternion_from_rotation(tip[:3, :3])))
    physical = progress.wait_for(lambda m: m.physical, timeout=10.0, what='a physical task_progress')
    assert not any(physical.reached) and list(physical.inside) == []
    states.publish(catheter_state(q, insertion))
    probe.spin_for(0.5)   # ten ticks with it
    later = progress.wait_for(timeout=3.0, what='the next task_progress')
    assert later.physical and not any(later.reached)
    points, heading = lumen_backbone(scene, 'left_renal')
    quaternion = quaternion_z_to(heading)
    inside = backbone_path(points, (quaternion.x, quaternion.y, quaternion.z, quaternion.w))
    backbones.publish(inside)
    entered = progress.wait_for(lambda m: m.reached[0], timeout=10.0, what='left_renal reached physically')
    assert entered.physical and list(entered.reached) == [True, False, False, False]
    assert list(entered.inside) == ['left_renal']
    assert list(entered.max_wall_force) == pytest.approx([0.4, 0.0, 0.0, 0.0])
    assert list(entered.max_penetration) == pytest.approx([0.0004, 0.0, 0.0, 0.0])
    view = markers.wait_for(lambda m: any(k.ns == 'backbone' and len(k.points) == len(points) for k in m.markers),
                            timeout=5.0, what='the physical backbone drawn').markers
    strip = next(k for k in view if k.ns == 'backbone' and k.points)
    np.testing.assert_allclose([(p.x, p.y, p.z) for p in strip.points], points, atol=1e-12)


def test_a_deep_contact_holds_the_target_back(task_node, physical_inputs, probe):
    progress, _, states = task_node
    backbones, contacts = physical_inputs
    points, heading = lumen_backbone(load_scene('cranial_phantom'), 'left_renal')
    quaternion = quaternion_z_to(heading)
    contacts.publish(contact_state(max_force=2.0, max_penetration=0.003))   # 3 mm into a wall
    probe.spin_for(0.5)   # taken before the backbone comes (a backbone alone, no contact known, would count)
    backbones.publish(backbone_path(points, (quaternion.x, quaternion.y, quaternion.z, quaternion.w)))
    held = progress.wait_for(lambda m: m.physical, timeout=10.0, what='a physical task_progress')
    assert not any(held.reached)
    assert held.max_wall_force[0] == pytest.approx(2.0) and held.max_penetration[0] == pytest.approx(0.003)
    contacts.publish(contact_state(max_force=0.1, max_penetration=0.0002))
    entered = progress.wait_for(lambda m: m.reached[0], timeout=10.0, what='left_renal once the contact eased')
    assert entered.max_wall_force[0] == pytest.approx(2.0)   # the largest on the way there


def test_a_bad_backbone_or_contact_state_is_refused_and_scoring_goes_on(graph, task_node, physical_inputs, probe):
    progress, _, states = task_node
    backbones, contacts = physical_inputs
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    states.publish(catheter_state([0.0] * 4, 0.05))
    progress.wait_for(timeout=10.0, what='task_progress')
    points, heading = lumen_backbone(load_scene('cranial_phantom'), 'left_renal')
    q = quaternion_z_to(heading)
    tip = (q.x, q.y, q.z, q.w)
    nan = points.copy()
    nan[3, 1] = math.nan
    bad = [('backbone', backbones, backbone_path(nan, tip), 'not finite'),
           ('backbone', backbones, backbone_path(points, tip, frame='world'), "frame 'world'"),
           ('backbone', backbones, Path(header=backbone_path(points, tip).header), '0 poses'),
           ('backbone', backbones, backbone_path(points, (0.0, 0.0, 0.0, 0.0)), 'no unit quaternion'),
           ('contact_state', contacts, contact_state(max_force=math.nan), 'not finite'),
           ('contact_state', contacts, contact_state(frame='world'), "frame 'world'")]
    for topic, publisher, message, reason in bad:
        publisher.publish(message)
        diagnostics.wait_for(lambda m: any(s.level == DiagnosticStatus.WARN and s.name.endswith(f'input {topic}')
                                           and reason in s.message for s in m.status),
                             timeout=5.0, what=f'a WARN diagnostic of {topic} saying {reason!r}')
    progress.clear()
    still = progress.wait_for(timeout=3.0, what='task_progress after the refusals')
    assert not still.physical and not any(still.reached)   # nothing bad was taken
    backbones.publish(backbone_path(points, tip))
    entered = progress.wait_for(lambda m: m.reached[0], timeout=10.0, what='left_renal from a good backbone')
    assert entered.physical


def waiting_state(segments=0):
    """kinematics_node's catheter_state before the first joint_states (no measured segments)."""
    message = catheter_state([0.0] * (2 * segments), 0.0)
    message.mode = CatheterState.MODE_WAITING
    return message


def test_only_a_state_without_measurements_measures_nothing_yet():
    assert task_node_module.measures_nothing_yet(waiting_state())
    assert not task_node_module.measures_nothing_yet(waiting_state(segments=3))   # waiting, yet a shape
    assert not task_node_module.measures_nothing_yet(catheter_state([], 0.0))     # holding, yet no shape


def test_a_waiting_catheter_state_is_skipped_quietly_and_a_real_mismatch_is_still_refused(graph, task_node, probe):
    progress, markers, states = task_node
    diagnostics = probe.collect('diagnostics', DiagnosticArray)

    def input_status(message):
        return next((s for s in message.status if s.name.endswith('input catheter_state')), None)

    for _ in range(3):   # as kinematics_node says it, once a diagnostics period, before joint_states
        states.publish(waiting_state())
        probe.spin_for(0.2)
    states.publish(catheter_state([0.0] * 4, 0.05))   # after the waiting ones (one publisher: in order)
    markers.wait_for(timeout=10.0, what='the first good catheter_state drawn')
    diagnostics.clear()
    summary = input_status(diagnostics.wait_for(input_status, timeout=5.0, what="task_node's input summary"))
    assert summary.level == DiagnosticStatus.OK, summary.message
    assert 'refused' not in graph.processes[0].output()

    for message, reason in [(catheter_state([0.0] * 2, 0.05), '1 measured segments for 2'),
                            (waiting_state(segments=3), '3 measured segments for 2')]:
        states.publish(message)
        diagnostics.wait_for(lambda m: input_status(m) is not None and input_status(m).level == DiagnosticStatus.WARN
                             and reason in input_status(m).message, timeout=5.0,
                             what=f'a WARN diagnostic of catheter_state saying {reason!r}')


def test_an_unknown_scene_fails_fast_naming_the_parameter(graph):
    process = graph.start('task_node', params={'scene': 'heart'}, expect_exit=True)
    assert process.wait(timeout=20.0) == 2
    assert "parameter 'scene'" in process.output()


def test_an_access_the_scene_does_not_allow_fails_fast_naming_the_parameter(graph):
    process = graph.start('task_node', params={'scene': 'cranial_phantom', 'access': 'aorta'}, expect_exit=True)
    assert process.wait(timeout=20.0) == 2
    assert "parameter 'access'" in process.output() and "['left_iliac']" in process.output()
