"""keyboard_node: terminal teleop for people without a gamepad.

Reads keys from the terminal on stdin (in cbreak mode: no echo, no line
buffering, Ctrl-C still interrupts) and publishes ``tip_velocity``
(catheter_tip, m/s) or ``bend_velocity`` (rad/s) at ``rate`` while a motion
key is live; see :mod:`catheter_teleop.keyboard` for the keys and the
timeouts that stand in for a key-up. Space calls ``estop``, ``0`` ``home``,
``c`` ``clear_fault`` (std_srvs/Trigger, asynchronous). While ``n`` is held
(repeating) and no motion key is live, the navigator's
``navigation/bend_velocity`` is relayed to ``bend_velocity``;
``supervision`` (catheter_msgs/Supervision) says who moves the catheter. The terminal's
settings are restored on every way out: a normal exit, Ctrl-C, SIGTERM,
SIGHUP, or an exception; and while suspended by Ctrl-Z (motion stops first).
"""

from __future__ import annotations

import os
import select
import signal
import sys
import termios
import time
import tty

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from catheter_common.diagnostics import Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_teleop.keyboard import HELP, KeyboardController, KeyDecoder
from catheter_teleop.ros_io import (SHARED_PARAMETERS, CommandOutput, HandoverIO, KinematicsState,
                                    limits_from, speed_steps_from)

PARAMETERS = {
    'segments': Param(2, 'Segment count: the length of the bend_velocity arrays.', min=1, max=8),
    'key_timeout': Param(0.6, 'Motion after the first press of a key, s: bridges the terminal\'s '
                         'autorepeat delay.', min=0.05, max=2.0),
    'repeat_timeout': Param(0.15, 'Motion after each autorepeat of a held key, s: how soon motion stops '
                            'once the key is let go.', min=0.02, max=1.0),
    **SHARED_PARAMETERS,
}


class RawTerminal:
    """A terminal in cbreak mode while :meth:`enter` ed; :meth:`restore` gives it back."""

    def __init__(self, fd: int) -> None:
        if not os.isatty(fd):
            raise ConfigurationError('keyboard_node reads keys from a terminal, and stdin is not one '
                                     '(run it in a terminal, not with its input redirected)')
        self.fd = fd
        self._saved = termios.tcgetattr(fd)
        self._in_cbreak = False
        self.enter()

    def enter(self) -> None:
        tty.setcbreak(self.fd, termios.TCSANOW)
        self._in_cbreak = True

    def read(self) -> bytes | None:
        """Bytes waiting now (b'' when none), None when the terminal is gone."""
        try:
            ready, _, _ = select.select([self.fd], [], [], 0.0)
            if not ready:
                return b''
            data = os.read(self.fd, 256)
        except OSError:
            return None
        return data or None  # end of file: the terminal hung up

    def restore(self) -> None:
        """Put the saved settings back (idempotent)."""
        if not self._in_cbreak:
            return
        self._in_cbreak = False
        try:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
        except termios.error:
            pass  # the terminal is already gone


class KeyboardNode(Node):

    def __init__(self, terminal_fd: int | None = None, **kwargs):
        super().__init__('keyboard_node', **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        self.controller = KeyboardController(self.params.segments, limits_from(self.params),
                                             speed_steps_from(self.params), self.params.key_timeout,
                                             self.params.repeat_timeout, self.params.insertion_enabled,
                                             self.params.command_timeout)
        self.decoder = KeyDecoder()
        self.output = CommandOutput(self, self.params)
        self.kinematics = KinematicsState(self)
        self.diagnostics = Diagnostics(self)
        self.handover = HandoverIO(self, self.params, self.params.segments, 'keyboard', self.diagnostics)
        self.terminal_lost = False
        self.terminal = RawTerminal(sys.stdin.fileno() if terminal_fd is None else terminal_fd)
        signal.signal(signal.SIGTSTP, self.on_suspend)
        self.create_timer(1.0 / self.params.rate, self.on_tick)
        self.create_timer(self.params.diagnostics_period, self.publish_diagnostics)
        print(f'catheter keyboard teleop (speed scale {self.controller.speed.scale:g}); keys:{HELP}\n',
              flush=True)
        self.handover.publish(self.controller.supervision)

    @staticmethod
    def now() -> float:
        # Key timeouts stand in for a human's key-up: steady wall time, so a
        # paused or missing /clock (use_sim_time) can never stretch a motion.
        return time.monotonic()

    def on_tick(self) -> None:
        if not self.terminal_lost:
            data = self.terminal.read()
            if data is None:
                self.terminal_lost = True
                self.get_logger().error('the terminal is gone: stopped; no more keys will be read')
                self.output.perform(self.controller.stop())
                self.publish_diagnostics()
            else:
                for key in self.decoder.feed(data):
                    self.output.perform(self.controller.on_key(key, self.now()))
        self.output.perform(self.controller.tick(self.now(), self.kinematics.latest, self.kinematics.now(),
                                                 self.handover.command()))
        self.kinematics.report(self.controller.arming)
        self.handover.publish(self.controller.supervision)

    def publish_diagnostics(self) -> None:
        waiting = self.kinematics.waiting(self.controller.arming)
        if self.terminal_lost:
            level, message = DiagnosticStatus.ERROR, 'terminal lost'
        elif waiting:
            level, message = DiagnosticStatus.WARN, f'reading keys; {waiting}'
        else:
            level, message = DiagnosticStatus.OK, 'reading keys'
        self.diagnostics.publish([self.diagnostics.status('keyboard', level, message, [
            ('moving', self.controller.moving), ('arming', self.controller.arming.pressing),
            ('speed_scale', self.controller.speed.scale), *self.output.diagnostic_values(),
            *self.kinematics.diagnostic_values(), *self.handover.diagnostic_values()]),
            self.handover.bad_input.diagnostic_status()])

    def on_suspend(self, signum, frame) -> None:
        """Ctrl-Z: stop, give the shell its terminal back, and take it again on fg/bg."""
        self.output.perform(self.controller.stop())
        self.handover.update(self.controller.supervision)
        self.output.flush(timeout=0.5)
        self.terminal.restore()
        # SIGSTOP, not the default SIGTSTP action, which the kernel ignores in
        # an orphaned process group; execution continues here on SIGCONT.
        os.kill(os.getpid(), signal.SIGSTOP)
        self.terminal.enter()
        self.get_logger().info('resumed: reading keys again')

    def on_exit(self) -> None:
        """Stopping is a release: one zero if moving (run() then waits for its acknowledgement)."""
        self.output.perform(self.controller.stop())
        self.handover.update(self.controller.supervision)

    def destroy_node(self):
        self.terminal.restore()
        return super().destroy_node()


def main(args=None):
    # SIGHUP (the terminal closed) ends the process like SIGTERM, through
    # run()'s finally, which restores the terminal via destroy_node.
    signal.signal(signal.SIGHUP, lambda signum, frame: sys.exit(128 + signum))
    return run(KeyboardNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
