"""Scenes, task evaluation (the lumen rule and wall maxima of a physical shape too) and branch-entry
planning on known configurations."""

import math

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.lumen import branch_entered
from catheter_navigation.planning import covering_graft, graft_crossings, local_tangent, plan_branch_entry
from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_bringup.scoring.tasks import (WALL_TOLERANCE, TaskTracker, backbone_wall_depth, entered_branches,
                                       ring_crossed)
from tests.navigation.curved_scenes import curved_scene, renal_graft


@pytest.fixture(scope='module')
def model():
    return CatheterModel(default())


@pytest.fixture(scope='module')
def aorta():
    return load_scene('cranial_phantom')


def tip_of(model, q, insertion):
    tip = model.forward_kinematics(q, insertion)[-1]
    return tip[:3, 3], tip[:3, 2]


def test_bundled_scenes_carry_the_papers_geometry(aorta):
    rings = load_scene('rings')
    centers = np.array([r.center for r in rings.rings])
    np.testing.assert_allclose(np.diff(centers[:, 2]), [0.10, 0.10])       # 10 cm apart
    assert centers[1, 0] - centers[0, 0] == pytest.approx(-0.03)            # 3 cm lower
    assert math.hypot(*centers[1, :2]) == pytest.approx(math.hypot(0.03, 0.025))
    assert centers[1, 1] == pytest.approx(0.025)                            # 2.5 cm aside
    # a bench phantom: the paper's angles, measured from the cranial aorta (the turn from the groin)
    turns = {b.name: math.degrees(b.turn) for b in aorta.branches}
    assert turns['left_renal'] == pytest.approx(64.1) and turns['right_renal'] == pytest.approx(64.1)
    assert turns['superior_mesenteric'] == pytest.approx(51.5)
    assert math.degrees(next(b for b in aorta.branches if b.name == 'left_iliac').distal_angle) == pytest.approx(40.5)
    assert aorta.targets == ['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric']


@pytest.mark.parametrize('insertion', [-0.05, 0.0, 0.05, 0.1, 0.2])
def test_a_straight_catheter_enters_no_branch(model, aorta, insertion):
    tip, heading = tip_of(model, np.zeros(4), insertion)
    assert entered_branches(aorta, tip, heading) == []


@pytest.mark.parametrize('target', ['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric'])
def test_a_configuration_built_to_enter_a_branch_enters_it_and_only_it(model, aorta, target):
    branch = next(b for b in aorta.branches if b.name == target)
    q, insertion = plan_branch_entry(model, aorta, branch)
    assert np.all(model.bend_angles(q) <= model.max_bend)
    assert aorta.insertion_limits[0] <= insertion <= aorta.insertion_limits[1]
    tip, heading = tip_of(model, q, insertion)
    assert entered_branches(aorta, tip, heading) == [target]
    # Turned 30 degrees away from the branch, the same tip position does not count.
    normal = np.cross(heading, [1.0, 0.0, 0.0]) if abs(heading[0]) < 0.9 else np.cross(heading, [0.0, 1.0, 0.0])
    normal /= np.linalg.norm(normal)
    away = math.cos(math.radians(30)) * heading + math.sin(math.radians(30)) * normal
    assert not branch_entered(branch, tip, away, aorta.heading_tolerance)


def test_rings_count_only_when_passed_in_order_through_the_opening():
    scene = load_scene('rings')
    ring_1, ring_2, _ = scene.rings
    assert ring_crossed(ring_1, [0, 0, 0.14], [0, 0, 0.16])
    assert not ring_crossed(ring_1, [0, 0, 0.16], [0, 0, 0.14])          # backwards
    assert not ring_crossed(ring_1, [0.02, 0, 0.14], [0.02, 0, 0.16])    # outside the opening
    tracker = TaskTracker(scene)
    path = [[0, 0, 0.12], [0, 0, 0.16], [-0.03, 0.025, 0.24], [-0.03, 0.025, 0.26],
            [0, 0, 0.34], [0, 0, 0.36]]
    reached = [tracker.update(t, p, [0, 0, 1]) for t, p in enumerate(path)]
    assert reached == [[], ['ring_1'], [], ['ring_2'], [], ['ring_3']]
    assert tracker.done and tracker.reached == {'ring_1': 1, 'ring_2': 3, 'ring_3': 5}
    skipping = TaskTracker(scene)
    for t, p in enumerate([[0, 0, 0.12], [0, 0, 0.16], [0, 0, 0.24], [0, 0, 0.26], [0, 0, 0.34], [0, 0, 0.36]]):
        skipping.update(t, p, [0, 0, 1])
    assert list(skipping.reached) == ['ring_1']  # ring_2 missed, so ring_3 does not count


