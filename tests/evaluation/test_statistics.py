"""The evaluation's statistics (catheter_evaluation.statistics) on small made-up records: pure, no physics."""

import math

from catheter_navigation.cannulation import Outcome
from catheter_evaluation.records import BASELINE, COLUMNS, CONTROL, PLANNER, REACTIVE, goal_record
from catheter_evaluation.statistics import (GROUPS, IN_REACH, TRUE_OUT, UNCHECKED, reach, recommended_access,
                                            summarize, tally, target_key, verdict_matches, wilson)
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
    assert set(summary) == {(g, m) for g in GROUPS for m in COLUMNS}
    assert CONTROL not in COLUMNS
    assert sum(summary[(g, PLANNER)]['n'] for g in GROUPS[:-1]) == summary[('all', PLANNER)]['n']


def test_a_false_out_of_reach_counts_as_a_failure_and_a_true_one_leaves_the_targets_in_reach():
    records = made_up.records()
    status = reach(records)
    right = {a: status[(made_up.FAMILY, a, made_up.ACCESS, 'right_renal')] for a in range(made_up.ANATOMIES)}
    assert right == {0: IN_REACH, 1: TRUE_OUT, 2: TRUE_OUT}   # anatomy 0's control entered it
    renal = summarize(records)[('renal', PLANNER)]
    # three left renals entered; of the right ones, the false OUT_OF_REACH is in reach and failed
    assert renal['n'] == 6 and renal['in_reach'] == 4 and renal['successes'] == 3
    assert renal['success_rate'] == 0.75 and renal['wilson95'] == wilson(3, 4)
    assert (renal['out_of_reach'], renal['false_out_of_reach'], renal['true_out_of_reach']) == (3, 1, 2)
    assert renal['false_out_of_reach_reasons'] == {'turn beyond the bends': 1}
    assert (renal['controls'], renal['controls_entered'], renal['control_reasons']) == (3, 1, {'timeout': 2})
    # every method's success is over the same targets in reach
    summary = summarize(records)
    assert summary[('renal', REACTIVE)]['in_reach'] == summary[('renal', BASELINE)]['in_reach'] == 4


def test_an_out_of_reach_without_a_control_is_unchecked_and_one_another_method_entered_is_false():
    records = [r for r in made_up.records() if r['method'] != CONTROL]
    status = reach(records)
    assert {status[(made_up.FAMILY, a, made_up.ACCESS, 'right_renal')] for a in range(3)} == {UNCHECKED}
    renal = summarize(records)[('renal', PLANNER)]
    assert renal['in_reach'] == 3 and renal['unchecked_out_of_reach'] == 3 and renal['controls'] == 0
    # the baseline entering a target the planner called out of reach makes that verdict false too
    for r in records:
        if r['method'] == BASELINE and r['target'] == 'right_renal' and r['anatomy'] == 2:
            r.update(outcome='NONE', success=True, reason='', time=20.0)
    assert reach(records)[(made_up.FAMILY, 2, made_up.ACCESS, 'right_renal')] == IN_REACH
    assert summarize(records)[('renal', PLANNER)]['false_out_of_reach'] == 1


def test_the_verdicts_match_what_the_attempts_did():
    records = made_up.records()
    status = reach(records)
    planner = {(r['anatomy'], r['target']): r for r in records if r['method'] == PLANNER}
    assert verdict_matches(planner[(1, 'left_renal')], status) is True        # reachable, entered
    assert verdict_matches(planner[(1, 'superior_mesenteric')], status) is False   # reachable, failed
    assert verdict_matches(planner[(0, 'right_renal')], status) is False      # out of reach, the control entered
    assert verdict_matches(planner[(1, 'right_renal')], status) is True       # out of reach, the control did not
    assert verdict_matches(dict(planner[(1, 'left_renal')], verdict=None), status) is None
    every = summarize(records)[('all', PLANNER)]
    # 3 left renals and 2 right ones match; the SMAs, the IMAs and anatomy 0's right renal do not
    assert (every['verdicts_matched'], every['verdicts_checked']) == (5, 12)
    assert math.isclose(every['verdict_match_share'], 5 / 12)
    # an unchecked out of reach has nothing to match
    unchecked = [r for r in records if r['method'] != CONTROL]
    assert summarize(unchecked)[('all', PLANNER)]['verdicts_checked'] == 9


def test_the_statistics_of_made_up_goals():
    summary = summarize(made_up.records())
    nav, react, base = (summary[('all', m)] for m in (PLANNER, REACTIVE, BASELINE))
    assert nav['n'] == 12 and nav['in_reach'] == 10 and nav['successes'] == 3 and nav['out_of_reach'] == 3
    assert nav['success_rate'] == 0.3 and nav['wilson95'] == wilson(3, 10)
    assert nav['out_of_reach_reasons'] == {'turn beyond the bends': 3}
    assert nav['failure_reasons'] == {'force > limit at the start (left by the last goal)': 3,
                                      'tip did not drop into the ostium': 3}
    # the wall force goal ended at its first sample: it did not move, and counts in no force statistic
    assert nav['time_median'] == 10.0 and nav['force_max'] == 0.3 and nav['moved'] == 6
    assert nav['failed_attempts'] == {'tip did not drop into the ostium': 3}
    assert (react['in_reach'], react['successes'], react['false_out_of_reach']) == (10, 3, 1)
    assert base['successes'] == 6 and base['success_rate'] == 0.6
    assert base['failure_reasons'] == {'tip not in the branch': 3}
    assert base['time_median'] == 20.0 and base['failed_attempts'] == {}
    assert 'controls' not in base and 'verdict_match_share' not in react


