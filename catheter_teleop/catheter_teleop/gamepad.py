"""The gamepad teleop state machine: deadman, modes, speeds, buttons (no rclpy).

:class:`GamepadController` is stepped once per timer tick with a
:class:`~catheter_teleop.pad.PadSnapshot` and whether the input is alive. It
returns the commands to publish and the services to call. Its rules:

1. Motion needs the deadman *engaged*: pressed (a real press edge, see
   :mod:`catheter_teleop.pad`) and held since. The press yields zero
   commands, which re-arm kinematics_node after a timeout (it ignores
   motion until a zero comes), until catheter_state shows one of them in
   force (:class:`catheter_common.arming.Press`; without catheter_state the
   zeros go on and nothing moves); every later tick while engaged yields
   the sticks' command, so the receiver's timeout catches a dead teleop.
   kinematics_node holding after that (a command timeout) needs a fresh
   press: the press never repeats by itself.
2. Disengaging (deadman released, input lost or bad, e-stop, home, mode
   switch) yields exactly one zero command for the current mode at once;
   after that nothing is sent until the deadman is pressed again. So
   nothing resumes after a device loss until a fresh press.
3. E-stop, clear-fault, home, mode and speed buttons act on their press
   edge, once per press. E-stop is honoured even in the tick the input is
   lost.
4. An analog trigger counts only after it has been seen at rest since the
   input (re)appeared: some drivers report 0 (half pressed) for a trigger
   that was never touched.
5. Handover to the navigator (:mod:`catheter_teleop.handover`): while
   engaged and armed (a zero of the press in force), with the ``handover``
   button held and every stick and pedal at rest (within its deadzone, the
   sticks of both modes), the tick relays the navigator's command (state
   AUTONOMY) instead of the sticks' command, always as a
   :class:`BendCommand` (also in tip mode, whose stream then ends on a
   zero first). Any stick or pedal motion gives the sticks' command from
   that very tick (state OPERATOR; in tip mode after a zero ending the
   relayed stream); with the sticks back at rest and the button still held,
   the relay resumes. Releasing the button stops the relay with a zero at
   once (the sticks' command at rest; a bend zero ends the relay in tip
   mode) and the operator's stream goes on (state IDLE); releasing the
   deadman, or any other disengagement, is rule 2, its zero on
   ``bend_velocity`` when relaying.

Supervision state: AUTONOMY while relaying; OPERATOR while engaged with a
stick or pedal out of its deadzone; IDLE otherwise (the press's zeros at
rest included: nothing moves yet).

The commands, the press and the supervision states are those of
:mod:`catheter_teleop.commands`, which the keyboard shares.
"""

from __future__ import annotations

from catheter_common.arming import COMMAND_TIMEOUT
from catheter_common.names import MODE_BEND, MODE_TIP
from catheter_teleop.commands import (ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, AUTONOMY, IDLE,
                                      OPERATOR, BendCommand, Command, Limits, StepOutput, TipCommand,
                                      deadman_press)
from catheter_teleop.mapping import Mapping, PedalSpec, StickSpec
from catheter_teleop.pad import PadSnapshot
from catheter_teleop.shaping import SpeedSteps, shape_pedal, shape_stick

MODES = (MODE_TIP, MODE_BEND)  # tip_velocity, or bend_velocity with one stick per segment


def zero_command(mode: str, segments: int) -> Command:
    return TipCommand() if mode == MODE_TIP else BendCommand.zero(segments)


