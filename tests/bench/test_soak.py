"""The soak's summary arithmetic: loop timing of an interval, growth after the warm-up,
slope, missed-tick rates and their drift (bench/soak_stats.py; no ROS, no processes)."""

import math

import numpy as np
import pytest

from bench import soak_stats

TIMES = np.arange(0.0, 190.0, 10.0)   # samples every 10 s of a 3-minute run


def test_interval_timing_of_steady_late_and_missed_ticks():
    steady = soak_stats.interval_timing(np.arange(101) * 0.01, 0.01)
    assert steady['periods'] == 100 and steady['missed'] == 0 and steady['missed_share'] == 0.0
    assert steady['p50'] == pytest.approx(0.0, abs=1e-9)
    assert steady['p99'] == pytest.approx(0.0, abs=1e-9)
    ticks = np.delete(np.arange(101) * 0.01, [30, 60])   # two ticks missed: 20 ms periods
    ticks[10] += 0.004                                   # one 4 ms late: 14 and 6 ms
    result = soak_stats.interval_timing(ticks[::-1], 0.01)   # order does not matter
    assert result['periods'] == 98 and result['missed'] == 2
    assert result['missed_share'] == pytest.approx(2 / 98)
    assert result['p50'] == pytest.approx(0.0, abs=1e-9)
    assert result['p99'] == pytest.approx(1.0, rel=0.05)   # the missed ones: +100 %
    # a period of exactly 1.5 nominal is late, not missed
    assert soak_stats.interval_timing([0.0, 0.015, 0.025], 0.01)['missed'] == 0


def test_interval_timing_without_periods_is_nan_not_an_error():
    for ticks in ([], [1.0]):
        result = soak_stats.interval_timing(ticks, 0.01)
        assert result['periods'] == 0 and result['missed'] == 0
        assert math.isnan(result['missed_share']) and math.isnan(result['p99'])


def test_growth_counts_from_the_first_sample_after_the_warm_up():
    rss = 50.0 + np.where(TIMES < 60.0, TIMES * 0.5, 30.0 + (TIMES - 60.0) * 0.01)
    # the start-up ramp (30 MB in the first minute) is not growth: 1.2 MB after it
    assert soak_stats.growth_after_warmup(TIMES, rss, 60.0) == pytest.approx(1.2)
    assert soak_stats.growth_after_warmup(TIMES, rss, 0.0) == pytest.approx(31.2)
    assert math.isnan(soak_stats.growth_after_warmup(TIMES, rss, 180.0))   # one sample
    kept_times, kept = soak_stats.after_warmup(TIMES, rss, 60.0)
    assert kept_times[0] == 60.0 and kept[0] == pytest.approx(80.0) and kept.size == 13


def test_slope_is_least_squares_and_in_mb_per_10_minutes_after_the_warm_up():
    assert soak_stats.slope([0.0, 1.0, 2.0], [1.0, 3.0, 5.0]) == pytest.approx(2.0)
    # noise around a line: least squares, not the end points
    assert soak_stats.slope([0.0, 1.0, 2.0, 3.0], [0.0, 2.0, 0.0, 2.0]) == pytest.approx(0.4)
    assert math.isnan(soak_stats.slope([5.0], [1.0]))
    assert math.isnan(soak_stats.slope([5.0, 5.0], [1.0, 2.0]))
    rss = 50.0 + np.where(TIMES < 60.0, TIMES * 0.5, 30.0 + (TIMES - 60.0) * 0.001)
    # 0.001 MB/s = 0.6 MB per 10 min; the warm-up's ramp does not count
    assert soak_stats.slope_per_10_minutes(TIMES, rss, 60.0) == pytest.approx(0.6)
    flat = np.full(TIMES.shape, 42.0)
    assert soak_stats.slope_per_10_minutes(TIMES, flat, 60.0) == pytest.approx(0.0, abs=1e-12)


def test_missed_rate_sums_ticks_not_shares():
    # 1 of 1000 and 10 of 100: 11 of 1100, not the mean of 0.1 % and 10 %
    assert soak_stats.missed_rate([1, 10], [1000, 100]) == pytest.approx(0.01)
    assert math.isnan(soak_stats.missed_rate([], []))
    assert math.isnan(soak_stats.missed_rate([0], [0]))


def test_thirds_of_the_samples():
    assert soak_stats.thirds(12) == (slice(0, 4), slice(8, 12))
    assert soak_stats.thirds(13) == (slice(0, 4), slice(9, 13))   # the middle takes the rest
    assert soak_stats.thirds(2) == (slice(0, 0), slice(2, 2))


def test_drift_of_the_missed_tick_rate_after_the_warm_up():
    periods = np.full(TIMES.shape, 1000)
    # 5 % missed during the warm-up; then 1 % steady, with per-sample noise
    missed = np.where(TIMES < 60.0, 50, 10) + np.tile([-2, 2], TIMES.size)[:TIMES.size]
    steady = soak_stats.missed_drift(TIMES, missed, periods, 60.0)
    assert steady['samples_per_third'] == 4                  # 13 samples after the warm-up
    assert steady['first'] == pytest.approx(0.01, abs=0.001)
    assert steady['drift'] == pytest.approx(0.0, abs=0.001)
    assert steady['noise'] > 0 and soak_stats.within_noise(steady['drift'], steady['noise'])
    # a loop that gets worse: 1 % rising to about 2 % over the run
    worse = (10 + np.maximum(0.0, TIMES - 60.0) / 12.0).round().astype(int)
    drifting = soak_stats.missed_drift(TIMES, worse, periods, 60.0)
    assert drifting['last'] > drifting['first']
    assert drifting['drift'] == pytest.approx(drifting['last'] - drifting['first'])
    assert drifting['drift'] == pytest.approx(0.008, abs=0.002)
    assert soak_stats.within_noise(drifting['drift'], drifting['noise']) is False


def test_drift_leaves_out_intervals_without_periods_and_is_nan_when_too_short():
    periods = np.full(TIMES.shape, 1000)
    periods[10] = 0                      # the loop stood still: no rate, no division by 0
    missed = np.full(TIMES.shape, 10)
    result = soak_stats.missed_drift(TIMES, missed, periods, 60.0)
    assert result['samples_per_third'] == 4 and result['drift'] == pytest.approx(0.0)
    short = soak_stats.missed_drift(TIMES[:9], missed[:9], periods[:9], 60.0)   # 3 samples
    assert short['samples_per_third'] == 1 and math.isnan(short['noise'])
    assert soak_stats.within_noise(short['drift'], short['noise']) is None
    empty = soak_stats.missed_drift(TIMES[:6], missed[:6], periods[:6], 60.0)
    assert math.isnan(empty['first']) and math.isnan(empty['drift'])


def test_cpu_share_after_the_warm_up():
    cpu_seconds = np.where(TIMES < 60.0, TIMES * 0.9, 54.0 + (TIMES - 60.0) * 0.2)
    assert soak_stats.cpu_share_after_warmup(TIMES, cpu_seconds, 60.0) == pytest.approx(0.2)
    assert math.isnan(soak_stats.cpu_share_after_warmup(TIMES[:7], cpu_seconds[:7], 60.0))
