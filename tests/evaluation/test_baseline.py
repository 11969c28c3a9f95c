"""The baseline's plan (catheter_evaluation.baseline): the kinematic poses, less the targets none reaches."""

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_evaluation import anatomies
from catheter_evaluation.baseline import baseline_plan
from catheter_evaluation.records import reason_kind
from catheter_navigation.cannulation import Outcome

SEED = 7   # not the evaluation's default (2026); its anatomy 1's right renal no kinematic pose enters


def test_the_plan_leaves_out_the_targets_no_kinematic_pose_reaches_and_says_why():
    scene = anatomies.generate(SEED, 1)
    waypoints, unreachable = baseline_plan(CatheterModel(default()), scene)
    assert list(unreachable) == ['right_renal']
    assert reason_kind(Outcome.OUT_OF_REACH, unreachable['right_renal']) == 'no kinematic pose enters it'
    assert [w.target for w in waypoints] == ['left_renal', 'superior_mesenteric', 'inferior_mesenteric']
    # the map itself keeps its targets: the navigator runs on it too
    assert [b.name for b in scene.branches if b.target] == list(anatomies.TARGETS)
