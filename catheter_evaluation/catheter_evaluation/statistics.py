"""The statistics of ``make eval`` over its goal records: which targets are in reach, success over them with a
Wilson interval, the planning query checked, forces and times, reasons tallied. No rclpy.

A target (one anatomy's branch on one access: ``target_key``) is **in reach**
unless the planner calls it OUT_OF_REACH and nothing entered it: a target
the planner attempts counts in reach whatever its geometry (failing it is a
failure), and so does a **false OUT_OF_REACH**: one the planner called out
of reach that its control attempt (or any other method) entered. A **true
OUT_OF_REACH** is one whose control ran and did not enter, and none of the
other methods did either; it leaves the denominators. An OUT_OF_REACH whose
control did not run (``--controls``) is **unchecked**: out of the
denominators too, and counted apart. Every method's success is over the
same targets in reach.
"""

import math
import statistics   # the standard library's (absolute imports): this module is catheter_evaluation.statistics

from catheter_navigation.cannulation import Outcome
from catheter_evaluation.records import COLUMNS, CONTROL, PLANNER, reason_kind

GROUPS = ('renal', 'SMA', 'IMA', 'all')
LOW_FORCE = 0.5     # N: a goal at or under it is gentle (the share the tables give)
FORCE_LIMIT = 1.0   # N: the navigator's goal limit; the tables say whether every goal stayed at or under it

IN_REACH, TRUE_OUT, UNCHECKED, NOT_RUN = 'in reach', 'true out of reach', 'unchecked', 'not run'


def wilson(successes, n, z=1.96):
    """(low, high) of the Wilson score interval of a proportion ((nan, nan) for n = 0)."""
    if n == 0:
        return float('nan'), float('nan')
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def _median(values):
    return statistics.median(values) if values else float('nan')


def _max(values):
    return max(values) if values else float('nan')


def _mean(values):
    return statistics.fmean(values) if values else float('nan')


def _share(part, whole):
    return part / whole if whole else float('nan')


