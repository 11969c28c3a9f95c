"""catheter_bringup.access_plan: the targets of a session (the ``targets`` parameter), the sessions the
demo runs per recommended access, and its exit code over them."""

import math

import pytest

from catheter_navigation.approach import Attempt, Plan, Strategy
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.access_plan import (AccessSession, demo_exit_code, largest_session, only_targets, plan_line,
                                          sessions_by_access, target_names)

WAY_IN = (Attempt(Strategy.SLIDE_UP, 0.06, math.radians(5.0)),)


def plan(target, access, reachable=True, from_above=None):
    above = access == 'aorta' if from_above is None else from_above
    if reachable:
        return Plan(target, access, above, WAY_IN, (), '', 0.3, 12.0)
    return Plan(target, access, above, reason=f'{target} is out of reach: its turn from the {access} access is '
                                              '113 deg, more than the bends\' 74')


def test_the_targets_parameter_is_comma_separated_names_and_empty_is_every_target():
    assert target_names('') == () and target_names('  ') == ()
    assert target_names('left_renal, right_renal') == ('left_renal', 'right_renal')
    with pytest.raises(ValueError, match='^targets: .*empty name'):
        target_names('left_renal,,right_renal')
    with pytest.raises(ValueError, match='^targets: .*twice'):
        target_names('left_renal,left_renal')


def test_a_session_keeps_only_its_targets_and_the_rest_of_the_map():
    scene = load_scene('aaa', 'aorta')
    assert only_targets(scene, ()) is scene
    session = only_targets(scene, ('right_renal', 'left_renal'))
    assert session.targets == ['left_renal', 'right_renal']           # the scene's order
    assert [b.name for b in session.branches] == [b.name for b in scene.branches]
    assert session.access == 'aorta' and session.access_from_above
    with pytest.raises(ValueError, match=r"^targets: \['left_iliac'\] are not target branches of the scene"):
        only_targets(scene, ('left_iliac',))                          # a branch, the groin's: no target


def test_the_rings_stay_a_course_whatever_the_targets():
    scene = load_scene('rings')
    assert only_targets(scene, ()).targets == scene.targets
    with pytest.raises(ValueError, match='^targets:'):
        only_targets(scene, (scene.rings[0].name,))


def test_a_session_per_access_in_the_scenes_order_and_the_targets_no_access_reaches():
    best = {'left_renal': plan('left_renal', 'aorta'), 'celiac_trunk': plan('celiac_trunk', 'left_iliac'),
            'right_renal': plan('right_renal', 'aorta'),
            'inferior_mesenteric': plan('inferior_mesenteric', 'left_iliac', reachable=False)}
    sessions, out_of_reach = sessions_by_access(best, ['left_iliac', 'aorta'])
    assert sessions == [AccessSession('left_iliac', False, ('celiac_trunk',)),
                        AccessSession('aorta', True, ('left_renal', 'right_renal'))]
    assert out_of_reach == {'inferior_mesenteric': "its turn from the left_iliac access is 113 deg, more than "
                                                   "the bends' 74"}
    assert largest_session(sessions).access == 'aorta' and largest_session([]) is None


def test_an_access_no_target_is_recommended_from_has_no_session():
    sessions, out_of_reach = sessions_by_access({'left_renal': plan('left_renal', 'aorta')}, ['left_iliac', 'aorta'])
    assert [s.access for s in sessions] == ['aorta'] and out_of_reach == {}


def test_the_planners_line_per_target():
    assert plan_line('left_renal', plan('left_renal', 'aorta')) == \
        'left_renal: from above (the aorta access), sliding along the wall onto the ostium; predicted 0.30 N, 12.0 s'
    assert plan_line('x', plan('x', 'left_iliac', reachable=False)).startswith(
        'x: out of reach from every access: its turn from the left_iliac access is 113 deg')


def test_exit_0_only_when_every_reachable_target_was_reached_and_none_is_out_of_every_reach():
    sessions = [AccessSession('left_iliac', False, ('celiac_trunk',)),
                AccessSession('aorta', True, ('left_renal', 'right_renal'))]
    every = {'celiac_trunk', 'left_renal', 'right_renal'}
    assert demo_exit_code(sessions, every, {}) == 0
    assert demo_exit_code(sessions, every - {'right_renal'}, {}) == 1          # one session fell short
    assert demo_exit_code(sessions, every, {'inferior_mesenteric': 'why'}) == 1  # reachable from none
    assert demo_exit_code([], set(), {'left_renal': 'why'}) == 1
