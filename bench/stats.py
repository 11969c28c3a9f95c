"""Pure arithmetic of the benchmarks: percentiles, lateness classes, loop jitter, CPU share,
wire bytes, growth exponents. No rclpy, no processes (unit-tested in tests/bench/).
"""

import math

import numpy as np


def percentiles(values, points=(50, 99)):
    """{'p50': .., 'p99': .., 'max': .., 'n': ..} of ``values`` (NaN when empty)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    result = {f'p{p:g}': (float(np.percentile(values, p)) if values.size else math.nan)
              for p in points}
    result['max'] = float(values.max()) if values.size else math.nan
    result['n'] = int(values.size)
    return result


def added_latency(through, plain, points=('p50', 'p99')):
    """What a path adds over another, per percentile: ``through`` - ``plain`` (percentiles() dicts)."""
    return {point: through[point] - plain[point] for point in points}


def lateness_thresholds(period):
    """iRobot ros2-performance's thresholds for a stream of ``period`` s: (late, too late).

    A sample is late above min(0.2 period, 5 ms) and too late above min(period, 50 ms).
    """
    return min(0.2 * period, 0.005), min(period, 0.050)


def classify_latencies(latencies, period, lost=0):
    """Counts of late and too-late samples (too late is not also counted late) and ``lost``.

    ``latencies`` in s; NaN entries (no arrival) are counted lost as well.
    """
    late_limit, too_late_limit = lateness_thresholds(period)
    latencies = np.asarray(latencies, dtype=float)
    arrived = latencies[np.isfinite(latencies)]
    too_late = int(np.sum(arrived > too_late_limit))
    late = int(np.sum((arrived > late_limit) & (arrived <= too_late_limit)))
    return {'late': late, 'too_late': too_late,
            'lost': int(lost) + int(latencies.size - arrived.size),
            'late_limit_ms': late_limit * 1e3, 'too_late_limit_ms': too_late_limit * 1e3}


def period_jitter(times, nominal):
    """p99 and max of |period - nominal| / nominal over consecutive ``times`` (s).

    Also the share of periods longer than 1.5 nominal (a missed tick).
    """
    times = np.sort(np.asarray(times, dtype=float))
    if times.size < 3:
        return {'p99': math.nan, 'max': math.nan, 'missed': math.nan, 'n': 0,
                'mean_period_ms': math.nan}
    periods = np.diff(times)
    error = np.abs(periods - nominal) / nominal
    return {'p99': float(np.percentile(error, 99)), 'max': float(error.max()),
            'missed': float(np.mean(periods > 1.5 * nominal)), 'n': int(periods.size),
            'mean_period_ms': float(periods.mean() * 1e3)}


def cpu_share(cpu_before, cpu_after, wall_before, wall_after):
    """Process CPU time over wall time, as a share of one core."""
    wall = wall_after - wall_before
    return (cpu_after - cpu_before) / wall if wall > 0 else math.nan


def fast_sync_read_bytes(servos, length):
    """One Fast Sync Read on the wire: request 14 + N, reply 8 + N (L + 4) bytes."""
    return 14 + servos + 8 + servos * (length + 4)


def sync_read_bytes(servos, length):
    """One Sync Read: request 14 + N, replies N (11 + L) bytes."""
    return 14 + servos + servos * (11 + length)


def sync_write_bytes(servos, length):
    """One Sync Write: 14 + N (1 + L) bytes."""
    return 14 + servos * (1 + length)


FEEDBACK_LENGTH = 10     # Present Current(126) .. Present Position(132): 2 + 4 + 4 bytes
GOAL_LENGTH = 4          # Goal Position(116)
# the slow loop's reads: hardware error(70); voltage + temperature(144-146); the RAM
# marker; Bus Watchdog(98)
STATUS_READ_LENGTHS = (1, 3, 2, 1)


def cycle_minimum_bytes(servos, fast=True):
    """The protocol minimum of one control cycle: Sync Write of goals + one feedback read."""
    read = (fast_sync_read_bytes if fast else sync_read_bytes)(servos, FEEDBACK_LENGTH)
    return sync_write_bytes(servos, GOAL_LENGTH) + read


def status_read_bytes(servos, fast=True):
    """The slow loop's group reads (hardware error, supply, power-on marker, watchdog)."""
    read = fast_sync_read_bytes if fast else sync_read_bytes
    return sum(read(servos, length) for length in STATUS_READ_LENGTHS)


def expected_bytes_per_cycle(servos, control_rate, status_rate, fast=True):
    """What driver_node should put on the wire per cycle, status reads amortised."""
    return (cycle_minimum_bytes(servos, fast)
            + status_read_bytes(servos, fast) * status_rate / control_rate)


def bus_bound_cycle_rate(baud, bytes_per_cycle, bits_per_byte=10):
    """Cycles per second the wire alone allows (no return delay, no USB latency)."""
    return baud / (bits_per_byte * bytes_per_cycle)


def growth_exponent(sizes, costs):
    """Slope of log(cost) over log(size): cost ~ size ** slope."""
    sizes, costs = np.log(np.asarray(sizes, dtype=float)), np.log(np.asarray(costs, dtype=float))
    return float(np.polyfit(sizes, costs, 1)[0])


def _frame_name(frame):
    """'func (path/file.py:12)' -> 'func (path/file.py)'."""
    name, _, where = frame.partition(' (')
    return f'{name} ({where.rsplit(":", 1)[0]})' if where else name


def profile_summary(collapsed_lines, top=8, ours=('catheter_',)):
    """Shares of CPU samples from py-spy's collapsed stacks (``--format raw``).

    Returns {'samples': n, 'leaf': [(function, share)], 'ours': [(function, share)]}:
    ``leaf`` by the innermost frame (where the time is spent), ``ours`` by the
    innermost frame of our code (a path containing one of ``ours``), or
    '(outside our code)' for stacks with none (the executor, rclpy, DDS).
    """
    leaf, own, total = {}, {}, 0
    for line in collapsed_lines:
        stack, _, count = line.strip().rpartition(' ')
        if not stack or not count.isdigit():
            continue
        count = int(count)
        frames = stack.split(';')
        total += count
        leaf_name = _frame_name(frames[-1])
        leaf[leaf_name] = leaf.get(leaf_name, 0) + count
        mine = next((f for f in reversed(frames) if any(o in f for o in ours)), None)
        mine = _frame_name(mine) if mine else '(outside our code)'
        own[mine] = own.get(mine, 0) + count

    def ranked(counter):
        return [(name, count / total) for name, count in
                sorted(counter.items(), key=lambda item: -item[1])[:top]] if total else []
    return {'samples': total, 'leaf': ranked(leaf), 'ours': ranked(own)}
