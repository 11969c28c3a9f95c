"""The scripted operator reaches every target of both scenes on the physical catheter.

The offline loop of the physics backend, without ROS: every 10 ms the
operator's rates are integrated into the configuration (bend clipped to the
limits) and the insertion (clipped to the scene's), the physics steps, and
the evaluator (TaskTracker, with the lumen rule) is fed the physical tip and
backbone. The operator closes its loop on the physical tip pose; its
branches are cannulate goals, which a Cannulator runs here as navigator_node
does in the graph (with the wall force and the node's default limits; its
rates instead of the operator's while a goal runs). The contacts are
watched here (every leg of the aorta session must stay gentle). The aorta is entered up its left iliac:
the catheter rests on the inner corner of that bend whatever the operator
does, so contacts on the access vessel's wall are bounded on their own.
"""

import math

import numpy as np
import pytest

from catheter_kinematics.robot import default
from catheter_navigation.cannulation import CannulationSettings, Cannulator
from catheter_navigation.lumen import branch_coordinates, heading_error
from catheter_navigation.scene_choice import access_wall_name
from catheter_navigation.vessel_map import load_scene
from catheter_sim.physics.properties import load_properties
from catheter_sim.physics.simulation import PhysicalCatheter
from catheter_bringup.scoring.tasks import WALL_TOLERANCE, TaskTracker, backbone_wall_depth
from catheter_bringup.scripted.scripted_operator import (OperatorSettings, Phase, ScriptedOperator,
                                                     plan_session)

pytestmark = pytest.mark.slow   # the operators on the physics: minutes of simulated sessions

DT = 0.01                 # s, the command and evaluation period
SESSION_LIMIT = 120.0     # s of simulated time a session may take
# N: the largest wall contact force a leg of the aorta session may see. Measured
# 0.16-0.24 N per leg (0.29 N in the whole session); successful entries in earlier
# MuJoCo trials of this catheter stayed at 0.073 N per contact, a jam reached 1.6 N.
GENTLE_FORCE = 0.5
# N: the largest contact on the access vessel's wall (the shaft and the bending section's base
# around the iliac's bend into the aorta, backed out to 40 mm down the iliac). Measured 1.15 N;
# backing out with the lean held wedged the shaft there at 15-20 N.
ACCESS_BEND_FORCE = 1.5
GOAL_TIMEOUT, MAX_WALL_FORCE = 120.0, 1.0   # s, N: navigator_node's defaults


def run_session(physical, scene, limit=SESSION_LIMIT, settings=OperatorSettings()):
    """Run the scripted operator on ``physical`` until done, its cannulate goals run by a Cannulator in
    navigator_node's place; (tracker, operator, record)."""
    model = physical.kinematics
    lines = []
    operator = ScriptedOperator(plan_session(model, scene), settings, back_out_between=not scene.rings,
                                model=model, scene=scene, log=lines.append)
    navigator = Cannulator(model, scene, CannulationSettings(max_bend_rate=settings.max_bend_rate,
                                                             max_insertion_rate=settings.max_insertion_rate),
                           log=lines.append)
    cannulating = False
    tracker = TaskTracker(scene)
    q, insertion = np.zeros(model.n_dof), 0.0
    sample = physical.step(model.racks_from_configuration(q), insertion, DT)
    record = {'at_reach': {}, 'max_force': 0.0, 'max_access_force': 0.0, 'max_penetration': 0.0,
              'max_wall_depth': 0.0, 'log': lines, 'rates_ok': True}
    time = 0.0
    while time < limit and operator.phase is not Phase.DONE:
        pose, backbone = sample.tip_pose, sample.backbone_points
        force = max((c.force for c in sample.contacts if c.wall != access_wall_name(scene)), default=0.0)
        record['max_access_force'] = max([record['max_access_force']]
                                         + [c.force for c in sample.contacts if c.wall == scene.access])
        penetration = max((c.penetration for c in sample.contacts), default=0.0)
        record['max_force'] = max(record['max_force'], force)
        record['max_penetration'] = max(record['max_penetration'], penetration)
        record['max_wall_depth'] = max(record['max_wall_depth'], backbone_wall_depth(scene, backbone))
        tracker.record_contact(force, penetration)
        for name in tracker.update(time, pose[:3, 3], pose[:3, 2], backbone, penetration):
            record['at_reach'][name] = (pose.copy(), insertion)
        if operator.goal is not None and not cannulating:
            navigator.begin(time, operator.goal, timeout=GOAL_TIMEOUT, max_wall_force=MAX_WALL_FORCE)
            cannulating = True
        if cannulating:
            bend, insertion_rate = navigator.step(time, q, insertion, pose, force)
            if navigator.outcome is not None:
                cannulating = False
                operator.goal_ended(time, navigator.outcome, navigator.message)
        else:
            bend, insertion_rate = operator.step(time, q, insertion, set(tracker.reached), tip_pose=pose)
        record['rates_ok'] &= bool(np.all(np.abs(bend) <= settings.max_bend_rate + 1e-12)
                                   and abs(insertion_rate) <= settings.max_insertion_rate + 1e-12)
        q = model.within_bend_limits(q + bend * DT)
        insertion = float(np.clip(insertion + insertion_rate * DT, *scene.insertion_limits))
        sample = physical.step(model.racks_from_configuration(q), insertion, DT)
        time += DT
    record['time'] = time
    return tracker, operator, record


