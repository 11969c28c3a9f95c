"""The navigator's logic (catheter_navigation.cannulation) without ROS: goals, reach, both ways in."""

import math

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_msgs.action import Cannulate
from catheter_navigation.cannulation import (Attempt, CannulationSettings, Cannulator, Outcome, Phase,
                                             Strategy, _EntryPath)
from catheter_navigation.lumen import branch_coordinates, branch_entered, heading_error
from catheter_navigation.planning import local_tangent, ostium_foot, plan_branch_entry, why_unplanned
from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_evaluation.offline import OfflineLoop, run_goal
from catheter_sim.physics.properties import load_properties
from catheter_sim.physics.simulation import PhysicalCatheter
from tests.navigation.curved_scenes import RENAL_HEIGHT, curved_scene, renal_graft

DT = 0.01
GENTLE_FORCE = 0.5   # N: as the scripted session's legs (tests/bringup/test_operator_physics.py)


def _model():
    return CatheterModel(default())


def test_the_outcomes_are_the_actions_error_codes():
    for outcome in Outcome:
        assert getattr(Cannulate.Result, outcome.name) == outcome.value


def test_every_phase_a_goal_runs_in_has_its_step():
    # IDLE (no goal) and DONE (ended) step nothing: step returns zero before
    assert set(Cannulator._PHASE_STEPS) == set(Phase) - {Phase.IDLE, Phase.DONE}


def test_an_unknown_target_ends_the_goal_at_once():
    cannulator = Cannulator(_model(), load_scene('cranial_phantom'))
    assert cannulator.begin(0.0, 'no_such_branch') is Outcome.UNKNOWN_TARGET
    assert not cannulator.active and 'left_renal' in cannulator.message
    bend, insertion_rate = cannulator.step(0.01, np.zeros(4), 0.0, np.eye(4))
    assert not np.any(bend) and insertion_rate == 0.0
    # the access vessel is a branch of the map but no target
    assert cannulator.begin(0.0, 'left_iliac') is Outcome.UNKNOWN_TARGET


def _map_with(branch, limits=(-0.09, 0.13)):
    return scene_from_dict({'name': 'test', 'insertion_limits': list(limits),
                            'vessels': [{'name': 'aorta', 'start': [0, 0, 0], 'end': [0, 0, 0.3], 'radius': 0.01}],
                            'branches': [{'name': 'target', 'parent': 'aorta', 'radius': 0.003, 'length': 0.08,
                                          'azimuth_deg': 0.0, **branch}]})


@pytest.mark.parametrize('branch, limits, reason', [
    ({'height': 0.27, 'distal_angle_deg': 120.0}, (-0.09, 0.13), 'the stage\'s travel ends'),
    ({'height': 0.10, 'distal_angle_deg': 70.0}, (-0.09, 0.13), "more than the bends' "),
    ({'height': 0.10, 'distal_angle_deg': 120.0}, (0.10, 0.13), 'no way in starts within'),
])
def test_a_branch_out_of_reach_is_named_with_why(branch, limits, reason):
    cannulator = Cannulator(_model(), _map_with(branch, limits))
    assert cannulator.begin(0.0, 'target') is Outcome.OUT_OF_REACH
    assert reason in cannulator.message


def test_the_way_in_is_chosen_from_the_stages_reach():
    """A low ostium (as the inferior mesenteric's) the slide cannot start under is entered from above."""
    model = _model()
    low = Cannulator(model, _map_with({'height': 0.06, 'distal_angle_deg': 135.0}, (-0.05, 0.13)))
    attempts, _ = low.plan(low.branches['target'])
    assert attempts and {a.strategy for a in attempts} == {Strategy.FROM_ABOVE}
    high = Cannulator(model, _map_with({'height': 0.10, 'distal_angle_deg': 120.0}),
                      CannulationSettings(planner=False))   # the reactive entry's own order
    attempts, _ = high.plan(high.branches['target'])
    assert attempts[0].strategy is Strategy.SLIDE_UP
    assert len(attempts) == CannulationSettings().max_attempts
    assert len(set(attempts)) == len(attempts)   # each retry varied


def test_a_bad_tip_pose_holds_still():
    model = _model()
    cannulator = Cannulator(model, load_scene('cranial_phantom'))
    cannulator.begin(0.0, 'left_renal')
    pose = np.eye(4)
    pose[0, 3] = math.nan
    bend, insertion_rate = cannulator.step(0.0, np.zeros(model.n_dof), 0.0, pose)
    assert not np.any(bend) and insertion_rate == 0.0
    bend, insertion_rate = cannulator.step(0.01, np.zeros(model.n_dof), 0.0, np.eye(4))
    assert insertion_rate < 0.0   # a good pose: back to the start under the renal ostium


