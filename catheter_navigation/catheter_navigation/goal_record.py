"""What a cannulate goal did, scored as the literature scores an episode. No rclpy.

Time, the tip's path length, and the wall contact forces over the goal: the
largest, the mean over the contact samples and the share of samples at or
under ``SAFE_FORCE`` (CathSim's "safety"). The navigator fills the action's
result from it; the evaluation (``make eval``) its tables.
"""

import math

import numpy as np

SAFE_FORCE = 2.0   # N: CathSim counts a step with no contact stronger than this as safe


class GoalRecord:
    def __init__(self, start_time):
        self.start_time = float(start_time)
        self.path_length = 0.0    # m
        self.max_force = 0.0      # N
        self._force_sum = 0.0
        self._force_samples = 0
        self._safe_samples = 0
        self._last_tip = None

    def add_tip(self, position):
        """One measured tip position (m, catheter_base); a non-finite one is skipped."""
        position = np.asarray(position, dtype=float)
        if not np.all(np.isfinite(position)):
            return
        if self._last_tip is not None:
            self.path_length += float(np.linalg.norm(position - self._last_tip))
        self._last_tip = position

    def add_force(self, force):
        """The largest wall contact's normal force (N) of one contact sample (0: no contact)."""
        if not math.isfinite(force):
            return
        self.max_force = max(self.max_force, float(force))
        self._force_sum += float(force)
        self._force_samples += 1
        self._safe_samples += force <= SAFE_FORCE

    @property
    def mean_force(self):
        return self._force_sum / self._force_samples if self._force_samples else 0.0

    @property
    def safe_share(self):
        """The share of contact samples at or under SAFE_FORCE (1 without samples)."""
        return self._safe_samples / self._force_samples if self._force_samples else 1.0

    def elapsed(self, now):
        return float(now) - self.start_time
