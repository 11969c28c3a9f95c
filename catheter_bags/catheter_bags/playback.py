"""When to publish which message of a bag, and which /clock (no rclpy).

Playback maps elapsed wall time to bag time (``start + rate * elapsed``)
and advances in clock steps: bag time only takes the values ``start``, the
multiples of ``step`` after it, and ``end``. The clock is set to
``start`` first; then at each step, first every message logged up to that
bag time is released, then the clock is set to it. So a message logged at
``t`` reaches its subscribers while their clock still reads the step before
``t`` (as with ``ros2 bag play``, whose clock never runs ahead of the messages) and is there for a node's timer tick at
any time >= ``t``. Because the steps are multiples of ``step`` in absolute
bag time, a node whose timer period is a multiple of ``step`` ticks at the
same bag times on every replay.

Timing precision: bag time is the wall clock's, rounded to the nearest
step, so a message is released between one step early and half a step late
in bag time, plus however late the wall timer that calls ``advance`` fires
beyond that; bag time is recomputed from the wall clock at every call, so
lateness never accumulates (a late call skips a step and releases more at
once).
"""

from __future__ import annotations

import math


class Playback:
    """Steps through a bag's timeline.

    Parameters
    ----------
    open_messages : callable
        ``() -> iterator`` of messages with an int ``log_time`` (ns), in
        log-time order, from ``start`` on; called again for every loop.
    start, end : int
        Bag time range played (ns): the clock runs from ``start`` to ``end``
        even where no message was logged.
    step : int
        Clock step in bag time, ns (> 0).
    rate : float
        Bag seconds per wall second (> 0).
    loop : bool
        Start over at ``start`` after ``end``.
    """

    def __init__(self, open_messages, start, end, step, rate=1.0, loop=False):
        if not (isinstance(step, int) and step > 0):
            raise ValueError(f'step must be a positive int of ns, got {step!r}')
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f'rate must be > 0, got {rate!r}')
        if end < start:
            raise ValueError(f'end {end} ns is before start {start} ns')
        self._open = open_messages
        self.start, self.end, self.step, self.rate, self.loop = start, end, step, rate, loop
        self.loops = 0
        self._restart()

    def _restart(self):
        self._origin = None          # wall time (s) at bag time ``start``
        self._clock = None           # last bag time released, ns
        self._messages = iter(self._open())
        self._pending = next(self._messages, None)

    @property
    def done(self):
        """True once ``end`` was reached without looping."""
        return not self.loop and self._clock == self.end

    def bag_time(self, wall_now):
        """The clock step due at ``wall_now`` (s), ns."""
        elapsed = int((wall_now - self._origin) * self.rate * 1e9)
        target = self.start + max(0, elapsed)
        if target >= self.end:
            return self.end
        # The nearest step of the absolute grid (never before start): a timer
        # that fires a little early or late still hits each step once.
        return max(self.start, (target + self.step // 2) // self.step * self.step)

    def advance(self, wall_now):
        """Release what is due at ``wall_now`` (s, a monotonic clock).

        Returns ``(messages, clock)``: the messages to publish now, in order,
        then the bag time (ns) to publish on /clock, or None when the clock
        has not reached a new step. The first call (and the first after a
        loop) fixes the wall origin and only sets the clock to ``start``.
        """
        if self.done:
            return [], None
        if self._clock == self.end:  # looping: start over, the clock jumps back
            self.loops += 1
            self._restart()
        if self._clock is None:
            # The clock reads the start before anything is released, so that
            # a message logged at the start arrives at its own time, not at 0.
            self._origin = wall_now
            self._clock = self.start
            return [], self.start
        target = self.bag_time(wall_now)
        released = []
        while self._pending is not None and self._pending.log_time <= target:
            released.append(self._pending)
            self._pending = next(self._messages, None)
        if target <= self._clock:
            return released, None
        self._clock = target
        return released, target
