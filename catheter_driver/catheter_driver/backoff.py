"""Exponential backoff between reconnect attempts, on the caller's clock. No rclpy."""

from __future__ import annotations

import math


class Backoff:
    """When to try again after a failure: the wait doubles from ``initial`` to ``maximum`` s.

    Times are seconds from the caller's clock; :meth:`reset` after a success.
    """

    def __init__(self, initial: float, maximum: float):
        self.initial, self.maximum = initial, maximum
        self.delay = initial            # s the next :meth:`schedule` waits
        self.next_attempt = -math.inf   # nothing scheduled: due at once

    def due(self, now: float) -> bool:
        return now >= self.next_attempt

    def schedule(self, now: float) -> None:
        """A failure at ``now``: the next attempt after :attr:`delay`, which then doubles."""
        self.next_attempt = now + self.delay
        self.delay = min(self.delay * 2.0, self.maximum)

    def reset(self) -> None:
        """A success: the next failure waits ``initial`` again."""
        self.delay = self.initial
