"""Link quality of the operator's command stream, as kinematics_node receives it (no rclpy).

For every command (tip_velocity or bend_velocity) the node passes its header stamp and its
arrival time, both int ns of the node's clock:

- **age**: arrival - stamp, s. The time the command spent getting here (the operator's
  publish, the network, the executor), if the two machines' clocks agree: with a skewed
  clock the age measures the skew too, and a negative age is a stamp from the future
  (the sender's clock runs ahead). Unstamped commands (stamp 0) have none.
- **gap**: arrival-to-arrival, s, while the stream should go on: only after a command that
  asks for motion (a teleop sends one zero when the deadman is released, then nothing, and
  that silence is the operator's, not the link's). A stream that stopped in motion is an
  open gap, counted up to now (``silent``).

``report(now)`` summarises the commands that arrived in the last ``window`` s: how many,
the latest and the largest age and gap, and whether it warns (largest age beyond
``age_warn``, largest gap beyond ``gap_warn``, or a stamp more than ``age_warn`` ahead).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ['LinkQuality', 'LinkReport', 'asks_for_motion']

_NS = 1e-9


def asks_for_motion(values) -> bool:
    """Whether a command's rates or velocities ask for motion (a non-finite one counts)."""
    return any(v != 0.0 for v in values)


@dataclass(frozen=True)
class LinkReport:
    """The command stream over the last ``window`` s (times in s; None: nothing to say)."""

    window: float
    commands: int              # commands that arrived in the window
    commands_total: int        # since start
    age_latest: float | None   # the newest command's age
    age_max: float | None      # the largest age in the window
    gap_latest: float | None   # the gap before the newest command, if the stream was on
    gap_max: float | None      # the largest gap in the window, the open one included
    silent: float | None       # s since the last command, when that one asked for motion
    future_stamps: int         # commands stamped more than age_warn ahead, since start
    unstamped: int             # commands without a stamp, since start
    warn: bool
    message: str

    def values(self):
        """(key, text) pairs for a diagnostic status: seconds with 4 decimals, '' for None."""
        def seconds(value):
            return '' if value is None else f'{value:.4f}'
        return [('window_s', f'{self.window:g}'), ('commands', str(self.commands)),
                ('commands_total', str(self.commands_total)),
                ('age_latest_s', seconds(self.age_latest)), ('age_max_s', seconds(self.age_max)),
                ('gap_latest_s', seconds(self.gap_latest)), ('gap_max_s', seconds(self.gap_max)),
                ('silent_s', seconds(self.silent)), ('future_stamps', str(self.future_stamps)),
                ('unstamped', str(self.unstamped))]


@dataclass(frozen=True)
class _Arrival:
    time: int                  # ns, the node's clock
    age: float | None          # s
    gap: float | None          # s
    future: bool


class LinkQuality:
    """Ages and gaps of the command stream over a sliding window.

    Parameters
    ----------
    age_warn, gap_warn : float
        Thresholds, s (> 0): a larger age or gap in the window warns.
    window : float
        Length of the window a report covers, s (> 0): the diagnostics period.
    """

    def __init__(self, age_warn: float, gap_warn: float, window: float):
        for name, value in (('age_warn', age_warn), ('gap_warn', gap_warn), ('window', window)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name}: {value} must be a finite number > 0')
        self.age_warn = float(age_warn)
        self.gap_warn = float(gap_warn)
        self.window = float(window)
        self._arrivals: deque[_Arrival] = deque()
        self._last_time: int | None = None      # ns of the newest arrival
        self._last_moving = False               # whether the newest command asked for motion
        self.commands_total = 0
        self.future_stamps = 0
        self.unstamped = 0

    def received(self, stamp: int, arrival: int, moving: bool) -> None:
        """A command stamped ``stamp`` (ns; 0: unstamped) arrived at ``arrival`` (ns);
        ``moving``: whether it asks for motion (``asks_for_motion``)."""
        if self._last_time is not None and arrival < self._last_time:
            self._restart()  # the clock went back (a looping replay): a new stream
        age = None
        future = False
        if stamp > 0:
            age = (arrival - stamp) * _NS
            future = age < -self.age_warn
        else:
            self.unstamped += 1
        gap = (arrival - self._last_time) * _NS if self._last_time is not None and self._last_moving else None
        self._arrivals.append(_Arrival(arrival, age, gap, future))
        self._last_time, self._last_moving = arrival, bool(moving)
        self.commands_total += 1
        self.future_stamps += future

    def _restart(self) -> None:
        self._arrivals.clear()
        self._last_time, self._last_moving = None, False

    def report(self, now: int) -> LinkReport:
        """The last ``window`` s up to ``now`` (ns)."""
        if self._last_time is not None and now < self._last_time:
            self._restart()
        start = now - int(self.window / _NS)
        while self._arrivals and self._arrivals[0].time <= start:
            self._arrivals.popleft()
        recent = list(self._arrivals)
        ages = [a.age for a in recent if a.age is not None]
        gaps = [a.gap for a in recent if a.gap is not None]
        silent = (now - self._last_time) * _NS if self._last_time is not None and self._last_moving else None
        if silent is not None:
            gaps.append(silent)
        newest = recent[-1] if recent else None
        report = dict(
            window=self.window, commands=len(recent), commands_total=self.commands_total,
            age_latest=newest.age if newest else None, age_max=max(ages) if ages else None,
            gap_latest=newest.gap if newest else None, gap_max=max(gaps) if gaps else None,
            silent=silent, future_stamps=self.future_stamps, unstamped=self.unstamped)
        reasons = []
        if report['age_max'] is not None and report['age_max'] > self.age_warn:
            reasons.append(f"commands late: age up to {report['age_max']:.3f} s (link_age_warn "
                           f'{self.age_warn:g} s)')
        if any(a.future for a in recent):
            reasons.append(f'stamps up to {-min(ages):.3f} s ahead of this clock: clocks not synchronised?')
        if silent is not None and silent > self.gap_warn:
            reasons.append(f'no command for {silent:.3f} s in motion (link_gap_warn {self.gap_warn:g} s)')
        elif report['gap_max'] is not None and report['gap_max'] > self.gap_warn:
            reasons.append(f"gap of {report['gap_max']:.3f} s in the command stream "
                           f'(link_gap_warn {self.gap_warn:g} s)')
        if reasons:
            message = '; '.join(reasons)
        elif recent:
            message = f'{len(recent)} commands in {self.window:g} s, age up to ' + (
                f"{report['age_max'] * 1000:.1f} ms" if ages else '- (unstamped)')
        else:
            message = 'no commands'
        return LinkReport(**report, warn=bool(reasons), message=message)
