"""The navigator's planner (catheter_navigation.approach) without ROS: ways in, predictions, verdicts, query."""

import math

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.approach import (Strategy, plan_approach, planning_query, recommended, search_grid,
                                          start_insertion, ostium_geometry)
from catheter_navigation.cannulation import CannulationSettings, Cannulator, Phase, _EntryPath
from catheter_navigation.vessel_map import load_scene, scene_from_dict


@pytest.fixture(scope='module')
def model():
    return CatheterModel(default())


def _straight(branch, limits=(-0.09, 0.13)):
    return scene_from_dict({'name': 'test', 'insertion_limits': list(limits),
                            'vessels': [{'name': 'aorta', 'start': [0, 0, 0], 'end': [0, 0, 0.3], 'radius': 0.01}],
                            'branches': [{'name': 'target', 'parent': 'aorta', 'radius': 0.003, 'length': 0.08,
                                          'azimuth_deg': 0.0, **branch}]})


def test_a_target_in_reach_has_a_plan_whose_first_way_in_is_predicted_to_enter(model):
    scene = _straight({'height': 0.10, 'distal_angle_deg': 120.0})
    plan = plan_approach(model, scene, scene.branches[0], CannulationSettings())
    assert plan.reachable and not plan.reason
    assert len(plan.attempts) == CannulationSettings().max_attempts == len(plan.predictions)
    assert plan.predictions[0].enters
    assert math.isfinite(plan.predicted_max_force) and plan.predicted_max_force >= 0.0
    assert 5.0 < plan.predicted_time < 60.0
    # each retry starts somewhere else: the same start with another turn meets the wall the same way
    starts = [(a.strategy, a.start_offset) for a in plan.attempts]
    assert len(set(starts)) == len(starts)
    # every way in starts within the stage's travel
    ostium = ostium_geometry(scene, scene.branches[0])
    assert all(-0.09 <= start_insertion(model, ostium, a) <= 0.13 for a in plan.attempts)


def test_a_target_beyond_reach_has_no_plan_and_the_reason(model):
    scene = _straight({'height': 0.10, 'distal_angle_deg': 70.0})    # a 110 deg turn from below
    plan = plan_approach(model, scene, scene.branches[0], CannulationSettings())
    assert not plan.reachable and plan.attempts == ()
    assert plan.reason.startswith('target is out of reach: ') and "more than the bends' " in plan.reason
    # the control attempt (no reach check) tries every way in the stage reaches
    control = plan_approach(model, scene, scene.branches[0], CannulationSettings(reach_check=False))
    assert control.reachable and len(control.attempts) > CannulationSettings().max_attempts


def test_the_reactive_entry_alone_keeps_its_own_order(model):
    scene = _straight({'height': 0.10, 'distal_angle_deg': 120.0})
    settings = CannulationSettings(planner=False)
    plan = plan_approach(model, scene, scene.branches[0], settings)
    assert plan.attempts == settings.attempts[:settings.max_attempts]
    assert set(search_grid()) > set(settings.attempts)


def test_the_query_answers_every_target_from_each_access_and_recommends_the_one_that_reaches(model):
    plans = planning_query(model, 'aaa', CannulationSettings())
    targets = [b.name for b in load_scene('aaa').branches if b.target]
    assert sorted((p.target, p.access) for p in plans) == sorted(
        (t, a) for t in targets for a in ('left_iliac', 'aorta'))
    for plan in plans:
        if plan.access == 'left_iliac':   # every visceral branch leaves caudally: beyond the bends from below
            assert not plan.reachable and 'its turn from the left_iliac access is' in plan.reason
    best = recommended(plans)
    assert set(best) == set(targets)
    assert {p.access for p in best.values()} == {'aorta'} and all(p.reachable for p in best.values())
    assert all(p.from_above and p.way_in.startswith('from above') for p in best.values())


def test_a_covered_branch_is_out_of_reach_whatever_the_check(model):
    plans = planning_query(model, 'aaa_fevar', CannulationSettings(reach_check=False))
    assert {p.target for p in plans} == {'left_renal', 'right_renal', 'superior_mesenteric'}
    assert all(p.reachable for p in plans if p.access == 'aorta')



