"""bench_console's pure parts: the real-time factor summary and make bench's table rows."""

import math

from bench.bench_console import LOWEST_RTF_GOAL, pooled, summary
from bench.run_all import console_rows


def test_the_summary_leaves_out_missing_reports():
    assert summary([2.0, math.nan, 1.0, 3.0]) == {'median': 2.0, 'lowest': 1.0, 'reports': 3}
    assert summary([])['reports'] == 0


def test_the_table_has_the_consoles_cpu_and_both_real_time_factors_against_the_goal():
    def run(console, lowest):
        out = {'console': console, 'rtf_reports': [2.0, lowest, 3.0], 'cpu': {'sim_node': 0.3}}
        if console:
            out.update(cpu={'sim_node': 0.3, 'catheter_console': 0.05}, client_snapshots_per_s=20.0)
        return out
    runs = [run(False, 1.6), run(True, 0.9), run(False, 1.2), run(True, 1.1)]
    both = pooled(runs)
    assert both['without']['rtf'] == {'median': 2.0, 'lowest': 1.2, 'reports': 6}
    assert both['with']['cpu']['catheter_console'] == 0.05 and both['with']['runs'] == 2
    rows = console_rows({'lowest_rtf_goal': LOWEST_RTF_GOAL, 'pooled': both})
    assert rows[0][0] == '9 console' and rows[0][2] == '0.050'
    assert [row[4] for row in rows[1:]] == ['yes', 'NO']
    assert console_rows(None) == []
