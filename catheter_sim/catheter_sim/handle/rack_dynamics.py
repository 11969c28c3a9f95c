"""Actuator motion of the simulated handle, without rclpy.

Each axis (a rack, or the insertion stage) follows its commanded position
the way the XL330's position controller follows a goal with a Profile
Velocity and a Profile Acceleration: a trapezoidal velocity profile, never
faster than ``max_speed``, never accelerating harder than ``max_accel``,
never leaving its travel. An optional backlash (play between pinion and rack)
makes the reported rack lag a reversal by up to ``backlash``; kinematics_node's
backlash compensation is meant to cancel it.
"""

import numpy as np

# A plausible motor current (A): idle draw, Coulomb friction while moving, a
# share proportional to acceleration (inertia of pinion and racks) and to the
# tendon pull, which grows with displacement from the straight pose.
IDLE_CURRENT = 0.05          # A
FRICTION_CURRENT = 0.08      # A while moving
ACCELERATION_CURRENT = 0.002  # A per m/s^2
TENSION_CURRENT = 400.0      # A per m of displacement (0.2 A at a full 0.5 mm bend pull)


def _per_axis(value, count, name, positive=True):
    array = np.broadcast_to(np.asarray(value, dtype=float), (count,)).copy() \
        if np.ndim(value) == 0 or np.size(value) == 1 else np.asarray(value, dtype=float)
    if array.shape != (count,) or not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be one value or {count} finite values, got {value!r}')
    if positive and not np.all(array > 0):
        raise ValueError(f'{name} must be > 0, got {value!r}')
    return array


class RackSimulator:
    """Speed- and acceleration-limited tracking of targets, within travel.

    Parameters
    ----------
    count : int
        Number of axes.
    max_speed : float or array_like
        Largest speed per axis, m/s (> 0): the Profile Velocity.
    travel : float or array_like
        Half travel, m: positions stay in [-travel, travel]; or pass
        ``lower`` and ``upper`` for an asymmetric axis (the insertion stage).
    max_accel : float or array_like, optional
        Largest acceleration, m/s^2 (> 0); default: unlimited.
    backlash : float or array_like, optional
        Play per axis, m (>= 0); default 0.
    initial : array_like, optional
        Start positions in m (default all zero), clipped to the travel.
    """

    def __init__(self, count, max_speed, travel=None, *, lower=None, upper=None,
                 max_accel=np.inf, backlash=0.0, initial=None):
        if count < 1:
            raise ValueError(f'count must be >= 1, got {count}')
        self.max_speed = _per_axis(max_speed, count, 'max_speed')
        if travel is not None:
            travel = _per_axis(travel, count, 'travel')
            lower, upper = -travel, travel
        self.lower = _per_axis(lower, count, 'lower', positive=False)
        self.upper = _per_axis(upper, count, 'upper', positive=False)
        if not np.all(self.lower < self.upper):
            raise ValueError(f'travel: lower {self.lower} must be below upper {self.upper}')
        self.max_accel = np.full(count, np.inf) if np.all(np.isinf(max_accel)) else \
            _per_axis(max_accel, count, 'max_accel')
        self.backlash = _per_axis(backlash, count, 'backlash', positive=False)
        if np.any(self.backlash < 0):
            raise ValueError(f'backlash must be >= 0, got {backlash!r}')
        start = np.zeros(count) if initial is None else np.asarray(initial, dtype=float)
        if start.shape != (count,) or not np.all(np.isfinite(start)):
            raise ValueError(f'initial must be {count} finite positions, got {initial!r}')
        self.drive = np.clip(start, self.lower, self.upper)   # pinion side
        self.position = self.drive.copy()                      # rack side: what is measured
        self.velocity = np.zeros(count)
        self.acceleration = np.zeros(count)
        self.target = self.drive.copy()

    def command(self, target):
        """Set new targets (m); returns a bool array, True where one was clipped to the travel."""
        target = np.asarray(target, dtype=float)
        if target.shape != self.drive.shape or not np.all(np.isfinite(target)):
            raise ValueError(f'target must be {self.drive.size} finite positions')
        clipped = (target < self.lower) | (target > self.upper)
        self.target = np.clip(target, self.lower, self.upper)
        return clipped

    def hold(self):
        """Stop where the axes are now (e-stop): target = position, no motion."""
        self.target = self.drive.copy()
        self.velocity[:] = 0.0
        self.acceleration[:] = 0.0

    def step(self, dt):
        """Advance by ``dt`` seconds (a dt below 1 ns changes nothing)."""
        if not dt > 1e-9:  # below a nanosecond nothing moves (and rates would overflow)
            return
        error = self.target - self.drive
        # The speed from which the axis can still stop at the target.
        with np.errstate(invalid='ignore'):  # inf * 0 where unlimited and on target
            stopping_speed = np.where(np.isinf(self.max_accel), np.inf,
                                      np.sqrt(2.0 * self.max_accel * np.abs(error)))
        desired = np.sign(error) * np.minimum(self.max_speed, stopping_speed)
        change = np.clip(desired - self.velocity, -self.max_accel * dt, self.max_accel * dt)
        velocity = self.velocity + change
        move = velocity * dt
        # Never overshoot: the last step lands on the target.
        arrive = np.abs(move) >= np.abs(error)
        move = np.where(arrive, error, move)
        new_drive = np.clip(self.drive + move, self.lower, self.upper)
        actual_velocity = (new_drive - self.drive) / dt
        self.acceleration = (actual_velocity - self.velocity) / dt
        self.velocity = np.where(arrive, 0.0, actual_velocity)
        self.drive = new_drive
        # Backlash: the rack moves only when the pinion pushes it.
        half = self.backlash / 2.0
        self.position = np.clip(self.position, self.drive - half, self.drive + half)

    def effort(self, tension_current=None):
        """A plausible motor current per axis, A (see the constants above).

        ``tension_current`` (A per axis), when the physics knows the tendons'
        pull, replaces the guess from the displacement.
        """
        moving = np.abs(self.velocity) > 1e-9
        tension = TENSION_CURRENT * np.abs(self.drive) if tension_current is None else tension_current
        return IDLE_CURRENT + FRICTION_CURRENT * moving + ACCELERATION_CURRENT * np.abs(self.acceleration) + tension
