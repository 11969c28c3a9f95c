"""Keyboard teleop logic: keys -> commands, with a motion timeout (no rclpy).

A terminal reports key presses (and the autorepeat of a held key) but never
a release. So a motion key moves the catheter for ``key_timeout`` s after
the first press, long enough to bridge the terminal's autorepeat delay
(typically 0.25-0.66 s), and for only ``repeat_timeout`` s after each
repeat, so motion stops promptly when the key is let go. The stop is one
zero command, as on the gamepad; so is the start: the first press publishes
a zero at once and zeros at the ticks after it until catheter_state shows one
in force (they re-arm kinematics_node; see :class:`catheter_common.arming.Press`),
then the motion.

The handover key hands the motion to the navigator
(:mod:`catheter_teleop.handover`) while it is held, "held" as for a motion
key: ``key_timeout`` after its first press, ``repeat_timeout`` after each
autorepeat. While it is held and no motion key is live, each tick relays
the navigator's command on ``bend_velocity`` (state AUTONOMY; from rest,
after the same arming zeros as a motion key). A motion key takes over at
once (state OPERATOR; a relay that was on the other topic ends on a zero);
when the motion key expires with the handover key still held, the relay
resumes. The handover key's release (no repeat within its timeout) stops
with one zero, state IDLE; so do ``x``, space and ``0``.

Keys (case-sensitive; see ``catheter_teleop/README.md``)::

    tip, in catheter_tip:   w / s  +y / -y      d / a  +x / -x  (or the arrow keys)
    segment 1 (proximal):   t / g  +v / -v      h / f  +u / -u
    segment 2 (distal):     i / k  +v / -v      l / j  +u / -u
    insertion stage:        r advance           v retract
    speed scale:            + (or =) up         - (or _) down
    n (hold) hand over to the navigator: its commands move the catheter while n repeats
    x stop now    space e-stop    c clear fault    0 home    Ctrl-C quit
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from catheter_common.arming import COMMAND_TIMEOUT
from catheter_teleop.commands import (ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, AUTONOMY, IDLE,
                                      OPERATOR, BendCommand, Command, Limits, StepOutput, TipCommand,
                                      deadman_press)
from catheter_teleop.shaping import SpeedSteps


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
HANDOVER_KEY = 'n'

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


class KeyboardController:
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
    command_timeout : float
        kinematics_node's command timeout, s (see :class:`catheter_common.arming.Press`).
    """

    def __init__(self, segments: int, limits: Limits, speed: SpeedSteps,
                 key_timeout: float = 0.6, repeat_timeout: float = 0.15, insertion: bool = True,
                 command_timeout: float = COMMAND_TIMEOUT) -> None:
        if segments < 1:
            raise ValueError(f'segments must be >= 1, got {segments}')
        for name, value in (('key_timeout', key_timeout), ('repeat_timeout', repeat_timeout)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be > 0 s, got {value}')
        self.arming = deadman_press(command_timeout)
        self.segments = segments
        self.limits = limits
        self.speed = speed
        self.key_timeout = key_timeout
        self.repeat_timeout = repeat_timeout
        self.insertion = insertion
        self._key: str | None = None  # the motion key in effect
        self._deadline = 0.0
        self._command: Command | None = None
        self._handover_until: float | None = None  # the handover key is held until then
        self._relaying = False  # the last command was the navigator's
        self._last_key: str | None = None
        self._state = IDLE

    @property
    def moving(self) -> bool:
        """A motion key or the handover key is live."""
        return self._command is not None or self._handover_until is not None

    @property
    def supervision(self) -> int:
        """IDLE, OPERATOR or AUTONOMY, as of the last tick or stop."""
        return self._state

    def _stream(self) -> type | None:
        """The command type (topic) in use: the motion key's, else the relay's (bend)."""
        if self._command is not None:
            return type(self._command)
        return BendCommand if self._handover_until is not None else None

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
            from_rest = not self.moving
            stream = self._stream()
            if stream is not None and stream is not type(command):
                # another topic: stop the old stream first
                if self._command is not None:
                    self._stop_motion(out)
                else:
                    out.commands.append(BendCommand.zero(self.segments))  # the relay's
            repeat = key == self._key and self._command is not None
            if from_rest:  # a zero at once, then the press's zeros at the ticks after this one
                out.commands.append(self._zero(command))
                self.arming.start()
            if self._relaying:
                self._relaying = False
                out.notes.append('handover ended: the operator took over')
            self._key, self._command = key, command
            self._deadline = now + (self.repeat_timeout if repeat else self.key_timeout)
        elif key == HANDOVER_KEY:
            repeat = self._handover_until is not None and self._last_key == HANDOVER_KEY
            if not self.moving:  # from rest: the press's zeros, on the relay's topic
                out.commands.append(BendCommand.zero(self.segments))
                self.arming.start()
            self._handover_until = now + (self.repeat_timeout if repeat else self.key_timeout)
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
        self._last_key = key
        return out

    def stop(self) -> StepOutput:
        """Stop now (the terminal is gone): one zero if moving."""
        out = StepOutput()
        self._stop(out)
        return out

    def tick(self, now: float, state=None, clock: float | None = None,
             navigator: BendCommand | None = None) -> StepOutput:
        """The timer: the current command while a key is live, one zero when it expires.

        ``state``: kinematics_node's newest catheter_state (None: none came); ``clock``: s
        of the clock that stamps the commands (None: ``now``'s); ``navigator``: the command
        to relay while the handover key is held and no motion key is live (already checked
        and fresh, see :class:`~catheter_teleop.handover.NavigatorRelay`; None: a zero).
        """
        out = StepOutput()
        handover_over = self._handover_until is None or now >= self._handover_until
        motion_over = self._command is None or now >= self._deadline
        if handover_over and motion_over:
            self._stop(out)  # one zero on the topic in use, if a key was live
            return out
        if handover_over:
            self._handover_until = None
        elif motion_over and self._command is not None:  # back to the relay
            if type(self._command) is not BendCommand:
                out.commands.append(self._zero(self._command))
            self._key, self._command = None, None
        handing_over = self._command is None
        command = self._relay_command(navigator) if handing_over else self._command
        zero_due = self.arming.zero_due(state, now if clock is None else clock, not command.is_zero)
        if self.arming.note:
            out.notes.append(self.arming.note)
        if zero_due:
            out.commands.append(self._zero(command))
            self._state = IDLE if handing_over else OPERATOR
            return out
        if handing_over and not self._relaying:
            self._relaying = True
            out.notes.append('handover: relaying the navigator (navigation/bend_velocity)')
        out.commands.append(command)
        self._state = AUTONOMY if handing_over else OPERATOR
        return out

    def _relay_command(self, navigator: BendCommand | None) -> BendCommand:
        if (navigator is None or len(navigator.u_rates) != self.segments
                or len(navigator.v_rates) != self.segments):
            return BendCommand.zero(self.segments)
        return navigator

    def _stop_motion(self, out: StepOutput) -> None:
        """The motion key's stream ends: one zero on its topic."""
        if self._command is not None:
            out.commands.append(self._zero(self._command))
        self._key, self._command = None, None
        self.arming.stop()

    def _stop(self, out: StepOutput) -> None:
        """Everything stops: one zero on the topic in use, if any."""
        stream = self._stream()
        if stream is not None:
            out.commands.append(TipCommand() if stream is TipCommand else BendCommand.zero(self.segments))
        if self._relaying:
            out.notes.append('handover ended: stopped')
        self._key, self._command, self._handover_until = None, None, None
        self._relaying = False
        self.arming.stop()
        self._state = IDLE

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
