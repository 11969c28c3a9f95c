"""The scripted operator reaches every target of both scenes on the pure model; on the tip, its branches are
cannulate goals."""

import dataclasses

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.cannulation import Outcome
from catheter_navigation.centreline import Centreline
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.scoring.tasks import TaskTracker
from catheter_bringup.scripted.scripted_operator import (OperatorSettings, Phase, ScriptedOperator,
                                                     plan_session)


@pytest.mark.parametrize('scene_name', ['cranial_phantom', 'rings'])
def test_operator_reaches_every_target_within_the_limits(scene_name):
    model = CatheterModel(default())
    scene = load_scene(scene_name)
    settings = OperatorSettings()
    operator = ScriptedOperator(plan_session(model, scene), settings, back_out_between=not scene.rings)
    tracker = TaskTracker(scene)
    q, insertion, dt = np.zeros(model.n_dof), 0.0, 0.01
    for step in range(10000):
        tip = model.forward_kinematics(q, insertion)[-1]
        tracker.update(step * dt, tip[:3, 3], tip[:3, 2])
        bend, insertion_rate = operator.step(step * dt, q, insertion, set(tracker.reached))
        assert np.all(np.abs(bend) <= settings.max_bend_rate) and abs(insertion_rate) <= settings.max_insertion_rate
        q, insertion = q + bend * dt, insertion + insertion_rate * dt
        assert np.all(model.bend_angles(q) <= model.max_bend + 1e-9)
        assert scene.insertion_limits[0] - 1e-9 <= insertion <= scene.insertion_limits[1] + 1e-9
        if operator.phase is Phase.DONE:
            break
    assert tracker.done, tracker.reached
    assert list(tracker.reached) == scene.targets  # in the scene's order


def _with_a_far_branch():
    """The aorta with a target branch no kinematic pose enters, first."""
    scene = load_scene('cranial_phantom')
    first = scene.branches[0]
    moved = Centreline(first.centreline.points + np.array([0.5, 0.0, 0.1]) - first.origin, first.centreline.radii)
    far = dataclasses.replace(first, name='far_branch', centreline=moved)
    return dataclasses.replace(scene, branches=(far,) + scene.branches)


def test_an_unreachable_target_is_named():
    with pytest.raises(ValueError, match='far_branch'):
        plan_session(CatheterModel(default()), _with_a_far_branch())


def test_a_branch_the_plan_cannot_reach_is_the_navigators_on_the_tip_and_given_up_by_the_plan():
    model, scene = CatheterModel(default()), _with_a_far_branch()
    waypoints = plan_session(model, scene, keep_unplanned_branches=True)
    assert waypoints[0].target == 'far_branch' and waypoints[0].configuration is None
    on_the_tip = ScriptedOperator(waypoints, model=model, scene=scene)
    on_the_tip.step(0.0, np.zeros(model.n_dof), 0.0, set(), tip_pose=np.eye(4))
    assert on_the_tip.goal == 'far_branch'   # navigator_node says whether it can
    planned = ScriptedOperator(waypoints, model=model, scene=scene)
    planned.step(0.0, np.zeros(model.n_dof), 0.0, set())
    assert 'no pose within the bend and insertion limits' in planned.gave_up['far_branch']
    assert planned.current.target == scene.targets[1] and planned.phase is not Phase.DONE


# -- branches on the tip: navigator_node's cannulate goals ------------------------

def _on_the_tip(scene_name='aorta'):
    model = CatheterModel(default())
    scene = load_scene(scene_name)
    operator = ScriptedOperator(plan_session(model, scene), model=model, scene=scene)
    return model, scene, operator


def test_on_the_tip_each_branch_is_a_goal_and_the_operator_commands_nothing_while_it_runs():
    model, scene, operator = _on_the_tip()
    q, tip = np.zeros(model.n_dof), np.eye(4)
    bend, insertion_rate = operator.step(0.0, q, 0.0, set(), tip_pose=tip)
    assert operator.phase is Phase.CANNULATE and operator.goal == scene.targets[0]
    assert not np.any(bend) and insertion_rate == 0.0
    operator.goal_ended(5.0, Outcome.NONE, '')
    assert operator.phase is Phase.DWELL and operator.goal is None
    operator.step(5.1, q, 0.0, set(), tip_pose=tip)
    assert operator.phase is Phase.DWELL   # until task_node counts it
    operator.step(5.2, q, 0.0, {scene.targets[0]}, tip_pose=tip)
    assert operator.goal == scene.targets[1] and not operator.gave_up


def test_a_failed_goal_or_an_uncounted_entry_gives_the_branch_up_and_the_session_goes_on():
    model, scene, operator = _on_the_tip()
    q, tip = np.zeros(model.n_dof), np.eye(4)
    operator.step(0.0, q, 0.0, set(), tip_pose=tip)
    first, second, *rest = scene.targets
    operator.goal_ended(1.0, Outcome.GAVE_UP, 'the tip did not drop into the ostium')
    assert operator.gave_up == {first: 'GAVE_UP: the tip did not drop into the ostium'}
    assert operator.goal == second
    operator.goal_ended(2.0, Outcome.NONE, '')
    operator.step(2.0 + OperatorSettings().count_wait + 0.1, q, 0.0, set(), tip_pose=tip)
    assert 'did not count it' in operator.gave_up[second] and operator.goal == rest[0]
    for index, _ in enumerate(rest):
        operator.goal_ended(3.0 + index, Outcome.TIMEOUT, 'not in after 120 s')
    assert operator.phase is Phase.DONE and operator.goal is None and list(operator.gave_up) == scene.targets


def test_without_a_tip_pose_no_goal_is_ever_due():
    model, scene, operator = _on_the_tip()
    q, insertion = np.zeros(model.n_dof), 0.0
    for step in range(200):
        bend, insertion_rate = operator.step(step * 0.01, q, insertion, set())
        assert operator.goal is None and operator.phase is not Phase.CANNULATE
        q, insertion = q + bend * 0.01, insertion + insertion_rate * 0.01
