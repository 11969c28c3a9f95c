"""The navigator's logic (catheter_navigation.cannulation) without ROS: goals, reach, both ways in."""

import math

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_msgs.action import Cannulate
from catheter_navigation.cannulation import (Attempt, CannulationSettings, Cannulator, Outcome, Phase,
                                             Strategy, _EntryPath)
from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_evaluation.offline import OfflineLoop, run_goal
from catheter_sim.physics.properties import load_properties
from catheter_sim.physics.simulation import PhysicalCatheter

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
    cannulator = Cannulator(_model(), load_scene('aorta'))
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
    ({'height': 0.10, 'distal_angle_deg': 70.0}, (-0.09, 0.13), 'more than the bends can turn'),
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
    high = Cannulator(model, _map_with({'height': 0.10, 'distal_angle_deg': 120.0}))
    attempts, _ = high.plan(high.branches['target'])
    assert attempts[0].strategy is Strategy.SLIDE_UP
    assert len(attempts) == CannulationSettings().max_attempts
    assert len(set(attempts)) == len(attempts)   # each retry varied


def test_a_bad_tip_pose_holds_still():
    model = _model()
    cannulator = Cannulator(model, load_scene('aorta'))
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
    cannulator = Cannulator(model, load_scene('aorta'))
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
    scene = load_scene('aorta')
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
    cannulator = Cannulator(model, load_scene('aorta'))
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
    cannulator = Cannulator(model, load_scene('aorta'))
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
    cannulator = Cannulator(model, load_scene('aorta'), settings)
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