def test_the_forces_share_at_or_under_half_a_newton_and_whether_all_are_within_the_limit():
    summary = summarize(made_up.records())
    assert summary[('all', PLANNER)]['force_low_share'] == 1.0
    assert summary[('all', PLANNER)]['force_all_within_limit'] is True
    react = summary[('all', REACTIVE)]   # the left renals at 0.7 N, the SMAs and IMAs at 0.3 N
    assert math.isclose(react['force_low_share'], 6 / 9) and react['force_all_within_limit'] is True
    records = made_up.records()
    records[0]['max_wall_force'] = 1.05
    assert summarize(records)[('renal', PLANNER)]['force_all_within_limit'] is False
    assert summarize(records)[('IMA', PLANNER)]['force_all_within_limit'] is None   # none moved


def test_the_predicted_force_and_time_against_the_measured_as_a_median_ratio():
    summary = summarize(made_up.records())
    renal = summary[('renal', PLANNER)]
    assert renal['predicted_force_ratio_median'] == 2.0 and renal['predicted_time_ratio_median'] == 1.5
    assert math.isnan(summary[('SMA', PLANNER)]['predicted_time_ratio_median'])   # none entered


def test_the_recommended_access_over_every_target_of_a_family():
    records = made_up.records()
    # anatomy 1's left renal is recommended from above, where the planner did not enter it
    records.append(made_up.placed(goal_record(made_up.result('left_renal', Outcome.TIMEOUT, 'not in left_renal '
                                                             'after 60 s', 60.0), 1, PLANNER), access='aorta'))
    for r in records:
        if r['anatomy'] == 1 and r['target'] == 'left_renal' and r['access'] == made_up.ACCESS:
            r['recommended'] = False
    checked = recommended_access(records)
    assert checked['n'] == 12 and checked['entered'] == 2 and checked['entered_any_access'] == 3
    assert checked['wilson95'] == wilson(2, 12) and math.isclose(checked['share'], 2 / 12)
    assert recommended_access([dict(r, verdict=None) for r in records])['n'] == 0


def test_times_are_over_successes_and_forces_over_the_goals_that_moved():
    records = made_up.records()
    for r, (time, force, path) in zip([r for r in records if r['method'] == PLANNER and r['type'] == 'renal'],
                                      [(4.0, 0.2, 0.1), (0.0, 0.0, 0.0), (10.0, 0.4, 0.3),
                                       (0.0, 0.0, 0.0), (30.0, 0.6, 0.2), (0.0, 0.0, 0.0)]):
        r.update(time=time, max_wall_force=force, mean_wall_force=force / 2, path_length=path)
    renal = summarize(records)[('renal', PLANNER)]
    # the left renals entered in 4, 10 and 30 s; the right ones out of reach, not moved
    assert renal['moved'] == 3 and renal['time_median'] == 10.0 and renal['time_max'] == 30.0
    assert renal['force_max'] == 0.6 and renal['force_max_median'] == 0.4
    assert math.isclose(renal['force_mean'], 0.2) and renal['path_median'] == 0.2 and renal['safe_share'] == 1.0


def test_a_group_without_goals_has_no_numbers():
    records = [r for r in made_up.records() if r['type'] != 'IMA']
    ima = summarize(records)[('IMA', PLANNER)]
    assert ima['n'] == 0 and ima['successes'] == 0 and ima['moved'] == 0 and ima['in_reach'] == 0
    assert all(math.isnan(x) for x in (ima['success_rate'], *ima['wilson95'], ima['time_median'],
                                       ima['force_max'], ima['force_mean'], ima['path_median'],
                                       ima['force_low_share'], ima['verdict_match_share']))
    assert ima['failure_reasons'] == {} and ima['out_of_reach_reasons'] == {}


def test_the_target_key_keeps_families_and_accesses_apart():
    r = made_up.records()[0]
    assert target_key(r) == ('normal', 0, 'left_iliac', 'left_renal')
    assert target_key(dict(r, family='aaa')) != target_key(r) != target_key(dict(r, access='aorta'))


def test_a_method_on_the_first_anatomies_only_is_compared_with_the_planner_on_the_same_targets():
    records = [r for r in made_up.records() if r['method'] not in (REACTIVE, BASELINE) or r['anatomy'] == 1]
    summary = summarize(records)
    react, base, nav = (summary[('all', m)] for m in (REACTIVE, BASELINE, PLANNER))
    # anatomy 1: the left renal, the SMA and the IMA in reach; the planner entered the left renal
    assert (react['in_reach'], react['successes']) == (3, 1) and (base['in_reach'], base['successes']) == (3, 3)
    assert (react['planner_same_targets'], react['planner_same_successes']) == (3, 1)
    assert base['planner_same_rate'] == 1 / 3 and nav['in_reach'] == 10 and 'planner_same_rate' not in nav
