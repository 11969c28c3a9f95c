"""The benchmarks' arithmetic: percentiles, lateness classes, jitter, CPU, wire bytes, profiles."""

import math

import numpy as np
import pytest

from bench import stats


def test_percentiles_ignore_missing_samples():
    result = stats.percentiles([1.0, 2.0, 3.0, math.nan, 4.0])
    assert result['n'] == 4 and result['max'] == 4.0
    assert result['p50'] == pytest.approx(2.5)
    assert math.isnan(stats.percentiles([])['p50'])


@pytest.mark.parametrize('period, late, too_late', [
    (0.01, 0.002, 0.010),     # 100 Hz: 0.2 x period, one period
    (0.002, 0.0004, 0.002),   # 500 Hz
    (0.1, 0.005, 0.050),      # 10 Hz: the 5 ms and 50 ms caps
])
def test_irobot_thresholds(period, late, too_late):
    assert stats.lateness_thresholds(period) == pytest.approx((late, too_late))


def test_too_late_is_not_also_late_and_missing_is_lost():
    counts = stats.classify_latencies([0.001, 0.003, 0.009, 0.011, math.nan], 0.01, lost=2)
    assert (counts['late'], counts['too_late'], counts['lost']) == (2, 1, 3)


def test_period_jitter_of_a_steady_and_a_late_tick():
    times = np.arange(101) * 0.01
    assert stats.period_jitter(times, 0.01)['p99'] == pytest.approx(0.0, abs=1e-9)
    times[50] += 0.004   # one tick 4 ms late: periods of 14 and 6 ms
    result = stats.period_jitter(times, 0.01)
    assert result['max'] == pytest.approx(0.4)
    assert result['missed'] == 0.0
    times = np.delete(np.arange(101) * 0.01, 50)   # one tick missed: a 20 ms period
    assert stats.period_jitter(times, 0.01)['missed'] == pytest.approx(1 / 99)


def test_cpu_share():
    assert stats.cpu_share(1.0, 1.6, 10.0, 70.0) == pytest.approx(0.01)


def test_wire_bytes_of_one_cycle_match_the_protocol_pages():
    # Sync Write 34 B + Fast Sync Read request 18 B + reply 64 B (XL330 facts)
    assert stats.sync_write_bytes(4, 4) == 34
    assert stats.fast_sync_read_bytes(4, 10) == 18 + 64
    assert stats.cycle_minimum_bytes(4) == 116
    assert stats.cycle_minimum_bytes(4, fast=False) == 34 + 18 + 4 * 21
    # the slow loop: hardware error (1 B), supply (3 B), RAM marker (2 B), watchdog (1 B)
    assert stats.status_read_bytes(4) == 46 + 54 + 50 + 46
    assert stats.expected_bytes_per_cycle(4, 100.0, 2.0) == pytest.approx(116 + 196 / 50)
    assert stats.bus_bound_cycle_rate(1_000_000, 116) == pytest.approx(862.07, abs=0.01)


def test_growth_exponent():
    sizes = [2, 4, 8, 16]
    assert stats.growth_exponent(sizes, [3.0 * n ** 2 for n in sizes]) == pytest.approx(2.0)


def test_profile_summary_attributes_samples_to_leaves_and_to_our_code():
    lines = [
        'main (a/catheter_x/node.py:3);step (a/catheter_x/loop.py:10);solve (numpy/linalg.py:5) 6',
        'main (a/catheter_x/node.py:3);spin (rclpy/executors.py:7) 3',
        'idle (rclpy/executors.py:9) 1',
        'garbage',
    ]
    summary = stats.profile_summary(lines)
    assert summary['samples'] == 10
    assert summary['leaf'][0] == ('solve (numpy/linalg.py)', 0.6)
    assert dict(summary['ours']) == {'step (a/catheter_x/loop.py)': 0.6,
                                     'main (a/catheter_x/node.py)': 0.3,
                                     '(outside our code)': 0.1}
