"""Supervised handover of motion to the navigator (no rclpy).

navigator_node publishes its motion on ``navigation/bend_velocity``; it never
reaches kinematics_node by itself. The teleop (joystick_node or
keyboard_node) stays the one writer of ``bend_velocity`` / ``tip_velocity``
and relays the navigator's newest command only while the operator hands
over: on the pad, deadman engaged (armed) and the ``handover`` button held
with every stick and pedal at rest; on the keyboard, the handover key held
(repeating) with no motion key live. The rules of the two state machines are
in :mod:`catheter_teleop.gamepad` and :mod:`catheter_teleop.keyboard`; this
module holds what they share:

- the supervision states (the constants of ``catheter_msgs/Supervision``);
- :class:`NavigatorRelay`: the navigator's newest command, checked on
  arrival, and what to relay at a tick: that command while it is fresh
  (received at most ``timeout`` s ago), else a zero. A message with NaN/inf
  or the wrong number of segments is refused and replaces the newest
  command by a zero: bad input never moves the catheter. A good command
  faster than the teleop's own maximum speeds is scaled down as a whole
  (its direction kept), so the output never exceeds them either; without
  an insertion stage its insertion rate is dropped.
"""

from __future__ import annotations

import math
from typing import Sequence

# the supervision states live with the commands the state machines share
from catheter_teleop.commands import AUTONOMY, IDLE, OPERATOR, STATE_NAMES, BendCommand, Limits

__all__ = ['AUTONOMY', 'IDLE', 'OPERATOR', 'STATE_NAMES', 'NavigatorRelay']


class NavigatorRelay:
    """The navigator's newest command and its freshness.

    Parameters
    ----------
    segments : int
        The segment count: a command of any other length is refused.
    timeout : float
        s after its arrival that a command is relayed; after that a zero.
    limits : Limits
        The teleop's maximum speeds (at speed scale 1), which no relayed
        command exceeds.
    insertion : bool
        Whether an insertion stage is fitted; without one the insertion
        rate is relayed as 0.

    Times (``now``) are seconds of one clock, the node's: the navigator runs
    on the same clock, so its publishing rate and this timeout agree under
    simulated time too. A command that seems to come from the future (the
    clock jumped back) counts as stale.
    """

    def __init__(self, segments: int, timeout: float, limits: Limits, insertion: bool) -> None:
        if segments < 1:
            raise ValueError(f'segments must be >= 1, got {segments}')
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f'timeout must be > 0 s, got {timeout}')
        self.segments = segments
        self.timeout = timeout
        self.limits = limits
        self.insertion = insertion
        self._command: BendCommand | None = None  # None: never received, or refused
        self._received = 0.0
        self.accepted = 0
        self.refused = 0

    def accept(self, u_rates: Sequence[float], v_rates: Sequence[float], insertion_rate: float,
               now: float) -> str | None:
        """A navigator message arrived at ``now``: None when it is the newest command,
        else why it was refused (the relay then gives a zero until a good one comes)."""
        reason = self._check(u_rates, v_rates, insertion_rate)
        if reason is not None:
            self.refused += 1
            self._command = None
            return reason
        self.accepted += 1
        self._command = self._limited(tuple(float(u) for u in u_rates), tuple(float(v) for v in v_rates),
                                      float(insertion_rate) if self.insertion else 0.0)
        self._received = now
        return None

    def fresh(self, now: float) -> bool:
        """A good command arrived within the timeout."""
        return self._command is not None and 0.0 <= now - self._received <= self.timeout

    def command(self, now: float) -> BendCommand:
        """What the teleop relays at ``now``: the newest command while fresh, else a zero."""
        return self._command if self.fresh(now) else BendCommand.zero(self.segments)

    def _check(self, u_rates, v_rates, insertion_rate) -> str | None:
        if len(u_rates) != self.segments or len(v_rates) != self.segments:
            return f'{len(u_rates)} u_rate and {len(v_rates)} v_rate values for {self.segments} segments'
        values = [*u_rates, *v_rates, insertion_rate]
        if not all(math.isfinite(float(value)) for value in values):
            return f'not finite: u_rate {list(u_rates)}, v_rate {list(v_rates)}, insertion_rate {insertion_rate}'
        return None

    def _limited(self, u: tuple[float, ...], v: tuple[float, ...], insertion: float) -> BendCommand:
        """The command scaled down as a whole to the teleop's maximum speeds."""
        factor = 1.0
        for a, b in zip(u, v):
            norm = math.hypot(a, b)
            if norm > self.limits.max_bend_rate:
                factor = min(factor, self.limits.max_bend_rate / norm)
        if abs(insertion) > self.limits.max_insertion_speed:
            factor = min(factor, self.limits.max_insertion_speed / abs(insertion))
        if factor < 1.0:
            u, v, insertion = tuple(a * factor for a in u), tuple(b * factor for b in v), insertion * factor
        return BendCommand(u, v, insertion)
