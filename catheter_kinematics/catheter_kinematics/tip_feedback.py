"""Closed-loop tip control on a tracker's tip_pose: a correction on top of the model (no rclpy).

While a tip-velocity command is in force, a *reference* tip moves as the
command says (the tip frame is the measured tip's), and the controller is
asked for the command plus ``gain`` times how far the measured tip is from
the reference: what the model's errors (stretching tendons, play, the
distal pull) and drift leave, the loop takes away. With the operator still
(a zero command in force), the reference stays put and the measured tip
holds. The measured tip is the tracker's, smoothed over ``smoothing`` s;
errors within ``deadband`` are left alone, and once there until they exceed
twice it (the tracker's noise would otherwise dither the racks, and every
reversal crosses the pinions' play, which the compensation cancels only as
well as it was calibrated).
The correction is bounded (``max_speed``), and the reference stays within
``max_error`` of the measured tip (no wind-up against a limit or a wall).
Everything else, every limit included, is the open-loop controller's.
Without an insertion stage (``axial`` False) the loop corrects only the
error across the tip's axis, and the reference follows the measured tip
along it: the bends move a tip along its own axis only by bending far
(near straight not at all), so an axial error would be taken back by a
lateral detour, and would stay.

The loop opens (the correction stops; nothing jumps, the racks go on from
where they are) when tip_pose is stale (``timeout``), not finite or no
rotation, or jumps further between two samples than any catheter moves
(``max_jump``). It closes again after ``rejoin`` consistent samples, with the
reference on the measured tip, so the first correction is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import pose_from_quaternion

__all__ = ['FeedbackSettings', 'TipFeedback']

_NS = 1e-9


@dataclass(frozen=True)
class FeedbackSettings:
    """The closed loop's parameters (kinematics_node's ``tip_feedback_*`` and ``tip_pose_timeout``)."""

    gain: float = 2.0          # 1/s: correction speed per m of error
    timeout: float = 0.25      # s: an older newest tip_pose opens the loop
    max_jump: float = 0.01     # m between two samples: more is a fault, not a catheter
    max_speed: float = 0.005   # m/s: the largest correction
    max_error: float = 0.003   # m: how far the reference may lead the measured tip
    rejoin: int = 5            # consistent samples after a fault before the loop closes again
    deadband: float = 0.0002   # m: an error within this is the tracker's noise, not corrected
    smoothing: float = 0.1     # s: time constant of the measured tip's smoothing (0: none)

    def __post_init__(self):
        if not (np.isfinite(self.deadband) and self.deadband >= 0):
            raise ValueError(f'tip_feedback deadband: {self.deadband} must be finite and >= 0')
        if not (np.isfinite(self.smoothing) and self.smoothing >= 0):
            raise ValueError(f'tip_feedback smoothing: {self.smoothing} must be finite and >= 0')
        for name in ('gain', 'timeout', 'max_jump', 'max_speed', 'max_error'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'tip_feedback {name}: {value} must be finite and > 0')
        if self.rejoin < 1:
            raise ValueError(f'tip_feedback rejoin: {self.rejoin} must be >= 1')


class TipFeedback:
    """The reference tip, the newest measured tip, and whether the loop is closed."""

    def __init__(self, settings: FeedbackSettings, axial: bool = True):
        self.settings = settings
        self.axial = axial        # False (no insertion stage): the tip's own axis is not corrected
        self.position = None      # m, the newest accepted measured tip (catheter_base)
        self.smoothed = None      # m, the measured tip smoothed; None after a fault
        self.rotation = None      # its orientation
        self.arrived = None       # ns, when it arrived
        self.reference = None     # m, where the tip should be; None: resting on the measured tip
        self.resting = False      # inside the deadband's hysteresis: no correction until twice it
        self.consistent = 0       # consistent samples since the last fault
        self.fault = 'no tip_pose yet'   # why the loop is open ('' when closed)
        self.refused = 0          # samples refused, in all
        self.events = []          # ('warn' | 'info', text) on each opening and closing

    @property
    def closed(self) -> bool:
        return not self.fault

    def measure(self, position, quaternion, now: int):
        """A tip_pose sample (m, unit quaternion x y z w, in catheter_base) arrived at ``now`` (ns).

        Returns None if accepted, else why it was refused.
        """
        try:
            pose = pose_from_quaternion(position, quaternion)
        except ValueError as exc:
            self.refused += 1
            self.consistent = 0
            self._open(f'tip_pose refused: {exc}')
            return str(exc)
        point = pose[:3, 3]
        if self.position is not None:
            jump = float(np.linalg.norm(point - self.position))
            if jump > self.settings.max_jump:
                self.refused += 1
                self.consistent = 0
                self.position, self.rotation, self.arrived = point, pose[:3, :3], now   # the next compares with it
                reason = (f'tip_pose jumped {jump * 1e3:.1f} mm in one sample '
                          f'(more than tip_feedback_max_jump {self.settings.max_jump * 1e3:g} mm)')
                self._open(reason)
                return reason
        if self.smoothed is None or self.settings.smoothing == 0.0:
            self.smoothed = point.copy()
        else:
            share = 1.0 - np.exp(-max(0.0, (now - self.arrived) * _NS) / self.settings.smoothing)
            self.smoothed = self.smoothed + share * (point - self.smoothed)
        self.position, self.rotation, self.arrived = point, pose[:3, :3], now
        self.consistent += 1
        if self.fault and self.consistent >= self.settings.rejoin:
            self.fault = ''
            self.reference = None   # rest on the measured tip: no jump
            self.events.append(('info', f'tip_pose consistent for {self.consistent} samples: closed loop again'))
        return None

    def _open(self, reason):
        if not self.fault:
            self.events.append(('warn', f'open loop: {reason}'))
        self.fault = reason
        self.reference = None
        self.smoothed = None

    def check(self, now: int) -> bool:
        """Whether the loop is closed at ``now`` (ns): a stale tip_pose opens it."""
        if self.closed and (now - self.arrived) * _NS > self.settings.timeout:
            self.consistent = 0
            self._open(f'stale: no tip_pose for more than tip_pose_timeout {self.settings.timeout:g} s')
        return self.closed

    def release(self):
        """No tip command in force: the reference rests on the measured tip."""
        self.reference = None

    def correction(self, velocity, frame_is_tip: bool, dt: float, now: int):
        """The correction (m/s, catheter_base) to add to a tip ``velocity`` command for ``dt`` s; None if open.

        ``velocity`` (m/s) is in the measured tip's frame if ``frame_is_tip``,
        else in catheter_base. The reference moves by it first.
        """
        s = self.settings
        if not self.check(now):
            return None
        velocity = np.asarray(velocity, dtype=float)
        if self.reference is None:
            self.reference = self.smoothed.copy()
        self.reference = self.reference + (self.rotation @ velocity if frame_is_tip else velocity) * dt
        lead = self.reference - self.smoothed
        if not self.axial:   # the reference follows the measured tip along the tip's axis
            axis = self.rotation[:, 2]
            lead = lead - (lead @ axis) * axis
            self.reference = self.smoothed + lead
        distance = float(np.linalg.norm(lead))
        if distance > s.max_error:   # no wind-up: the reference waits for the tip
            self.reference = self.smoothed + lead * (s.max_error / distance)
            lead, distance = self.reference - self.smoothed, s.max_error
        # hysteresis: corrected down to the deadband, then left alone until twice it
        if distance <= s.deadband or (self.resting and distance <= 2.0 * s.deadband):
            self.resting = True
            return np.zeros(3)
        self.resting = False
        correction = s.gain * lead * (1.0 - s.deadband / distance)
        speed = float(np.linalg.norm(correction))
        return correction * (s.max_speed / speed) if speed > s.max_speed else correction