@pytest.mark.parametrize('change, match', [
    ({'name': ''}, 'name'),
    ({'rings': [{'center': [0, 0], 'inner_radius': 0.01}]}, r'rings\[0\].center'),
    ({'rings': [{'center': [0, 0, 0.1], 'inner_radius': -1}]}, r'rings\[0\].inner_radius'),
    ({'branches': [{'parent': 'heart', 'height': 0, 'distal_angle_deg': 120, 'radius': 0.003,
                    'length': 0.05}]}, r'branches\[0\] \(branch_1\).parent'),
    ({'vessels': [{'start': [0, 0, 0], 'end': [0, 0, 0.1], 'radius': 0.01, 'colour': 'red'}]}, 'unknown key'),
    ({'insertion_limits': [0.2, 0.1]}, 'insertion_limits'),
])
def test_a_bad_scene_is_refused_naming_the_field(change, match):
    data = {'name': 'test', **change}
    with pytest.raises(ValueError, match=match):
        scene_from_dict(data)


# -- physical shapes (sim_node's physics backend): the lumen rule and the wall maxima ----------

def lumen_backbone(scene, name, depth=0.02, points=40):
    """A centreline that stays in the lumen: up the aorta's axis to the branch's origin, then along
    the branch's axis to ``depth`` (m) past its ostium; and the tip's heading (the branch axis)."""
    branch = next(b for b in scene.branches if b.name == name)
    up = np.linspace(0.0, 1.0, points // 2)[:, None] * branch.origin
    along = branch.origin + np.linspace(0.0, branch.ostium + depth, points // 2)[1:, None] * branch.direction
    return np.vstack([up, along]), branch.direction


def test_a_physical_backbone_in_the_lumen_enters_the_branch(aorta):
    backbone, heading = lumen_backbone(aorta, 'left_renal')
    tracker = TaskTracker(aorta)
    assert tracker.update(0.5, backbone[-1], heading, backbone, penetration=0.0) == ['left_renal']
    assert tracker.inside == ['left_renal'] and tracker.reached == {'left_renal': 0.5}


def test_a_backbone_through_the_aortic_wall_does_not_count(model, aorta):
    # The free-space pose planned to put the tip in the left renal bends 9 mm through the
    # aortic wall on the way (the model knows no walls): the tip alone counts it, the lumen rule not.
    q, insertion = plan_branch_entry(model, aorta, aorta.branches[0])
    tip, heading = tip_of(model, q, insertion)
    backbone = model.backbone_points(q, 20, insertion)
    assert backbone_wall_depth(aorta, backbone) > 0.005
    physical = TaskTracker(aorta)
    assert physical.update(0.0, tip, heading, backbone, penetration=0.0) == []
    assert physical.inside == [] and not physical.reached
    kinematic = TaskTracker(aorta)
    assert kinematic.update(0.0, tip, heading) == ['left_renal']


@pytest.mark.parametrize('out, counts', [(0.0005, True), (0.0015, False)])
def test_a_backbone_point_may_be_a_millimetre_into_the_wall(aorta, out, counts):
    backbone, heading = lumen_backbone(aorta, 'left_renal')
    backbone[5] = [aorta.vessels[0].radius + out, 0.0, backbone[5][2]]   # pushed sideways, into the wall
    assert backbone_wall_depth(aorta, backbone) == pytest.approx(out)
    reached = TaskTracker(aorta).update(0.0, backbone[-1], heading, backbone, penetration=0.0)
    assert reached == (['left_renal'] if counts else [])


def test_a_deep_contact_penetration_holds_a_target_back_until_it_is_shallow(aorta):
    backbone, heading = lumen_backbone(aorta, 'left_renal')
    tracker = TaskTracker(aorta)
    assert tracker.update(0.0, backbone[-1], heading, backbone, penetration=2 * WALL_TOLERANCE) == []
    assert tracker.inside == []
    assert tracker.update(0.1, backbone[-1], heading, backbone, penetration=WALL_TOLERANCE) == ['left_renal']
    # No contact_state known (a shape without contact sensing): the backbone alone decides.
    assert TaskTracker(aorta).update(0.0, backbone[-1], heading, backbone, penetration=None) == ['left_renal']


def test_rings_keep_only_the_penetration_rule():
    # A ring has no lumen: a backbone outside the vessel around it does not hold it back.
    scene = scene_from_dict({'name': 'tube_and_ring',
                             'vessels': [{'name': 'tube', 'start': [0, 0, 0], 'end': [0, 0, 0.3], 'radius': 0.01}],
                             'rings': [{'name': 'ring', 'center': [0, 0, 0.15], 'inner_radius': 0.008}]})
    outside = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.08], [0.0, 0.0, 0.16]])
    assert backbone_wall_depth(scene, outside) > 0.01
    deep = TaskTracker(scene)
    deep.update(0.0, [0, 0, 0.14], [0, 0, 1], outside, penetration=0.002)
    assert deep.update(1.0, [0, 0, 0.16], [0, 0, 1], outside, penetration=0.002) == []
    clear = TaskTracker(scene)
    clear.update(0.0, [0, 0, 0.14], [0, 0, 1], outside, penetration=0.0)
    assert clear.update(1.0, [0, 0, 0.16], [0, 0, 1], outside, penetration=0.0) == ['ring']


