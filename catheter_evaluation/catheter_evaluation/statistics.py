"""The statistics of ``make eval`` over its goal records: success with a Wilson interval, reasons tallied. No rclpy."""

import math
import statistics   # the standard library's (absolute imports): this module is catheter_evaluation.statistics

from catheter_navigation.cannulation import Outcome
from catheter_evaluation.records import BASELINE, NAVIGATOR, reason_kind

GROUPS = ('renal', 'SMA', 'IMA', 'all')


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


def tally(records):
    """{reason: count} of ``records``, most frequent first."""
    counts = {}
    for r in records:
        counts[r['reason']] = counts.get(r['reason'], 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def summarize(records):
    """{(group, method): statistics} over the goal records; groups GROUPS (any other branch type of the records
    before 'all'), methods navigator and baseline.

    Success is over every goal (out of reach counts as a failure). Times are over the successful
    goals; forces, safe share and path length over the goals that moved (``moved``: not out of
    reach, and not ended at their first sample, as a navigator goal does that starts with the last
    one's wall force over the limit): the largest per-goal maximum, the median of per-goal maxima,
    the mean of per-goal means, the mean of per-goal safe shares.
    """
    summary = {}
    # a branch type beyond GROUPS (the bundled aaa's celiac trunk, a lab's own branch) gets a group of its own
    others = [t for t in dict.fromkeys(r['type'] for r in records) if t not in GROUPS]
    for group in GROUPS[:-1] + tuple(others) + GROUPS[-1:]:
        for method in (NAVIGATOR, BASELINE):
            rs = [r for r in records if r['method'] == method and (group == 'all' or r['type'] == group)]
            ran = [r for r in rs if r['outcome'] != 'OUT_OF_REACH' and (r['time'] or 0.0) > 0.0]
            ok = [r for r in rs if r['success']]
            out = [r for r in rs if r['outcome'] == 'OUT_OF_REACH']
            low, high = wilson(len(ok), len(rs))
            summary[(group, method)] = {
                'n': len(rs), 'successes': len(ok), 'success_rate': len(ok) / len(rs) if rs else float('nan'),
                'wilson95': (low, high), 'out_of_reach': len(out), 'out_of_reach_reasons': tally(out),
                'moved': len(ran),
                'failure_reasons': tally([r for r in rs if r['outcome'] != 'OUT_OF_REACH' and not r['success']]),
                'failed_attempts': tally([{'reason': reason_kind(Outcome.GAVE_UP, line)}
                                          for r in rs for line in r.get('log', ()) if 'failed:' in line]),
                'time_median': _median([r['time'] for r in ok]), 'time_max': _max([r['time'] for r in ok]),
                'force_max': _max([r['max_wall_force'] for r in ran]),
                'force_max_median': _median([r['max_wall_force'] for r in ran]),
                'force_mean': _mean([r['mean_wall_force'] for r in ran]),
                'safe_share': _mean([r['safe_share'] for r in ran]),
                'path_median': _median([r['path_length'] for r in ran]),
            }
    return summary