def branch_numbers(scene, name, pose):
    """(depth past the ostium m, heading error deg) of a tip pose in branch ``name``."""
    branch = next(b for b in scene.branches if b.name == name)
    s, _ = branch_coordinates(branch, pose[:3, 3])
    return s - branch.ostium, math.degrees(heading_error(pose[:3, 2], branch.direction))


def _physical(scene_name):
    robot = default()
    scene = load_scene(scene_name)
    return PhysicalCatheter(robot, load_properties(robot.n_segments), scene), scene


@pytest.fixture(scope='module')
def aorta_session():
    physical, scene = _physical('cranial_phantom')
    return (scene, *run_session(physical, scene))


@pytest.fixture(scope='module')
def rings_session():
    physical, scene = _physical('rings')
    return (scene, *run_session(physical, scene))


@pytest.mark.parametrize('target', ['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric'])
def test_every_aorta_branch_is_entered_on_the_physics(aorta_session, target):
    scene, tracker, operator, record = aorta_session
    assert target in tracker.reached, (record['log'], operator.gave_up)
    depth, error = branch_numbers(scene, target, record['at_reach'][target][0])
    assert depth > 0.0 and error <= math.degrees(scene.heading_tolerance)


@pytest.mark.parametrize('target', ['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric'])
def test_every_leg_of_the_aorta_session_is_gentle(aorta_session, target):
    """On the way to each branch (backing out of the last one included): small forces, nothing in a wall."""
    scene, tracker, operator, record = aorta_session
    force, penetration = tracker.wall_maxima(target)
    assert force < GENTLE_FORCE, (target, force, record['log'])
    assert penetration <= WALL_TOLERANCE, (target, penetration, record['log'])


def test_the_whole_aorta_session_is_gentle(aorta_session):
    scene, tracker, operator, record = aorta_session
    assert record['max_force'] < GENTLE_FORCE
    assert record['max_access_force'] < ACCESS_BEND_FORCE
    assert record['max_penetration'] <= WALL_TOLERANCE
    assert record['max_wall_depth'] <= WALL_TOLERANCE
    assert not record['log']   # no attempt failed: every branch entered on the first


def test_the_aorta_session_ends_in_bounded_time_within_the_limits(aorta_session):
    scene, tracker, operator, record = aorta_session
    assert operator.phase is Phase.DONE and tracker.done
    assert record['time'] < SESSION_LIMIT
    assert record['rates_ok']
    assert not operator.gave_up


@pytest.mark.parametrize('target', ['ring_1', 'ring_2', 'ring_3'])
def test_every_ring_is_threaded_on_the_physics(rings_session, target):
    scene, tracker, operator, record = rings_session
    assert target in tracker.reached, (record['log'], operator.gave_up)


def test_the_ring_course_is_threaded_in_order_in_bounded_time(rings_session):
    scene, tracker, operator, record = rings_session
    assert list(tracker.reached) == scene.targets
    assert operator.phase is Phase.DONE and record['time'] < SESSION_LIMIT
    assert record['rates_ok']


# -- the strategy's logic, without the physics -------------------------------

def test_without_a_tip_pose_the_kinematic_plan_steers_unchanged():
    from catheter_kinematics.model import CatheterModel
    model = CatheterModel(default())
    scene = load_scene('cranial_phantom')
    plain = ScriptedOperator(plan_session(model, scene))
    carrying = ScriptedOperator(plan_session(model, scene), model=model, scene=scene)
    q, insertion = np.zeros(model.n_dof), 0.0
    for step in range(300):
        a = plain.step(step * DT, q, insertion, set())
        b = carrying.step(step * DT, q, insertion, set())
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and plain.phase is carrying.phase
        q, insertion = q + a[0] * DT, insertion + a[1] * DT
