"""Which operator command each rack_command and each bus goal write reflects (no rclpy).

Resolved-rate control integrates the velocity, so a rack_command carries no
copy of the command that caused it. The bench therefore encodes the command
number in the velocity's direction: command k asks, on ``bend_velocity``,
for bending rates of constant size in one of 8 directions, in the order of
PATTERN: both segments' bending vectors go round an octagon in their (u, v)
planes, 45 deg per command, so the catheter comes back to where it started
every cycle (bend rates integrate exactly: no drift into a limit) and
consecutive rack positions always differ. Each cycle ends with one zero
command: a fresh deadman press, after which kinematics_node resumes if it
held (a command or feedback timeout); it moves nothing and is not timed. (Tip velocity would
not do: damped least squares is not integrable, and a closed loop of tip
commands drifts the bends into their limits within half a minute.) From two
consecutive rack_commands the bench recovers the configuration step (the
tendon map is a linear solve) and compares its direction with the 8; the
best match (cosine >= MIN_COSINE) names the direction, and the command is
the newest one of that direction published before the rack_command's tick.

Each command's latency is the time to the first output that reflects it or
a newer command (a command superseded by a newer one before any tick is
reflected by that newer one; it is counted as superseded, not lost). A
goal write on the bus is matched to the newest rack_command received before
it whose positions convert to the same goal ticks.
"""

import math

import numpy as np

DIRECTIONS = 8
PATTERN = tuple(range(DIRECTIONS)) + (None,)   # None: the zero command (deadman press)
MIN_COSINE = 0.95


def direction_of(number):
    """Direction index (0..7) of command ``number``; None for a zero command."""
    return PATTERN[number % len(PATTERN)]


def timed(numbers):
    """Which of the command ``numbers`` move (and so can be timed): not the zero ones."""
    return np.array([direction_of(int(n)) is not None for n in numbers], dtype=bool)


def bend_rates(direction, rate, segments):
    """(u_rates, v_rates) in rad/s of direction ``direction``: every segment alike (None: zero)."""
    if direction is None:
        return [0.0] * segments, [0.0] * segments
    angle = 2.0 * math.pi * direction / DIRECTIONS
    return [rate * math.cos(angle)] * segments, [rate * math.sin(angle)] * segments


def _step_direction(direction, segments):
    u, v = bend_rates(direction, 1.0, segments)
    step = np.column_stack([u, v]).reshape(-1)
    return step / np.linalg.norm(step)


class DirectionDecoder:
    """Recovers the direction index (0..7) behind the step between two rack_commands."""

    def __init__(self, model):
        self.model = model
        self._directions = np.array([_step_direction(i, model.n_segments)
                                     for i in range(DIRECTIONS)])

    def decode(self, racks_before, racks_after):
        """(direction index or None, cosine): None when the racks held or nothing matched."""
        observed = (self.model.configuration_from_racks(np.asarray(racks_after, dtype=float))
                    - self.model.configuration_from_racks(np.asarray(racks_before, dtype=float)))
        size = np.linalg.norm(observed)
        if size < 1e-12:
            return None, 0.0
        cosines = self._directions @ observed / size
        best = int(np.argmax(cosines))
        return (best if cosines[best] >= MIN_COSINE else None), float(cosines[best])


def command_in_force(direction, tick_time, publish_times):
    """Number of the newest command of ``direction`` published before ``tick_time``; -1 if none."""
    newest = int(np.searchsorted(publish_times, tick_time, side='right')) - 1
    if direction is None:
        return -1
    for number in range(newest, max(newest - len(PATTERN), -1), -1):
        if direction_of(number) == direction:
            return number
    return -1


def first_reflections(output_commands, output_times, publish_times, end_margin=0.0):
    """Per command: latency (s) to the first output reflecting it or a newer command.

    ``output_commands`` are the command numbers the outputs reflect, in
    arrival order (-1: unknown, ignored); ``output_times`` their arrival
    times. Returns (latencies with NaN where nothing followed, reflected
    exactly: bool array). Commands published later than ``end_margin``
    before the last output are left out (NaN) by the caller's choice of
    margin, so that the end of a run does not count as loss.
    """
    publish_times = np.asarray(publish_times, dtype=float)
    commands = np.asarray(output_commands, dtype=np.int64)
    times = np.asarray(output_times, dtype=float)
    valid = commands >= 0
    commands, times = commands[valid], times[valid]
    latencies = np.full(publish_times.size, np.nan)
    exact = np.zeros(publish_times.size, dtype=bool)
    if commands.size == 0:
        return latencies, exact
    newest_so_far = np.maximum.accumulate(commands)
    first = np.searchsorted(newest_so_far, np.arange(publish_times.size), side='left')
    has = first < commands.size
    latencies[has] = times[first[has]] - publish_times[has]
    exact[np.unique(commands[(commands >= 0) & (commands < publish_times.size)])] = True
    latencies[publish_times > times[-1] - end_margin] = np.nan
    return latencies, exact


def goal_commands(goal_times, goal_ticks, rack_times, rack_ticks, rack_commands, window=0.1):
    """Per goal write: the command number of the newest rack_command with equal ticks.

    Only rack_commands published (``rack_times``) before the goal write and at most
    ``window`` s earlier count; -1 when none matches.
    """
    by_ticks = {}
    for time, ticks, number in zip(rack_times, rack_ticks, rack_commands):
        by_ticks.setdefault(tuple(int(t) for t in ticks), []).append((time, number))
    result = []
    for time, ticks in zip(goal_times, goal_ticks):
        number = -1
        for rack_time, rack_number in reversed(by_ticks.get(tuple(int(t) for t in ticks), [])):
            if rack_time <= time:
                if time - rack_time <= window:
                    number = rack_number
                break
        result.append(number)
    return np.array(result, dtype=np.int64)