def test_each_target_keeps_the_largest_force_and_deepest_penetration_on_the_way_to_it(aorta):
    tracker = TaskTracker(aorta)
    assert [tracker.wall_maxima(name) for name in tracker.targets] == [(0.0, 0.0)] * 4
    for force, penetration in [(0.2, 0.0001), (0.5, 0.0003), (0.3, 0.0002)]:   # N, m
        tracker.record_contact(force, penetration)
    left, heading = lumen_backbone(aorta, 'left_renal')
    tracker.update(1.0, left[-1], heading, left, penetration=0.0002)
    assert tracker.wall_maxima('left_renal') == (0.5, 0.0003)
    assert tracker.wall_maxima('right_renal') == (0.0, 0.0)   # a new leg starts at the target reached
    tracker.record_contact(0.1, 0.0008)
    tracker.record_contact(0.05, 0.0001)
    assert tracker.wall_maxima('left_renal') == (0.5, 0.0003)   # frozen once reached
    assert tracker.wall_maxima('right_renal') == tracker.wall_maxima('superior_mesenteric') == (0.1, 0.0008)
    right, heading = lumen_backbone(aorta, 'right_renal')
    tracker.update(2.0, right[-1], heading, right, penetration=0.0)
    assert tracker.wall_maxima('right_renal') == (0.1, 0.0008)
    assert tracker.wall_maxima('superior_mesenteric') == (0.0, 0.0)


# -- behind a stent graft: only through the fenestration --------------------------------------------

def _down_the_aorta_then(scene, branch_points, above=0.0, points=30):
    """A backbone down the curved aorta's centreline from the stage (from above) to ``above`` m of arc
    over the branch's origin, then through ``branch_points`` ((K, 3) m)."""
    aorta = scene.vessels[0].centreline
    branch = next(b for b in scene.branches if b.name == 'left_renal')
    (origin,), _ = aorta.project(branch.origin)
    down = aorta.at(np.linspace(aorta.length, origin + above, points))
    return np.vstack([down, branch_points])


@pytest.mark.parametrize('physical', [False, True])
def test_behind_a_graft_a_branch_counts_only_entered_through_its_fenestration(physical):
    scene = curved_scene('aorta', grafts=[renal_graft()])
    branch = next(b for b in scene.branches if b.name == 'left_renal')
    graft, hole = covering_graft(scene, branch)
    tip_s = branch.ostium + 0.02
    tip, heading = branch.point(tip_s), local_tangent(branch, tip_s)
    along_it = branch.point(np.linspace(0.0, tip_s, 20))
    through = _down_the_aorta_then(scene, along_it)
    # a shortcut: off the aorta 15 mm over the branch, straight to 5 mm past its ostium
    beside = _down_the_aorta_then(scene, branch.point(np.linspace(branch.ostium + 0.005, tip_s, 10)), above=0.015)
    (crossing,) = graft_crossings(graft, beside)
    assert np.linalg.norm(crossing - hole.centre) > 2 * hole.radius

    def counts(backbone, tracker_scene=scene):
        tracker = TaskTracker(tracker_scene)
        if physical:
            return tracker.update(1.0, tip, heading, backbone, penetration=0.0)
        return tracker.update(1.0, tip, heading, model_backbone=backbone)

    assert counts(through) == ['left_renal']
    assert counts(beside) == []
    covered = curved_scene('aorta', grafts=[renal_graft(fenestrated=False)])
    assert counts(through, covered) == []
    # the tip alone (no backbone at all): the fenestration is enough, a covered branch never counts
    assert TaskTracker(scene).update(1.0, tip, heading) == ['left_renal']
    assert TaskTracker(covered).update(1.0, tip, heading) == []