def test_the_aim_leans_the_proximal_segment_until_the_tip_is_on_the_wall_at_the_branch():
    """A tip held in the middle of the aorta (as from the iliac, the base tilted): the aim leans the
    proximal segment towards the branch's side, and stops leaning at the proximal bend limit."""
    model = _model()
    cannulator = Cannulator(model, load_scene('cranial_phantom'))
    cannulator.begin(0.0, 'left_renal')   # towards base +x
    cannulator.phase = Phase.AIM
    cannulator._mark = -0.04
    pose = np.eye(4)
    pose[:3, 3] = (-0.005, 0.0, 0.08)     # the tip 5 mm right of the axis: 14 mm from where it should be
    q = np.zeros(model.n_dof)
    for step in range(1, 400):
        bend, insertion_rate = cannulator.step(step * DT, q, -0.04, pose)
        assert insertion_rate == 0.0 and cannulator.phase is Phase.AIM
        q = model.within_bend_limits(q + bend * DT)
        if cannulator._leaning_fully():
            break
    lean = cannulator._lean[:2]
    assert lean[0] > 0.0 and abs(lean[1]) < 1e-9          # segment 1 (frame = base) bends towards +x
    assert np.linalg.norm(lean) == pytest.approx(model.max_bend[0], abs=CannulationSettings().bend_tolerance)
    assert q[0] > 0.3 and np.linalg.norm(q[2:]) > 0.3     # the distal bend towards the branch on top


# -- on the physics --------------------------------------------------------

@pytest.fixture(scope='module')
def aorta():
    robot = default()
    scene = load_scene('cranial_phantom')
    return OfflineLoop(PhysicalCatheter(robot, load_properties(robot.n_segments), scene), scene)


@pytest.mark.slow
def test_from_above_the_tip_is_pulled_back_into_the_left_renal(aorta):
    only_from_above = CannulationSettings(attempts=(Attempt(Strategy.FROM_ABOVE, 0.015, math.radians(5.0)),))
    cannulator = Cannulator(aorta.model, aorta.map, only_from_above)
    result = run_goal(aorta, cannulator, 'left_renal', timeout=40.0)
    assert result.outcome is Outcome.NONE, result.message
    assert result.depth_past_ostium > 0.0 and result.heading_error <= aorta.map.heading_tolerance
    assert result.max_wall_force < GENTLE_FORCE and result.attempts == 1


@pytest.mark.slow
def test_a_depth_goal_goes_that_far_past_the_ostium(aorta):
    cannulator = Cannulator(aorta.model, aorta.map)
    result = run_goal(aorta, cannulator, 'superior_mesenteric', depth=0.008, timeout=60.0)
    assert result.outcome is Outcome.NONE, result.message
    assert result.depth_past_ostium >= 0.008


def test_a_goal_ends_on_its_timeout_and_on_its_wall_force_limit():
    model = _model()
    cannulator = Cannulator(model, load_scene('cranial_phantom'))
    cannulator.begin(0.0, 'left_renal', timeout=5.0, max_wall_force=1.0)
    q = np.zeros(model.n_dof)
    cannulator.step(0.01, q, 0.0, np.eye(4), wall_force=0.5)
    assert cannulator.active
    bend, insertion_rate = cannulator.step(5.5, q, 0.0, np.eye(4), wall_force=0.5)
    assert cannulator.outcome is Outcome.TIMEOUT and not np.any(bend) and insertion_rate == 0.0
    cannulator.begin(10.0, 'left_renal', max_wall_force=1.0)
    cannulator.step(10.01, q, 0.0, np.eye(4), wall_force=0.5)
    cannulator.phase = Phase.SLIDE
    cannulator.step(10.02, q, 0.0, np.eye(4), wall_force=1.2)
    assert cannulator.outcome is Outcome.WALL_FORCE_EXCEEDED and '1.20 N' in cannulator.message


def test_a_goal_that_inherits_a_pressing_catheter_may_back_out_but_not_press_harder():
    """The last goal ended on the wall-force limit and left the catheter pressing: the next goal's
    back-out may take it off the wall, but may not raise the force; once off, the limit is the goal's."""
    model = _model()
    cannulator = Cannulator(model, load_scene('cranial_phantom'))
    q = np.zeros(model.n_dof)
    cannulator.begin(0.0, 'left_renal', max_wall_force=1.0)
    cannulator.step(0.01, q, 0.0, np.eye(4), wall_force=1.5)
    assert cannulator.active and cannulator.phase is Phase.BACK_OUT
    cannulator.step(0.02, q, 0.0, np.eye(4), wall_force=1.6)
    assert cannulator.active
    cannulator.step(0.03, q, 0.0, np.eye(4), wall_force=1.8)
    assert cannulator.outcome is Outcome.WALL_FORCE_EXCEEDED
    cannulator.begin(1.0, 'left_renal', max_wall_force=1.0)
    cannulator.step(1.01, q, 0.0, np.eye(4), wall_force=1.5)
    cannulator.phase = Phase.AIM     # off the wall and on: the goal's own limit again
    cannulator.step(1.02, q, 0.0, np.eye(4), wall_force=1.1)
    assert cannulator.outcome is Outcome.WALL_FORCE_EXCEEDED