def test_a_wall_force_over_the_back_off_force_undoes_the_last_motion_then_lets_the_phase_go_on(model):
    scene = _straight({'height': 0.10, 'distal_angle_deg': 120.0})
    settings = CannulationSettings()
    cannulator = Cannulator(model, scene, settings)
    cannulator.begin(0.0, 'target', timeout=60.0, max_wall_force=1.0)
    pose = np.eye(4)
    q, insertion, t = np.zeros(4), 0.0, 0.0
    # let it move on a while with no force
    for _ in range(50):
        t += 0.01
        bend, rate = cannulator.step(t, q, insertion, pose, 0.0)
    moving = (np.asarray(bend).copy(), rate)
    assert np.any(moving[0]) or moving[1]
    phase = cannulator.phase
    pressed_bend, pressed_rate = cannulator.step(t + 0.01, q, insertion, pose, 0.7)
    if phase is Phase.BACK_OUT:   # backing out, the stage pulls back (straight) or the bends relax
        assert pressed_rate <= 0.0
    else:
        np.testing.assert_allclose(pressed_bend, -settings.back_off_share * moving[0])
        assert pressed_rate == pytest.approx(-settings.back_off_share * moving[1])
    # under the release force the phase steers again
    bend, rate = cannulator.step(t + 0.02, q, insertion, pose, 0.1)
    assert cannulator.active and not cannulator._backing_off
    # the reactive entry alone pushes on to the goal's limit
    alone = Cannulator(model, scene, CannulationSettings(planner=False))
    alone.begin(0.0, 'target', timeout=60.0, max_wall_force=1.0)
    for k in range(50):
        alone.step(0.01 * (k + 1), q, insertion, pose, 0.0)
    before = alone.phase
    alone.step(0.51, q, insertion, pose, 0.7)
    assert not alone._backing_off and alone.phase is before


def test_a_tip_pushed_off_the_planned_path_is_aimed_again_and_too_many_pushes_fail_the_attempt(model):
    scene = _straight({'height': 0.10, 'distal_angle_deg': 120.0})
    cannulator = Cannulator(model, scene, CannulationSettings(), log=lambda line: None)
    cannulator.begin(0.0, 'target', timeout=60.0, max_wall_force=1.0)
    plan = cannulator.plans['target']
    # the way in with the longest predicted sweep along the wall
    cannulator.attempt = int(np.argmax([len(p.path) for p in plan.predictions]))
    first, prediction = cannulator.attempt, plan.predictions[cannulator.attempt]
    assert len(prediction.path) >= 3
    # in the slide, on the planned path: it slides on
    cannulator._set(Phase.SLIDE if cannulator.strategy is Strategy.SLIDE_UP else Phase.PULL_BACK, 1.0)
    cannulator._entry = _EntryPath(cannulator.branch, np.zeros(4), prediction.stages[0])
    sliding = cannulator.phase
    k = len(prediction.path) // 2
    stage, on_path = float(prediction.stages[k]), prediction.path[k]
    pose = np.eye(4)
    # the offset the sweep begins with is the model's error: kept, not a push
    pose[:3, 3] = on_path + np.array([0.0, 0.0, -0.005])
    cannulator.step(1.01, np.zeros(4), stage, pose, 0.0)
    cannulator.step(1.02, np.zeros(4), stage, pose, 0.0)
    assert cannulator.phase is sliding and cannulator.replans == 0
    # pushed 30 mm off it: aimed again (a replan), the same attempt
    pushed = on_path + np.array([-0.004, 0.0, -0.035])   # along the wall, still in the lumen
    for n in range(1, CannulationSettings().max_replans + 1):
        cannulator._set(sliding, 1.0 + n)
        pose[:3, 3] = on_path + np.array([0.0, 0.0, -0.005])
        cannulator.step(1.01 + n, np.zeros(4), stage, pose, 0.0)
        pose[:3, 3] = pushed
        cannulator.step(1.02 + n, np.zeros(4), stage, pose, 0.0)
        assert cannulator.phase is Phase.AIM and cannulator.replans == n and cannulator.attempt == first
    # once more: the attempt fails and the next begins by backing out
    cannulator._set(sliding, 9.0)
    pose[:3, 3] = on_path + np.array([0.0, 0.0, -0.005])
    cannulator.step(9.01, np.zeros(4), stage, pose, 0.0)
    pose[:3, 3] = pushed
    cannulator.step(9.02, np.zeros(4), stage, pose, 0.0)
    assert cannulator.attempt == first + 1 and cannulator.phase in (Phase.BACK_OUT, Phase.DONE)
    # the reactive entry alone has no plan to leave
    alone = Cannulator(model, scene, CannulationSettings(planner=False))
    alone.begin(0.0, 'target')
    alone._set(Phase.SLIDE, 1.0)
    alone._entry = _EntryPath(alone.branch, np.zeros(4), stage)
    alone.step(1.01, np.zeros(4), stage, pose, 0.0)
    assert alone.replans == 0
