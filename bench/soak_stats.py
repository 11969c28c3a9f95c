"""Pure arithmetic of the soak (bench/soak.py): loop timing of one sample interval, memory
growth after the warm-up, its least-squares slope, missed-tick rates of the first and the
last third and their drift. No rclpy, no processes (unit-tested in tests/bench/test_soak.py).

Times are in s, memory in MB (10^6 bytes), rates as shares (0.01 = 1 %).
"""

import math

import numpy as np

from bench import stats

MISSED_FACTOR = 1.5      # a period longer than 1.5 nominal periods is a missed tick


def interval_timing(times, nominal):
    """Loop timing of one interval from its tick times (s) and the nominal period (s).

    Returns p50 and p99 of |period - nominal| / nominal, ``missed`` (the count of
    periods longer than MISSED_FACTOR nominal), ``periods`` (their count) and
    ``missed_share`` (missed / periods; NaN without a period).
    """
    times = np.sort(np.asarray(times, dtype=float))
    periods = np.diff(times)
    error = np.abs(periods - nominal) / nominal
    spread = stats.percentiles(error)
    missed = int(np.sum(periods > MISSED_FACTOR * nominal))
    return {'p50': spread['p50'], 'p99': spread['p99'], 'missed': missed,
            'periods': int(periods.size),
            'missed_share': missed / periods.size if periods.size else math.nan}


def after_warmup(times, values, warmup):
    """The (times, values) of the samples taken at or after ``warmup`` s, as arrays."""
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    keep = times >= warmup
    return times[keep], values[keep]


def growth_after_warmup(times, values, warmup):
    """The last value minus the first one at or after ``warmup``; NaN with fewer than two."""
    _, values = after_warmup(times, values, warmup)
    return float(values[-1] - values[0]) if values.size >= 2 else math.nan


def slope(times, values):
    """Least-squares slope of ``values`` over ``times`` (units per s); NaN if undetermined."""
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    if times.size < 2 or np.ptp(times) == 0:
        return math.nan
    centred = times - times.mean()
    return float(np.dot(centred, values - values.mean()) / np.dot(centred, centred))


def slope_per_10_minutes(times, values, warmup):
    """The least-squares slope after the warm-up, in units per 10 minutes."""
    return slope(*after_warmup(times, values, warmup)) * 600.0


def missed_rate(missed, periods):
    """Missed ticks over periods, summed over samples; NaN without a period."""
    total = int(np.sum(periods))
    return int(np.sum(missed)) / total if total else math.nan


def thirds(count):
    """Index slices of the first and the last third of ``count`` samples (empty below 3)."""
    third = count // 3
    return slice(0, third), slice(count - third, count)


def missed_drift(times, missed, periods, warmup):
    """The missed-tick rate of the first and the last third of the samples after the warm-up.

    Returns ``first``, ``last``, ``drift`` (last - first) and ``noise``: the standard
    error of that difference from the spread of the per-sample rates within each third
    (missed ticks come in bursts, so the count alone would understate it); NaN where
    there are too few samples (a third needs two for its spread).
    """
    times = np.asarray(times, dtype=float)
    missed, periods = np.asarray(missed, dtype=float), np.asarray(periods, dtype=float)
    keep = (times >= warmup) & (periods > 0)
    missed, periods = missed[keep], periods[keep]
    first, last = thirds(missed.size)
    rate_first = missed_rate(missed[first], periods[first])
    rate_last = missed_rate(missed[last], periods[last])
    noise = math.nan
    if missed[first].size >= 2:
        shares = missed / periods
        noise = math.sqrt(np.var(shares[first], ddof=1) / shares[first].size
                          + np.var(shares[last], ddof=1) / shares[last].size)
    return {'first': rate_first, 'last': rate_last, 'drift': rate_last - rate_first,
            'noise': noise, 'samples_per_third': int(missed[first].size)}


def cpu_share_after_warmup(times, cpu_seconds, warmup):
    """CPU seconds over wall seconds between the first sample after the warm-up and the last."""
    times, cpu_seconds = after_warmup(times, cpu_seconds, warmup)
    if times.size < 2:
        return math.nan
    return stats.cpu_share(cpu_seconds[0], cpu_seconds[-1], times[0], times[-1])


def within_noise(drift, noise, sigmas=2.0):
    """True when |drift| is within ``sigmas`` standard errors (None when unknown)."""
    if not (math.isfinite(drift) and math.isfinite(noise)):
        return None
    return abs(drift) <= sigmas * noise
