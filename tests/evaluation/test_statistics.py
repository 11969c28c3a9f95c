"""The evaluation's statistics (catheter_evaluation.statistics) on small made-up records: pure, no physics."""

import math

from catheter_evaluation.records import BASELINE, NAVIGATOR
from catheter_evaluation.statistics import GROUPS, summarize, tally, wilson
from tests.evaluation import made_up


def test_the_wilson_interval():
    low, high = wilson(0, 10)
    assert low == 0.0 and 0.25 < high < 0.35
    low, high = wilson(10, 10)
    assert 0.65 < low < 0.75 and high == 1.0
    low, high = wilson(15, 30)
    assert low < 0.5 < high and math.isclose(0.5 - low, high - 0.5)
    # the textbook value for 5 of 10
    assert all(math.isclose(x, y, abs_tol=5e-5) for x, y in zip(wilson(5, 10), (0.2366, 0.7634)))
    assert all(math.isnan(x) for x in wilson(0, 0))


def test_tally_counts_the_reasons_most_frequent_first_then_by_name():
    records = [{'reason': r} for r in ('b', 'a', 'c', 'c', 'a', 'c')]
    assert list(tally(records).items()) == [('c', 3), ('a', 2), ('b', 1)]
    assert tally([]) == {}


def test_every_group_and_method_is_summarized():
    summary = summarize(made_up.records())
    assert set(summary) == {(g, m) for g in GROUPS for m in (NAVIGATOR, BASELINE)}
    assert sum(summary[(g, NAVIGATOR)]['n'] for g in GROUPS[:-1]) == summary[('all', NAVIGATOR)]['n']


def test_the_statistics_of_made_up_goals():
    summary = summarize(made_up.records())
    nav, base = summary[('all', NAVIGATOR)], summary[('all', BASELINE)]
    assert nav['n'] == 12 and nav['successes'] == 3 and nav['out_of_reach'] == 3
    assert nav['success_rate'] == 0.25 and nav['wilson95'] == wilson(3, 12)
    assert nav['out_of_reach_reasons'] == {'turn beyond the bends': 3}
    assert nav['failure_reasons'] == {'force > limit at the start (left by the last goal)': 3,
                                      'tip did not drop into the ostium': 3}
    assert summary[('renal', NAVIGATOR)]['n'] == 6
    assert summary[('renal', NAVIGATOR)]['successes'] == 3
    # the wall force goal ended at its first sample: it did not move, and counts in no force statistic
    assert nav['time_median'] == 10.0 and nav['force_max'] == 0.3 and nav['moved'] == 6
    assert nav['failed_attempts'] == {'tip did not drop into the ostium': 3}
    assert base['successes'] == 8 and base['failure_reasons'] == {'tip not in the branch': 4}
    assert base['time_median'] == 20.0 and base['failed_attempts'] == {}


def test_times_are_over_successes_and_forces_over_the_goals_that_moved():
    records = made_up.records()
    for r, (time, force, path) in zip([r for r in records if r['method'] == NAVIGATOR and r['type'] == 'renal'],
                                      [(4.0, 0.2, 0.1), (0.0, 0.0, 0.0), (10.0, 0.4, 0.3),
                                       (0.0, 0.0, 0.0), (30.0, 0.6, 0.2), (0.0, 0.0, 0.0)]):
        r.update(time=time, max_wall_force=force, mean_wall_force=force / 2, path_length=path)
    renal = summarize(records)[('renal', NAVIGATOR)]
    # the left renals entered in 4, 10 and 30 s; the right ones out of reach, not moved
    assert renal['moved'] == 3 and renal['time_median'] == 10.0 and renal['time_max'] == 30.0
    assert renal['force_max'] == 0.6 and renal['force_max_median'] == 0.4
    assert math.isclose(renal['force_mean'], 0.2) and renal['path_median'] == 0.2 and renal['safe_share'] == 1.0


def test_a_group_without_goals_has_no_numbers():
    records = [r for r in made_up.records() if r['type'] != 'IMA']
    ima = summarize(records)[('IMA', NAVIGATOR)]
    assert ima['n'] == 0 and ima['successes'] == 0 and ima['moved'] == 0
    assert all(math.isnan(x) for x in (ima['success_rate'], *ima['wilson95'], ima['time_median'],
                                       ima['force_max'], ima['force_mean'], ima['path_median']))
    assert ima['failure_reasons'] == {} and ima['out_of_reach_reasons'] == {}