def test_backing_out_of_a_branch_a_tip_pressed_on_its_wall_backs_the_stage_out_before_the_turn_is_undone():
    """The last goal turned into the left renal; undoing that turn swings the tip onto the branch's wall:
    above back_out_force the stage backs out first (bends held), under it the turn is undone (stage held)."""
    settings = CannulationSettings()
    model = _model()
    cannulator = Cannulator(model, load_scene('cranial_phantom'), settings)
    branch = cannulator.branches['left_renal']
    cannulator._entry = _EntryPath(branch, np.zeros(model.n_dof), -0.04)
    cannulator._entry.turn_from = 0.0
    cannulator.begin(0.0, 'superior_mesenteric', max_wall_force=1.0)
    turned = np.array([0.6, 0.0, 0.6, 0.0])    # rad: the turn the last goal left, its stage at turn_from
    in_branch = branch.point(branch.ostium + 0.005)
    pose = np.eye(4)
    pose[:3, 3] = in_branch
    bend, insertion_rate = cannulator.step(0.01, turned, 0.0, pose, wall_force=settings.back_out_force + 0.1)
    assert not np.any(bend) and insertion_rate == pytest.approx(-settings.back_out_rate)
    bend, insertion_rate = cannulator.step(0.02, turned, -0.0001, pose, wall_force=settings.back_out_force - 0.1)
    assert bend[0] < 0.0 and insertion_rate == 0.0


# -- on a curved aorta -------------------------------------------------------

def test_on_a_curved_aorta_an_ostium_is_as_far_as_the_arc_along_it_the_way_the_catheter_advances():
    model = _model()
    for access in (None, 'aorta'):
        scene = curved_scene(access)
        cannulator = Cannulator(model, scene)
        branch = cannulator.branches['left_renal']
        aorta = scene.vessels[0].centreline
        (foot,), _ = aorta.project(branch.point(branch.ostium))
        height = aorta.length - foot if access else foot      # from above: down from the aorta's top
        assert cannulator._ostium_height(branch) == pytest.approx(height, abs=1e-9)
    # the renal starts at 120 mm of arc and leaves caudally: its ostium's foot a little lower
    groin = Cannulator(model, curved_scene())
    renal = groin.branches['left_renal']
    assert RENAL_HEIGHT - 0.01 < groin._ostium_height(renal) < RENAL_HEIGHT


@pytest.mark.parametrize('access', [None, 'aorta'])
def test_on_a_curved_aorta_the_aim_measures_the_tip_across_the_lumen_at_its_foot(access):
    """A tip on the wall towards the branch, at any height of the bowed aorta, is where the aim wants it;
    one on the centreline is where the back-out's lean wants it; both are as far short of the ostium as
    the arc between them."""
    scene = curved_scene(access)
    cannulator = Cannulator(_model(), scene)
    branch = cannulator.branches['cranial' if access is None else 'left_renal']
    aorta = scene.vessels[0].centreline
    _, outward = ostium_foot(scene, branch)
    offset = CannulationSettings().wall_offset
    ostium_height = cannulator._ostium_height(branch)
    for s in (0.05, 0.08, 0.15):
        tangent = aorta.tangent_at(s)
        across = outward - np.dot(outward, tangent) * tangent
        across /= np.linalg.norm(across)
        on_the_wall = aorta.at(s) + (aorta.radius_at(s) - offset) * across
        error, short = cannulator._off_the_wall(branch, on_the_wall)
        assert np.linalg.norm(error) < 1e-6
        error, _ = cannulator._off_the_wall(branch, aorta.at(s), on_the_wall=False)
        assert np.linalg.norm(error) < 1e-6
        advanced = aorta.length - s if access else s
        assert short == pytest.approx(ostium_height - advanced, abs=1e-6)


def test_the_reach_verdict_names_the_turn_from_this_access_and_from_the_others():
    model = _model()
    groin = Cannulator(model, curved_scene())
    assert groin.begin(0.0, 'left_renal') is Outcome.OUT_OF_REACH
    assert ("its turn from the left_iliac access is 115 deg, more than the bends' 74 deg" in groin.message
            and 'from above (the aorta access) it is 65 deg' in groin.message), groin.message
    assert groin.plan(groin.branches['cranial'])[0]          # 60 deg from the groin
    above = Cannulator(model, curved_scene('aorta'))
    attempts, why = above.plan(above.branches['left_renal'])   # 65 deg from above
    assert attempts, why
    assert above.begin(0.0, 'cranial') is Outcome.OUT_OF_REACH
    assert ('its turn from above (the aorta access) is 120 deg' in above.message
            and 'from the left_iliac access it is 60 deg' in above.message), above.message


