"""A tracker at the catheter's tip, as an electromagnetic tracker reports it: its rate, noise and latency.

No rclpy. sim_node's physics gives the true tip pose every step; a real
tracker samples it at its own rate (an NDI Aurora: about 40 Hz), with noise
(about 0.14 mm of jitter and 0.5 deg), and its samples arrive late. A
:class:`Tracker` turns the true poses into what such a tracker publishes:

- a sample is taken at the first step at or after each ``1 / rate`` s
  (``rate`` 0: every step);
- its noise is drawn from a seeded generator (the same seed, the same
  noise): each position coordinate plus a normal of ``position_noise`` m
  standard deviation, and the orientation turned about a uniformly random
  axis by a normal angle of ``angle_noise`` rad standard deviation;
- it is reported ``latency`` s after it was taken (at the first step then),
  stamped with the time it was taken, as a tracker's driver stamps it.

The defaults (every step, no noise, no latency) report the true pose at once.
"""

import collections
import math

import numpy as np

from catheter_kinematics.model import rotation_about


class Tracker:

    def __init__(self, rate=0.0, position_noise=0.0, angle_noise=0.0, latency=0.0, seed=0):
        for name, value in (('rate', rate), ('position_noise', position_noise),
                            ('angle_noise', angle_noise), ('latency', latency)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name}: expected a finite value >= 0, got {value!r}')
        self.period = 1.0 / rate if rate > 0.0 else 0.0   # s between samples (0: every step)
        self.position_noise, self.angle_noise, self.latency = position_noise, angle_noise, latency
        self.random = np.random.default_rng(seed)
        self._origin = None             # s: when the first sample was taken (the grid's origin)
        self._tick = 0                  # the grid tick the next sample is due at
        self._in_flight = collections.deque()   # (time taken, stamp, pose) not yet reported

    @property
    def _next_sample(self):
        """s: when the next sample is due; the origin plus whole periods, so the grid never drifts
        (times are float seconds since the epoch: a period added at each sample would round)."""
        return self._origin + self._tick * self.period

    def _noisy(self, pose):
        pose = np.array(pose, dtype=float)
        if self.position_noise > 0.0:
            pose[:3, 3] += self.random.normal(0.0, self.position_noise, 3)
        if self.angle_noise > 0.0:
            axis = self.random.normal(size=3)
            axis /= np.linalg.norm(axis)
            pose[:3, :3] = rotation_about(axis, self.random.normal(0.0, self.angle_noise)) @ pose[:3, :3]
        return pose

    def update(self, time, true_pose, stamp=None):
        """The samples (stamp, 4x4 pose) to report at ``time`` s, oldest first, given the true tip pose
        now; a sample's stamp is the ``stamp`` given when it was taken (None: its time). Time going back
        (a looped bag, a reset clock) starts the tracker afresh."""
        if self._origin is not None and time < self._next_sample - self.period - 1e-9:
            self._origin, self._in_flight = None, collections.deque()
        if self._origin is None or time >= self._next_sample - 1e-9:
            self._in_flight.append((time, time if stamp is None else stamp, self._noisy(true_pose)))
            if self._origin is None or self.period == 0.0:
                self._origin, self._tick = time, 1
            else:   # the next tick after now: a step slower than the rate skips ticks
                self._tick = max(self._tick + 1, math.floor((time - self._origin) / self.period + 1e-9) + 1)
        due = []
        while self._in_flight and self._in_flight[0][0] + self.latency <= time + 1e-9:
            due.append(self._in_flight.popleft()[1:])
        return due