def tally(records):
    """{reason: count} of ``records``, most frequent first."""
    counts = {}
    for r in records:
        counts[r['reason']] = counts.get(r['reason'], 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def target_key(record):
    """One target of the run: (family, anatomy, access, target)."""
    return record.get('family', ''), record['anatomy'], record.get('access', ''), record['target']


def reach(records):
    """{target key: IN_REACH, TRUE_OUT, UNCHECKED or NOT_RUN} for every target the planner has a record of."""
    entered = {target_key(r) for r in records if r['success']}
    controlled = {target_key(r) for r in records if r['method'] == CONTROL and r['outcome'] != 'NOT_RUN'}
    status = {}
    for r in records:
        if r['method'] != PLANNER:
            continue
        key = target_key(r)
        if r['outcome'] == 'NOT_RUN':
            status[key] = NOT_RUN
        elif r['outcome'] != 'OUT_OF_REACH' or key in entered:
            status[key] = IN_REACH
        else:
            status[key] = TRUE_OUT if key in controlled else UNCHECKED
    return status


def verdict_matches(record, status):
    """Whether the planning query's verdict on ``record``'s target matches what the attempts did (a
    reachable verdict: the planner entered; an out-of-reach one: the target is a true OUT_OF_REACH), or None
    where there is no verdict or nothing to match it with (not run, an unchecked OUT_OF_REACH)."""
    verdict, state = record.get('verdict'), status.get(target_key(record))
    if verdict is None or state in (None, NOT_RUN, UNCHECKED):
        return None
    return bool(record['success']) if verdict == 'reachable' else state == TRUE_OUT


def _ratios(records, predicted, measured):
    """The ratios predicted / measured over ``records`` where both are known and the measure is positive."""
    return [r[predicted] / r[measured] for r in records
            if r.get(predicted) is not None and r.get(measured) is not None and r[measured] > 0.0]


def _method_statistics(rs, status, all_records, method):
    in_reach = [r for r in rs if status.get(target_key(r), IN_REACH) == IN_REACH and r['outcome'] != 'NOT_RUN']
    ran = [r for r in rs if r['outcome'] not in ('OUT_OF_REACH', 'NOT_RUN') and (r['time'] or 0.0) > 0.0]
    ok = [r for r in rs if r['success']]
    out = [r for r in rs if r['outcome'] == 'OUT_OF_REACH']
    false_out = [r for r in out if status.get(target_key(r)) == IN_REACH]
    low, high = wilson(len(ok), len(in_reach))
    forces = [r['max_wall_force'] for r in ran if r['max_wall_force'] is not None]
    result = {
        'n': len(rs), 'not_run': sum(r['outcome'] == 'NOT_RUN' for r in rs), 'in_reach': len(in_reach),
        'successes': len(ok), 'success_rate': _share(len(ok), len(in_reach)), 'wilson95': (low, high),
        'out_of_reach': len(out), 'false_out_of_reach': len(false_out),
        'true_out_of_reach': sum(status.get(target_key(r)) == TRUE_OUT for r in rs),
        'unchecked_out_of_reach': sum(status.get(target_key(r)) == UNCHECKED for r in rs),
        'out_of_reach_reasons': tally(out), 'false_out_of_reach_reasons': tally(false_out),
        'moved': len(ran),
        'failure_reasons': tally([r for r in rs if r['outcome'] != 'OUT_OF_REACH' and not r['success']]),
        'failed_attempts': tally([{'reason': reason_kind(Outcome.GAVE_UP, line)}
                                  for r in rs for line in r.get('log', ()) if 'failed:' in line]),
        'time_median': _median([r['time'] for r in ok]), 'time_max': _max([r['time'] for r in ok]),
        'force_max': _max(forces), 'force_max_median': _median(forces),
        'force_low_share': _share(sum(f <= LOW_FORCE for f in forces), len(forces)),
        'force_all_within_limit': all(f <= FORCE_LIMIT for f in forces) if forces else None,
        'force_mean': _mean([r['mean_wall_force'] for r in ran]),
        'safe_share': _mean([r['safe_share'] for r in ran]),
        'path_median': _median([r['path_length'] for r in ran]),
    }
    if method != PLANNER:
        # the planner on the same targets in reach (a method beside it may run on the first anatomies only)
        same = {target_key(r) for r in in_reach}
        entered = sum(r['success'] for r in all_records if r['method'] == PLANNER and target_key(r) in same)
        result.update({'planner_same_targets': len(same), 'planner_same_successes': entered,
                       'planner_same_rate': _share(entered, len(same))})
    if method == PLANNER:
        keys = {target_key(r) for r in rs}
        controls = [r for r in all_records if r['method'] == CONTROL and target_key(r) in keys]
        matches = [m for m in (verdict_matches(r, status) for r in rs) if m is not None]
        result.update({
            'controls': sum(r['outcome'] != 'NOT_RUN' for r in controls),
            'controls_entered': sum(r['success'] for r in controls),
            'control_reasons': tally([r for r in controls if not r['success']]),
            'verdicts_checked': len(matches), 'verdicts_matched': sum(matches),
            'verdict_match_share': _share(sum(matches), len(matches)),
            'predicted_force_ratio_median': _median(_ratios(ok, 'predicted_max_force', 'max_wall_force')),
            'predicted_time_ratio_median': _median(_ratios(ok, 'predicted_time', 'time')),
        })
    return result


def summarize(records):
    """{(group, method): statistics} over the goal records; groups GROUPS (any other branch type of the records
    before 'all'), methods COLUMNS (planner, reactive, baseline; the controls count in the planner's).

    Success is over the targets in reach (``reach``). Times are over the successful goals; forces, the safe
    share and path length over the goals that moved (``moved``: not out of reach, and not ended at their
    first sample, as a navigator goal does that starts with the last one's wall force over the limit): the
    largest per-goal maximum, the median of per-goal maxima, the share of per-goal maxima at or under
    LOW_FORCE, whether all are at or under FORCE_LIMIT, the mean of per-goal means, the mean of per-goal
    safe shares. The reactive entry's and the baseline's also: the planner's success on their targets in
    reach (``planner_same_*``: a paired comparison where they ran on a subset). The planner's also: the
    controls run and entered, the planning query's verdicts checked
    against the attempts (``verdict_matches``), and the median ratio of the plan's predicted largest force
    and time to the measured ones over its successful goals.
    """
    status = reach(records)
    summary = {}
    # a branch type beyond GROUPS (the bundled aaa's celiac trunk, a lab's own branch) gets a group of its own
    others = [t for t in dict.fromkeys(r['type'] for r in records) if t not in GROUPS]
    for group in GROUPS[:-1] + tuple(others) + GROUPS[-1:]:
        grouped = [r for r in records if group == 'all' or r['type'] == group]
        for method in COLUMNS:
            rs = [r for r in grouped if r['method'] == method]
            summary[(group, method)] = _method_statistics(rs, status, grouped, method)
    return summary


def recommended_access(records):
    """The planning query's recommended access checked, over every target of every anatomy (one per anatomy
    and branch, whatever its accesses): how many the planner entered from the recommended access, and from
    any access. Targets without a recommendation (the query could not run) are left out."""
    targets = {}
    for r in records:
        if r['method'] == PLANNER and r.get('verdict') is not None:
            entry = targets.setdefault((r.get('family', ''), r['anatomy'], r['target']), [False, False, False])
            entry[0] |= bool(r.get('recommended'))
            entry[1] |= bool(r.get('recommended')) and r['success']
            entry[2] |= r['success']
    counted = [e for e in targets.values() if e[0]]
    entered = sum(e[1] for e in counted)
    low, high = wilson(entered, len(counted))
    return {'n': len(counted), 'entered': entered, 'share': _share(entered, len(counted)), 'wilson95': (low, high),
            'entered_any_access': sum(e[2] for e in counted),
            'share_any_access': _share(sum(e[2] for e in counted), len(counted))}