def test_a_branch_a_graft_covers_is_out_of_reach_and_a_fenestrated_one_is_not():
    model = _model()
    covered = Cannulator(model, curved_scene('aorta', grafts=[renal_graft(fenestrated=False)]))
    assert covered.begin(0.0, 'left_renal') is Outcome.OUT_OF_REACH
    assert 'behind the graft main_body, which has no fenestration for it' in covered.message
    fenestrated = Cannulator(model, curved_scene('aorta', grafts=[renal_graft()]))
    assert fenestrated.plan(fenestrated.branches['left_renal'])[0]
    # the cranial branch's ostium is behind the graft too, with no fenestration of its own
    assert not fenestrated.plan(fenestrated.branches['cranial'])[0]


@pytest.mark.parametrize('access, target', [(None, 'cranial'), ('aorta', 'left_renal')])
def test_on_a_curved_aorta_the_plan_enters_along_the_branchs_local_tangent(access, target):
    """The caudally curving renal from above, the cranial branch from the groin: the kinematic plan's tip
    is in the branch heading along its tangent where it is (branch_entered)."""
    model = _model()
    scene = curved_scene(access)
    branch = next(b for b in scene.branches if b.name == target)
    q, insertion = plan_branch_entry(model, scene, branch)
    tip = model.forward_kinematics(q, insertion)[-1]
    assert branch_entered(branch, tip[:3, 3], tip[:3, 2], scene.heading_tolerance)
    s, _ = branch_coordinates(branch, tip[:3, 3])
    assert heading_error(tip[:3, 2], local_tangent(branch, s)) <= scene.heading_tolerance
    assert scene.insertion_limits[0] <= insertion <= scene.insertion_limits[1]
    assert plan_branch_entry(model, curved_scene(None if access else 'aorta'),
                             next(b for b in scene.branches if b.name != target and b.target)) is None


def test_the_kinematic_plans_verdict_names_the_turn_per_access_and_a_covering_graft():
    model = _model()
    scene = curved_scene()
    renal = next(b for b in scene.branches if b.name == 'left_renal')
    assert plan_branch_entry(model, scene, renal) is None
    assert why_unplanned(scene, renal, model) == (
        "no pose within the bend and insertion limits enters it: its turn from the left_iliac access is 115 deg, "
        "more than the bends' 74 deg (both at their limits); from above (the aorta access) it is 65 deg")
    covered = curved_scene('aorta', grafts=[renal_graft(fenestrated=False)])
    renal = next(b for b in covered.branches if b.name == 'left_renal')
    assert why_unplanned(covered, renal, model) == 'behind the graft main_body, which has no fenestration for it'


def test_from_above_on_a_curved_aorta_the_aim_leans_towards_the_renal():
    """Down the bowed aorta (catheter_base from above: x still the patient's left), a tip held on the
    centreline 30 mm short of the renal's ostium: the distal bend and the lean go towards +x, the renal's
    side; the stage holds."""
    model = _model()
    scene = curved_scene('aorta')
    cannulator = Cannulator(model, scene)
    cannulator.begin(0.0, 'left_renal')
    cannulator.phase = Phase.AIM
    cannulator._mark = 0.10                    # the stage where the aim began
    aorta = scene.vessels[0].centreline
    renal = cannulator.branches['left_renal']
    (foot,), _ = aorta.project(renal.point(renal.ostium))
    pose = np.eye(4)
    pose[:3, 3] = aorta.at(foot + 0.03)        # from above: higher arc is short of the ostium
    q = np.zeros(model.n_dof)
    for step in range(1, 100):
        bend, insertion_rate = cannulator.step(step * DT, q, 0.10, pose)
        assert insertion_rate == 0.0 and cannulator.phase is Phase.AIM
        q = model.within_bend_limits(q + bend * DT)
    assert cannulator._lean[0] > 0.0 and abs(cannulator._lean[1]) < 0.2 * cannulator._lean[0]
    towards_x = model.bend_towards(np.array([0.0, 1.0]), 0.0)[2:]   # segment 2 bent towards base +x
    assert np.linalg.norm(q[2:]) > 0.3 and np.dot(q[2:], towards_x) > 0.95 * np.linalg.norm(q[2:])
    _, short = cannulator._off_the_wall(renal, pose[:3, 3])
    assert short == pytest.approx(0.03, abs=1e-3)
