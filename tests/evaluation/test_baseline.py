"""The baseline's plan (catheter_evaluation.baseline): the kinematic poses, less the targets none reaches."""

import math

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_evaluation import anatomies, shapes
from catheter_evaluation.baseline import baseline_plan
from catheter_evaluation.records import reason_kind
from catheter_navigation.cannulation import Outcome
from catheter_navigation.vessel_map import scene_from_dict

SEED = 7   # not the evaluation's default (2026)


def _one_cranial_renal():
    """Anatomy 1 of SEED (normal) but its left renal leaving cranially (125 deg from the caudal aorta): from the
    groin no kinematic pose enters the literature's caudal branches, but that one."""
    data = anatomies.scene_dict(anatomies.parameters(SEED, 1))
    aorta = data['vessels'][0]
    rows = [[*aorta['start'], aorta['radius']], [*aorta['end'], aorta['radius']]]
    left = next(b for b in data['branches'] if b['name'] == 'left_renal')
    left['centreline'] = shapes.branch_rows(rows, 0.11, 0.0, math.radians(125.0), 0.003, 0.07)
    return scene_from_dict(data)


def test_the_plan_leaves_out_the_targets_no_kinematic_pose_reaches_and_says_why():
    scene = _one_cranial_renal()
    waypoints, unreachable = baseline_plan(CatheterModel(default()), scene)
    assert list(unreachable) == ['right_renal', 'superior_mesenteric', 'inferior_mesenteric']
    assert reason_kind(Outcome.OUT_OF_REACH, unreachable['right_renal']) == 'no kinematic pose enters it'
    assert [w.target for w in waypoints] == ['left_renal']
    # the map itself keeps its targets: the navigator runs on it too
    assert [b.name for b in scene.branches if b.target] == list(anatomies.TARGETS)
