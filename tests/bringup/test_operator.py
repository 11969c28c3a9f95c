"""The scripted operator reaches every target of both scenes on the pure model."""

import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.scoring.tasks import TaskTracker
from catheter_bringup.scripted.scripted_operator import (OperatorSettings, Phase, ScriptedOperator,
                                                     plan_session)


@pytest.mark.parametrize('scene_name', ['aorta', 'rings'])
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


def test_an_unreachable_target_is_named():
    model = CatheterModel(default())
    scene = load_scene('aorta')
    far = scene.branches[0].__class__(**{**scene.branches[0].__dict__, 'name': 'far_branch',
                                         'origin': np.array([0.5, 0.0, 0.1])})
    with pytest.raises(ValueError, match='far_branch'):
        plan_session(model, scene.__class__(**{**scene.__dict__, 'branches': (far,)}))
