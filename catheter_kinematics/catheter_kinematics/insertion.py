"""The insertion stage: a prismatic axis at the base, along catheter_base +z.

The experiments advance the catheter on a linear stage. It is commanded
beside the racks (joint ``insertion`` of rack_command, m) with its own
travel and speed limits, and, like the racks, never runs more than a
following window ahead of where it is measured. No rclpy here.

How commands reach it: ``BendVelocity.insertion_rate`` directly; in tip
mode, the component of ``tip_velocity`` along z (the tip's axis in
``catheter_tip``, the stage's axis in ``catheter_base``) is the operator's
forward/back, so with a stage fitted it drives the stage and the bending
resolves only the lateral part.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InsertionLimits:
    lower: float          # m
    upper: float          # m
    speed: float          # m/s
    following_window: float  # m the command may lead the measured stage

    def __post_init__(self):
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower < self.upper):
            raise ValueError(f'insertion_limits: expected lower < upper, got [{self.lower}, {self.upper}]')
        if not self.speed > 0:
            raise ValueError(f'insertion_max_speed: must be > 0 m/s, got {self.speed}')
        if not self.following_window > 0:
            raise ValueError(f'following_window: must be > 0 m, got {self.following_window}')


class InsertionAxis:
    """The commanded insertion, integrated from a rate within the limits."""

    def __init__(self, limits, start):
        self.limits = limits
        self.position = float(np.clip(start, limits.lower, limits.upper))

    def step(self, rate, dt, measured=None):
        """Integrate ``rate`` (m/s) over ``dt`` s; returns the names of the limits that clipped it."""
        active = []
        if not np.isfinite(rate) or not dt > 0:
            return active
        lim = self.limits
        if abs(rate) > lim.speed:
            rate = float(np.sign(rate)) * lim.speed
            active.append('insertion.speed')
        target = self.position + rate * dt
        lower, upper = lim.lower, lim.upper
        if measured is not None and np.isfinite(measured):
            # No wind-up: stay within the window around what the stage does,
            # but never pull the command back towards a blocked stage.
            lower = max(lower, min(self.position, measured - lim.following_window))
            upper = min(upper, max(self.position, measured + lim.following_window))
        clipped = float(np.clip(target, lower, upper))
        if clipped != target:
            active.append('insertion.travel' if clipped in (lim.lower, lim.upper) else 'following')
        self.position = clipped
        return active
