"""Unit conversions between the rack (SI) and the servo (ticks, raw counts).

rack displacement x [m]  <->  pinion angle q = x / r [rad]  <->  ticks
``ticks = zero + direction * q * 4096 / (2 pi)``, with the pinion's pitch
radius ``r = module * teeth / 2`` (docs/design.md, "The kinematic model"). Positive x pulls
the pair's first tendon; ``direction`` (+1/-1) says which way the servo turns
for that, ``zero`` is the tick count of the calibrated straight pose.
No rclpy here.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from catheter_driver.control_table import REGISTERS, TICKS_PER_REV

RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
#: Present Velocity(128): 0.229 rev/min per count, in rad/s.
RAD_S_PER_VELOCITY_COUNT = REGISTERS['present_velocity'].unit
#: Present Current(126): 1 mA per count, in A.
AMPS_PER_CURRENT_COUNT = REGISTERS['present_current'].unit


def pitch_radius(module: float, teeth: int) -> float:
    """Pitch radius in m of a spur pinion of ``module`` (m) and ``teeth``."""
    if not (math.isfinite(module) and module > 0.0):
        raise ValueError(f'pinion module must be a positive length in m, got {module!r}')
    if int(teeth) != teeth or teeth < 1:
        raise ValueError(f'pinion teeth must be a positive integer, got {teeth!r}')
    return module * teeth / 2.0


class RackConverter:
    """Converts rack positions (m) of n actuators to goal ticks and back.

    Parameters
    ----------
    radius : float or sequence of float
        Pitch radius in m (rack m per pinion rad), one for all actuators or
        one per actuator (an insertion stage has its own).
    directions : sequence of int
        +1 or -1 per actuator: the sign of the servo's rotation that moves
        the rack in +x.
    zero_ticks : sequence of int
        Present Position(132) at the calibrated straight pose, per actuator.
    """

    def __init__(self, radius, directions: Sequence[int], zero_ticks: Sequence[int]):
        directions = np.asarray(directions, dtype=np.int64)
        zero_ticks = np.asarray(zero_ticks, dtype=np.int64)
        if directions.shape != zero_ticks.shape or directions.ndim != 1:
            raise ValueError(f'directions {directions.shape} and zero_ticks {zero_ticks.shape} '
                             'must be 1-D of the same length')
        if not np.all(np.abs(directions) == 1):
            raise ValueError(f'directions must be +1 or -1, got {directions.tolist()}')
        radius = np.asarray(radius, dtype=float)
        if radius.ndim > 1 or (radius.ndim == 1 and radius.shape != directions.shape):
            raise ValueError(f'radius {radius.shape} must be one value or one per actuator')
        if not np.all(np.isfinite(radius) & (radius > 0.0)):
            raise ValueError(f'radius must be positive, got {radius.tolist()!r}')
        self.radius = np.broadcast_to(radius, directions.shape).copy()
        self.directions = directions
        self.zero_ticks = zero_ticks

    @property
    def ticks_per_metre(self) -> np.ndarray:
        """Per actuator."""
        return 1.0 / (self.radius * RAD_PER_TICK)

    def rack_to_ticks(self, rack_m) -> np.ndarray:
        """Goal Position(116) ticks (int64) for rack positions in m."""
        angle = np.asarray(rack_m, dtype=float) / self.radius
        return self.zero_ticks + self.directions * np.rint(angle / RAD_PER_TICK).astype(np.int64)

    def ticks_to_rack(self, ticks) -> np.ndarray:
        """Rack positions in m for Present Position(132) ticks."""
        offset = (np.asarray(ticks, dtype=np.int64) - self.zero_ticks) * self.directions
        return offset * RAD_PER_TICK * self.radius

    def velocity_to_rack(self, velocity_counts) -> np.ndarray:
        """Rack velocities in m/s for Present Velocity(128) counts."""
        counts = np.asarray(velocity_counts, dtype=float) * self.directions
        return counts * RAD_S_PER_VELOCITY_COUNT * self.radius

    def current_to_amps(self, current_counts) -> np.ndarray:
        """Motor current in A for Present Current(126) counts, signed like the rack."""
        return np.asarray(current_counts, dtype=float) * self.directions * AMPS_PER_CURRENT_COUNT

    def travel_ticks(self, travel_m) -> np.ndarray:
        """Ticks of pinion rotation for ``travel_m`` of rack motion, per actuator."""
        return np.ceil(np.abs(travel_m) * self.ticks_per_metre).astype(np.int64)


def rack_speed_to_profile_velocity(speed_m_s: float, radius: float) -> int:
    """Profile Velocity(112) counts (0.229 rpm) for a rack speed in m/s; 0 = unlimited."""
    if speed_m_s <= 0.0:
        return 0
    return max(1, int(round(speed_m_s / radius / RAD_S_PER_VELOCITY_COUNT)))


def amps_to_current_counts(amps: float) -> int:
    """Current Limit(38) counts (1 mA) for a current in A."""
    return int(round(amps / AMPS_PER_CURRENT_COUNT))
