"""The runner's bookkeeping without stepping the physics (catheter_evaluation.runner): an access where every goal
is an OUT_OF_REACH at once builds no physics, and every record carries the planning query's verdict."""

from catheter_evaluation import anatomies
from catheter_evaluation.records import BASELINE, PLANNER, REACTIVE
from catheter_evaluation.runner import (MethodClock, RunOptions, instant_records, planning_verdicts, run_access,
                                        with_verdict)
from catheter_navigation.vessel_map import scene_from_dict

SEED = 7   # not the evaluation's default (2026)
# normal anatomies of SEED: in 2 every renal leaves at under 90 deg from the caudal aorta (a turn from the
# groin beyond the bends and the walls' margin), in 0 both at 95-96 deg
ALL_OUT, RENALS_IN = 2, 0


def _normal(index):
    return anatomies.scene_dict(anatomies.parameters(SEED, index, 'normal'))


def test_from_the_groin_every_caudal_target_is_out_of_reach_at_once_and_no_physics_is_built():
    data = _normal(ALL_OUT)
    plans, best = planning_verdicts(data)
    assert set(plans) == {('left_iliac', t) for t in anatomies.TARGETS}
    assert not any(p.reachable for p in plans.values()) and set(best) == set(anatomies.TARGETS)
    clock = MethodClock()
    shaft, records = run_access(data, ALL_OUT, 'left_iliac', RunOptions(methods=(PLANNER, REACTIVE, BASELINE)),
                                clock, plans)
    assert shaft is None and 'physics build' not in clock.seconds and 'instant verdicts' in clock.seconds
    assert [(r['method'], r['target']) for r in records] == [(m, t) for m in (PLANNER, REACTIVE, BASELINE)
                                                             for t in anatomies.TARGETS]
    assert all(r['outcome'] == 'OUT_OF_REACH' and r['access'] == 'left_iliac' for r in records)
    # the Cannulator's own words for it: the plan's reason
    assert [r['message'] for r in records if r['method'] == PLANNER] == [
        plans[('left_iliac', t)].reason for t in anatomies.TARGETS]
    assert {r['reason'] for r in records if r['method'] != BASELINE} == {'turn beyond the bends'}
    assert {r['reason'] for r in records if r['method'] == BASELINE} == {'no kinematic pose enters it'}
    verdicts = [with_verdict(r, plans, best) for r in records]
    assert {(v['verdict'], v['recommended'], v['predicted_time']) for v in verdicts} == {('out_of_reach', True, None)}


def test_a_control_to_run_or_a_target_in_reach_needs_the_physics():
    data = _normal(ALL_OUT)
    plans, _ = planning_verdicts(data)
    groin = scene_from_dict(data)
    assert instant_records(groin, 0, (PLANNER,), False, plans) is not None
    assert instant_records(groin, 0, (PLANNER,), True, plans) is None      # its controls would move
    data = _normal(RENALS_IN)
    plans, best = planning_verdicts(data)
    assert instant_records(scene_from_dict(data), 0, (PLANNER,), False, plans) is None
    planned = with_verdict({'target': 'left_renal', 'access': 'left_iliac'}, plans, best)
    assert planned['verdict'] == 'reachable' and planned['recommended'] and planned['predicted_time'] > 0.0
    assert planned['way_in'] == plans[('left_iliac', 'left_renal')].way_in != ''
    assert with_verdict({'target': 'left_renal', 'access': 'aorta'}, plans, best)['verdict'] is None


def test_an_access_the_scene_does_not_allow_is_not_run_for_every_method():
    shaft, records = run_access(_normal(ALL_OUT), 0, 'aorta', RunOptions(methods=(PLANNER, BASELINE)))
    assert shaft is None and {r['outcome'] for r in records} == {'NOT_RUN'}
    assert {r['method'] for r in records} == {PLANNER, BASELINE}
