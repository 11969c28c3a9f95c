"""Keyboard teleop logic: keys -> commands, with a motion timeout (no rclpy).

A terminal reports key presses (and the autorepeat of a held key) but never
a release. So a motion key moves the catheter for ``key_timeout`` s after
the first press, long enough to bridge the terminal's autorepeat delay
(typically 0.25-0.66 s), and for only ``repeat_timeout`` s after each
repeat, so motion stops promptly when the key is let go. The stop is one
zero command, as on the gamepad; so is the start: the first press publishes
a zero at once and ``arming_ticks`` more ticks of zeros (they re-arm
kinematics_node; see :class:`~catheter_teleop.teleop.Arming`), then the motion.

Keys (case-sensitive; see ``catheter_teleop/README.md``)::

    tip, in catheter_tip:   w / s  +y / -y      d / a  +x / -x  (or the arrow keys)
    segment 1 (proximal):   t / g  +v / -v      h / f  +u / -u
    segment 2 (distal):     i / k  +v / -v      l / j  +u / -u
    insertion stage:        r advance           v retract
    speed scale:            + (or =) up         - (or _) down
    x stop now    space e-stop    c clear fault    0 home    Ctrl-C quit
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from catheter_teleop.shaping import SpeedSteps
from catheter_teleop.teleop import (ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, Arming,
                                    BendCommand, Command, Limits, StepOutput, TipCommand)


@dataclass(frozen=True)
class Motion:
    """What a motion key does: a unit direction of one command kind.

    ``kind`` is ``'tip'`` (``direction`` = x, y), ``'segment'`` (``segment``
    index, ``direction`` = u, v) or ``'insertion'`` (``direction`` = sign, 0).
    """

    kind: str
    direction: tuple[float, float]
    segment: int = 0


# Tip and insertion keys, and the two pad-like clusters of segment keys.
MOTION_KEYS: dict[str, Motion] = {
    'w': Motion('tip', (0.0, 1.0)), 's': Motion('tip', (0.0, -1.0)),
    'd': Motion('tip', (1.0, 0.0)), 'a': Motion('tip', (-1.0, 0.0)),
    'up': Motion('tip', (0.0, 1.0)), 'down': Motion('tip', (0.0, -1.0)),
    'right': Motion('tip', (1.0, 0.0)), 'left': Motion('tip', (-1.0, 0.0)),
    't': Motion('segment', (0.0, 1.0), 0), 'g': Motion('segment', (0.0, -1.0), 0),
    'h': Motion('segment', (1.0, 0.0), 0), 'f': Motion('segment', (-1.0, 0.0), 0),
    'i': Motion('segment', (0.0, 1.0), 1), 'k': Motion('segment', (0.0, -1.0), 1),
    'l': Motion('segment', (1.0, 0.0), 1), 'j': Motion('segment', (-1.0, 0.0), 1),
    'r': Motion('insertion', (1.0, 0.0)), 'v': Motion('insertion', (-1.0, 0.0)),
}
SPEED_UP_KEYS = ('+', '=')
SPEED_DOWN_KEYS = ('-', '_')
STOP_KEY = 'x'
ESTOP_KEY = ' '
CLEAR_FAULT_KEY = 'c'
HOME_KEY = '0'

HELP = __doc__.split('Keys', 1)[1].split('::', 1)[1].rstrip()

_CSI_ARROWS = {'A': 'up', 'B': 'down', 'C': 'right', 'D': 'left'}


class KeyDecoder:
    """Splits terminal input into key names, dropping escape sequences.

    Arrow keys become ``'up'``, ``'down'``, ``'right'``, ``'left'``; every
    other escape sequence (function keys, ``ESC [ 1 8 ~`` ...) is dropped
    whole, so the digits and letters inside it never act as keys.
    """

    def __init__(self) -> None:
        self._escape = ''  # an escape sequence read so far

    def feed(self, data: bytes) -> list[str]:
        keys = []
        for char in data.decode('latin-1'):
            if self._escape:
                self._escape += char
                if len(self._escape) == 2:
                    if char not in '[O':  # ESC + key (Alt-key): drop both
                        self._escape = ''
                elif 0x40 <= ord(char) <= 0x7E:  # the final byte of CSI / SS3
                    if len(self._escape) == 3 and char in _CSI_ARROWS:
                        keys.append(_CSI_ARROWS[char])
                    self._escape = ''
                elif len(self._escape) > 16:  # runaway: give up on it
                    self._escape = ''
            elif char == '\x1b':
                self._escape = char
            else:
                keys.append(char)
        return keys


class KeyboardTeleop:
    """Key presses and ticks -> commands.

    Parameters
    ----------
    segments : int
        Segment count (length of the BendVelocity arrays).
    limits : Limits
        Speeds at speed scale 1 (a key is a full stick deflection).
    speed : SpeedSteps
        The speed ladder.
    key_timeout : float
        Motion after the first press of a key, s.
    repeat_timeout : float
        Motion after an autorepeat of the same key, s.
    insertion : bool
        Whether an insertion stage is fitted; without one its keys do nothing.
    """

    def __init__(self, segments: int, limits: Limits, speed: SpeedSteps,
                 key_timeout: float = 0.6, repeat_timeout: float = 0.15, insertion: bool = True,
                 arming_ticks: int = 1, arming_patience: int | None = None) -> None:
        if segments < 1:
            raise ValueError(f'segments must be >= 1, got {segments}')
        for name, value in (('key_timeout', key_timeout), ('repeat_timeout', repeat_timeout)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be > 0 s, got {value}')
        self.arming = Arming(arming_ticks, arming_patience)
        self.segments = segments
        self.limits = limits
        self.speed = speed
        self.key_timeout = key_timeout
        self.repeat_timeout = repeat_timeout
        self.insertion = insertion
        self._key: str | None = None  # the motion key in effect
        self._deadline = 0.0
        self._command: Command | None = None

    @property
    def moving(self) -> bool:
        return self._command is not None

    def on_key(self, key: str, now: float) -> StepOutput:
        """One key press at time ``now`` (s, any monotonic clock)."""
        out = StepOutput()
        motion = MOTION_KEYS.get(key)
        if motion is not None:
            if motion.kind == 'segment' and motion.segment >= self.segments:
                out.notes.append(f'key {key!r}: there is no segment {motion.segment + 1}')
                return out
            if motion.kind == 'insertion' and not self.insertion:
                out.notes.append(f'key {key!r}: no insertion stage (parameter insertion_enabled)')
                return out
            command = self._motion_command(motion)
            from_rest = self._command is None
            if self._command is not None and type(self._command) is not type(command):
                self._stop(out)  # another topic: stop the old stream first
            repeat = key == self._key and self._command is not None
            if from_rest:  # a zero at once, then arming zeros for the ticks after this one
                out.commands.append(self._zero(command))
                self.arming.start()
            self._key, self._command = key, command
            self._deadline = now + (self.repeat_timeout if repeat else self.key_timeout)
        elif key == ESTOP_KEY:
            self._stop(out)
            out.actions.append(ACTION_ESTOP)
        elif key == STOP_KEY:
            self._stop(out)
        elif key == HOME_KEY:
            self._stop(out)
            out.actions.append(ACTION_HOME)
        elif key == CLEAR_FAULT_KEY:
            out.actions.append(ACTION_CLEAR_FAULT)
        elif key in SPEED_UP_KEYS or key in SPEED_DOWN_KEYS:
            changed = self.speed.up() if key in SPEED_UP_KEYS else self.speed.down()
            if changed and self._command is not None and self._key is not None:
                self._command = self._motion_command(MOTION_KEYS[self._key])
            out.notes.append(f'speed scale {self.speed.scale:g}')
        return out

    def stop(self) -> StepOutput:
        """Stop now (the terminal is gone): one zero if moving."""
        out = StepOutput()
        self._stop(out)
        return out

    def tick(self, now: float, heard: bool | None = True) -> StepOutput:
        """The timer: the current command while a key is live, one zero when it expires.

        ``heard``: a receiver acknowledged every command published before this tick
        (None: nobody was subscribed to it).
        """
        out = StepOutput()
        if self._command is None:
            return out
        if now >= self._deadline:
            self._stop(out)
        elif self.arming.zero_due(heard):
            out.commands.append(self._zero(self._command))
        else:
            out.commands.append(self._command)
        return out

    def _stop(self, out: StepOutput) -> None:
        if self._command is not None:
            out.commands.append(self._zero(self._command))
        self._key, self._command = None, None
        self.arming.stop()

    def _zero(self, command: Command) -> Command:
        """The zero command of ``command``'s topic."""
        return TipCommand() if isinstance(command, TipCommand) else BendCommand.zero(self.segments)

    def _motion_command(self, motion: Motion) -> Command:
        scale = self.speed.scale
        a, b = motion.direction
        if motion.kind == 'tip':
            speed = self.limits.max_tip_speed * scale
            return TipCommand(a * speed, b * speed, 0.0)
        if motion.kind == 'insertion':
            return BendCommand((0.0,) * self.segments, (0.0,) * self.segments,
                               a * self.limits.max_insertion_speed * scale)
        u = [0.0] * self.segments
        v = [0.0] * self.segments
        rate = self.limits.max_bend_rate * scale
        u[motion.segment], v[motion.segment] = a * rate, b * rate
        return BendCommand(tuple(u), tuple(v), 0.0)