class GamepadController:
    """The gamepad state machine (see the module docstring for its rules)."""

    def __init__(self, mapping: Mapping, limits: Limits, speed: SpeedSteps,
                 initial_mode: str = MODE_BEND, command_timeout: float = COMMAND_TIMEOUT) -> None:
        if initial_mode not in MODES:
            raise ValueError(f'initial_mode must be one of {MODES}, got {initial_mode!r}')
        self.arming = deadman_press(command_timeout)
        self.mapping = mapping
        self.limits = limits
        self.speed = speed
        self._mode = initial_mode
        self._engaged = False
        self._armed_pedals: set[int] = set()
        self._relaying = False  # the last command was the navigator's
        self._state = IDLE

    @property
    def supervision(self) -> int:
        """IDLE, OPERATOR or AUTONOMY, as of the last tick or disengagement."""
        return self._state

    @property
    def relaying(self) -> bool:
        return self._relaying

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def engaged(self) -> bool:
        return self._engaged

    def step(self, pad: PadSnapshot, connected: bool, state=None, now: float = 0.0,
             navigator: BendCommand | None = None) -> StepOutput:
        """Advance one tick. ``connected`` False: the input is lost; ``state``: kinematics_node's
        newest catheter_state (None: none came); ``now``: s of the clock that stamps the
        commands; ``navigator``: the command to relay if handed over (already checked and
        fresh, see :class:`~catheter_teleop.handover.NavigatorRelay`; None: a zero)."""
        out = StepOutput()
        button = self.mapping.button
        if pad.was_pressed(button('estop')):
            out.actions.append(ACTION_ESTOP)
            self._disengage(out, 'e-stop')
        if not connected:
            self._disengage(out, 'input lost')
            self._armed_pedals.clear()
            return out

        # A tick with one of these must not also engage: the operator presses
        # the deadman again once the action is done.
        blocked = ACTION_ESTOP in out.actions
        if pad.was_pressed(button('clear_fault')):
            out.actions.append(ACTION_CLEAR_FAULT)
        if pad.was_pressed(button('home')):
            out.actions.append(ACTION_HOME)
            self._disengage(out, 'home')
            blocked = True
        if pad.was_pressed(button('speed_up')) and self.speed.up():
            out.notes.append(f'speed scale {self.speed.scale:g}')
        if pad.was_pressed(button('speed_down')) and self.speed.down():
            out.notes.append(f'speed scale {self.speed.scale:g}')
        if pad.was_pressed(button('mode')):
            self._disengage(out, 'mode switch')
            self._mode = MODE_BEND if self._mode == MODE_TIP else MODE_TIP
            out.notes.append(f'{self._mode} mode (press the deadman again to move)')
            blocked = True

        deadman = button('deadman')
        if not pad.held(deadman):
            self._disengage(out, 'deadman released')
        elif pad.was_pressed(deadman) and not blocked and not self._engaged:
            self._engaged = True
            self.arming.start()
            out.notes.append(f'engaged, {self._mode} mode, speed scale {self.speed.scale:g}')

        self._arm_pedals(pad)
        if not self._engaged:
            return out
        motion = self._motion(pad)
        handover = not motion and pad.held(button('handover'))
        relayed = handover and navigator is not None and not navigator.is_zero
        zero_due = self.arming.zero_due(state, now, motion or relayed)
        if self.arming.note:
            out.notes.append(self.arming.note)
        if zero_due:
            # zeros alone until one is in force: a newer sample replaces one in the
            # receiver's keep-last-1 queue, and motion after a zero not yet taken is ignored
            out.commands.append(zero_command(self._mode, len(self.mapping.segments)))
            self._state = OPERATOR if motion else IDLE
        elif handover:
            self._relay(out, navigator)
        else:
            self._operate(out, self._command(pad), motion)
        return out

    def disengage(self, reason: str) -> StepOutput:
        """Stop now (e.g. a bad Joy message): one zero if engaged, then silence."""
        out = StepOutput()
        self._disengage(out, reason)
        return out

    def _disengage(self, out: StepOutput, reason: str) -> None:
        if self._engaged:
            self._engaged = False
            self.arming.stop()
            segments = len(self.mapping.segments)
            # the zero goes where the motion went: bend_velocity while relaying
            out.commands.append(BendCommand.zero(segments) if self._relaying
                                else zero_command(self._mode, segments))
            out.notes.append(f'disengaged: {reason}')
        self._relaying = False
        self._state = IDLE

    def _relay(self, out: StepOutput, navigator: BendCommand | None) -> None:
        """Handed over: the navigator's command (a zero if there is none)."""
        segments = len(self.mapping.segments)
        if navigator is None or len(navigator.u_rates) != segments or len(navigator.v_rates) != segments:
            navigator = BendCommand.zero(segments)
        if not self._relaying:
            if self._mode == MODE_TIP:
                out.commands.append(TipCommand())  # the operator's stream ends on a zero
            self._relaying = True
            out.notes.append('handover: relaying the navigator (navigation/bend_velocity)')
        out.commands.append(navigator)
        self._state = AUTONOMY

    def _operate(self, out: StepOutput, command: Command, motion: bool) -> None:
        """The operator's own command (the sticks' command: a zero at rest)."""
        if self._relaying:
            self._relaying = False
            if self._mode == MODE_TIP:
                out.commands.append(BendCommand.zero(len(self.mapping.segments)))  # the relay ends on a zero
            out.notes.append('handover ended: ' + ('the operator took over' if motion
                                                   else 'handover button released'))
        out.commands.append(command)
        self._state = OPERATOR if motion else IDLE

    def _motion(self, pad: PadSnapshot) -> bool:
        """Whether any motion input is out of its deadzone: the sticks of either mode
        (a touch of any stick takes over) and the pedals in use."""
        for stick in (self.mapping.tip, *self.mapping.segments):
            if self._stick(pad, stick, 1.0) != (0.0, 0.0):
                return True
        return any(self._pedal(pad, p) > 0.0 for p in (self.mapping.insertion_forward, self.mapping.insertion_back))

    def _arm_pedals(self, pad: PadSnapshot) -> None:
        for pedal in (self.mapping.insertion_forward, self.mapping.insertion_back):
            if pedal is not None and pedal.axis is not None and pedal.axis not in self._armed_pedals:
                if shape_pedal(pad.axis(pedal.axis), pedal.rest, pedal.full,
                               self.mapping.trigger_deadzone) == 0.0:
                    self._armed_pedals.add(pedal.axis)

    def _pedal(self, pad: PadSnapshot, pedal: PedalSpec | None) -> float:
        if pedal is None:
            return 0.0
        if pedal.button is not None:
            return 1.0 if pad.held(pedal.button) else 0.0
        if pedal.axis not in self._armed_pedals:
            return 0.0
        return shape_pedal(pad.axis(pedal.axis), pedal.rest, pedal.full, self.mapping.trigger_deadzone)

    def _stick(self, pad: PadSnapshot, stick: StickSpec, top_speed: float) -> tuple[float, float]:
        x, y = shape_stick(stick.first.scale * pad.axis(stick.first.axis),
                           stick.second.scale * pad.axis(stick.second.axis), self.mapping.deadzone)
        return (x * top_speed, y * top_speed)

    def _command(self, pad: PadSnapshot) -> Command:
        scale = self.speed.scale
        insertion = (self._pedal(pad, self.mapping.insertion_forward)
                     - self._pedal(pad, self.mapping.insertion_back)) * self.limits.max_insertion_speed * scale
        if self._mode == MODE_TIP:
            x, y = self._stick(pad, self.mapping.tip, self.limits.max_tip_speed * scale)
            return TipCommand(x, y, insertion)
        rates = [self._stick(pad, s, self.limits.max_bend_rate * scale) for s in self.mapping.segments]
        return BendCommand(tuple(u for u, _ in rates), tuple(v for _, v in rates), insertion)
