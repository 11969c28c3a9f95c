"""A goal's record as results.json holds it, and the short reasons of failures (catheter_evaluation.records)."""

import json
import math

import numpy as np

from catheter_navigation.cannulation import Outcome
from catheter_evaluation.offline import GoalResult
from catheter_evaluation.records import PLANNER, goal_record, reason_kind


def test_a_record_is_json_with_numbers_or_none_and_the_path_in_mm():
    result = GoalResult('superior_mesenteric', Outcome.NONE, '', 12.5, 0.2, 0.4, 0.05, 1.0,
                        float('nan'), math.radians(10.0), 2, 0.0)
    record = goal_record(result, np.int64(4), PLANNER, path=[np.array([0.01234, -0.00005, 0.1])],
                         log=('a line',))
    assert record['anatomy'] == 4 and record['type'] == 'SMA' and record['outcome'] == 'NONE'
    assert record['success'] and record['reason'] == '' and record['attempts'] == 2
    assert record['depth_past_ostium'] is None and math.isclose(record['heading_error_deg'], 10.0)
    assert record['path_mm'] == [[12.3, -0.1, 100.0]] and record['log'] == ['a line']
    assert json.loads(json.dumps(record)) == record


def test_a_failed_record_carries_its_reason():
    result = GoalResult('left_renal', Outcome.TIMEOUT, 'not in left_renal after 60 s', 60.0, 0.1, 0.2, 0.05, 1.0,
                        0.0, float('nan'), 3, 0.0)
    record = goal_record(result, 0, PLANNER)
    assert not record['success'] and record['type'] == 'renal' and record['reason'] == 'timeout'
    assert record['heading_error_deg'] is None and record['path_mm'] == [] and record['log'] == []


def test_the_reasons_of_failures():
    assert reason_kind(Outcome.WALL_FORCE_EXCEEDED, '1.31 N on a wall in advance (limit 1.00 N)', 12.0) \
        == 'wall force limit in advance'
    assert reason_kind(Outcome.WALL_FORCE_EXCEEDED, '1.31 N on a wall (limit 1.0 N)', 0.0) \
        == 'force > limit at the start (left by the last goal)'
    assert reason_kind(Outcome.WALL_FORCE_EXCEEDED, '1.31 N on a wall (limit 1.0 N)', 3.0) == 'wall force limit'
    assert reason_kind(Outcome.TIMEOUT, 'not in superior_mesenteric after 60 s', 60.0) == 'timeout'
    assert reason_kind(Outcome.NONE, '', 10.0) == ''


def test_the_first_reason_that_matches_wins_and_an_unknown_one_is_the_outcome():
    # 'not in ' is in the message too: the more specific reason comes first
    message = 'left_renal: not counted by the tracker: held 1 s at the planned pose, tip not in the branch'
    assert reason_kind(Outcome.TIMEOUT, message, 5.0) == 'tip not in the branch'
    assert reason_kind(Outcome.GAVE_UP, 'something new', 5.0) == 'gave_up'
