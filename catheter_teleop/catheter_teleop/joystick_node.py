"""joystick_node: the surgeon's gamepad -> tip_velocity or bend_velocity.

Reads the pad from the Linux joystick device (``input: device``, the
``device`` file, hot-plug safe) or from ``sensor_msgs/Joy`` on ``joy``
(``input: joy``). While the deadman is held it publishes, at ``rate``,
``tip_velocity`` (geometry_msgs/TwistStamped in ``catheter_tip``, m/s; in
tip mode ``twist.linear.z`` carries the insertion stage rate) or
``bend_velocity`` (catheter_msgs/BendVelocity, rad/s). Releasing the
deadman, losing the pad or a bad Joy message publishes one zero command at
once; motion resumes only on a fresh deadman press, and a press moves once
kinematics_node's ``catheter_state`` shows one of its zeros in force. Buttons call the
``home``, ``estop`` and ``clear_fault`` services (std_srvs/Trigger),
asynchronously. With the deadman engaged, the ``handover`` button held and
the sticks at rest, the navigator's ``navigation/bend_velocity`` is relayed
to ``bend_velocity`` instead; ``supervision`` (catheter_msgs/Supervision) says
who moves the catheter. The rules are in :mod:`catheter_teleop.gamepad` and
:mod:`catheter_teleop.handover`; the parameters and the mapping format in
``catheter_teleop/README.md``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Joy

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import JOY_QOS
from catheter_teleop.device import JoystickDevice
from catheter_teleop.gamepad import MODE_BEND, MODES, GamepadController
from catheter_teleop.mapping import Mapping, MappingError, load_mapping
from catheter_teleop.pad import BadJoy, PadState
from catheter_teleop.ros_io import (SHARED_PARAMETERS, CommandOutput, HandoverIO, KinematicsState,
                                    limits_from, speed_steps_from)

INPUTS = ('device', 'joy')

PARAMETERS = {
    'input': Param('device', "Pad input: 'device' (Linux joystick device) or 'joy' (sensor_msgs/Joy on joy).",
                   check=lambda v: None if v in INPUTS else f'must be one of {INPUTS}'),
    'device': Param('/dev/input/js0', 'Joystick device file, for input = device.',
                    check=lambda v: None if v else 'must not be empty'),
    'reopen_interval': Param(1.0, 'Seconds between attempts to open a missing device (input = device).',
                             min=0.05, max=30.0),
    'joy_timeout': Param(0.5, 'Seconds without a Joy message after which the pad counts as lost '
                         '(input = joy; joy publishes at its autorepeat_rate, 20 Hz by default).',
                         min=0.05, max=10.0),
    'mapping': Param('xbox', 'Pad mapping: a YAML file, or the name of one in share/catheter_teleop/config '
                     '(xbox, generic_2stick).', check=lambda v: None if v else 'must not be empty'),
    'initial_mode': Param(MODE_BEND, "Mode at start: 'bend' (one stick per segment) or 'tip'.",
                          check=lambda v: None if v in MODES else f'must be one of {MODES}'),
    **SHARED_PARAMETERS,
}


def resolve_mapping(value: str) -> Path:
    """A mapping parameter as a file: a path as given, a bare name from the package's config/."""
    if '/' in value or value.endswith(('.yaml', '.yml')):
        return Path(value).expanduser()
    try:
        share = Path(get_package_share_directory('catheter_teleop'))
    except PackageNotFoundError:
        raise ConfigurationError(f"parameter 'mapping' = {value!r}: catheter_teleop is not installed; "
                                 'give a path to the YAML file') from None
    return share / 'config' / f'{value}.yaml'


class JoystickNode(Node):

    def __init__(self, **kwargs):
        super().__init__('joystick_node', **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        try:
            self.mapping: Mapping = load_mapping(resolve_mapping(self.params.mapping))
        except MappingError as exc:
            raise ConfigurationError(f"parameter 'mapping' = {self.params.mapping!r}: {exc}") from None
        if not self.params.insertion_enabled:  # no stage: the triggers must do nothing
            self.mapping = dataclasses.replace(self.mapping, insertion_forward=None, insertion_back=None)
        self.controller = GamepadController(self.mapping, limits_from(self.params), speed_steps_from(self.params),
                                            self.params.initial_mode, self.params.command_timeout)
        self.pad = PadState()
        self.output = CommandOutput(self, self.params)
        self.kinematics = KinematicsState(self)
        self.diagnostics = Diagnostics(self)
        self.joy_input = BadInputReporter(self, 'joy', self.diagnostics)
        self.handover = HandoverIO(self, self.params, len(self.mapping.segments), 'joystick', self.diagnostics)
        self.connected = False
        self.ever_connected = False
        self.lost_reason = ''
        self.short_joy_seen = ''

        if self.params.input == 'device':
            self.device = JoystickDevice(self.params.device, self.params.reopen_interval)
            source = self.params.device
        else:
            self.device = None
            # Steady time of the last good Joy message. Liveness of a physical
            # pad is wall time: a paused or missing /clock must not keep it alive.
            self.last_joy = None
            self.create_subscription(Joy, 'joy', self.on_joy, JOY_QOS)
            source = self.resolve_topic_name('joy')
        self.create_timer(1.0 / self.params.rate, self.on_tick)
        self.create_timer(self.params.diagnostics_period, self.publish_diagnostics)
        self.get_logger().info(
            f'reading the pad from {source} with mapping {self.mapping.name}; {self.controller.mode} mode, '
            f'speed scale {self.controller.speed.scale:g}; hold button {self.mapping.button("deadman")} to move'
            + (f', and button {self.mapping.button("handover")} with it to hand over to the navigator'
               if self.mapping.button('handover') is not None else ''))
        self.handover.publish(self.controller.supervision)

    # --- input -----------------------------------------------------------

    def on_joy(self, message: Joy) -> None:
        try:
            self.pad.apply_joy(message.axes, message.buttons)
        except BadJoy as exc:
            self.joy_input.refuse(str(exc))
            self.output.perform(self.controller.disengage('bad Joy message'))
            self.handover.update(self.controller.supervision)
            return
        self.last_joy = time.monotonic()
        self.warn_if_short(len(message.axes), len(message.buttons))

    def warn_if_short(self, axes: int, buttons: int) -> None:
        if axes >= self.mapping.axes_needed and buttons >= self.mapping.buttons_needed:
            return
        shape = f'{axes} axes and {buttons} buttons'
        if shape != self.short_joy_seen:
            self.short_joy_seen = shape
            self.get_logger().warning(
                f'Joy has {shape}; mapping {self.mapping.name} uses {self.mapping.axes_needed} axes '
                f'and {self.mapping.buttons_needed} buttons: the missing ones read as centred and released')

    def poll_input(self) -> bool:
        """Read the input; True while the pad is alive."""
        if self.device is not None:
            result = self.device.poll()
            for event in result.events:
                self.pad.apply_event(event)
            if result.newly_connected:
                self.on_connection(True, '')
            elif result.lost:
                self.on_connection(False, result.lost)
            return result.connected
        alive = self.last_joy is not None and time.monotonic() - self.last_joy <= self.params.joy_timeout
        if alive != self.connected:
            self.on_connection(alive, '' if alive else f'no Joy message for {self.params.joy_timeout:g} s')
        return alive

    def on_connection(self, connected: bool, reason: str) -> None:
        self.connected = connected
        if connected:
            self.ever_connected = True
            self.get_logger().info('pad connected; press the deadman to move')
        else:
            self.lost_reason = reason
            self.get_logger().error(f'pad lost ({reason}): stopped; waiting for it to come back')
        self.publish_diagnostics()

    # --- the tick ----------------------------------------------------------

    def on_tick(self) -> None:
        connected = self.poll_input()
        self.output.perform(self.controller.step(self.pad.take(), connected, self.kinematics.latest,
                                                 self.kinematics.now(), self.handover.command()))
        self.kinematics.report(self.controller.arming)
        self.handover.publish(self.controller.supervision)
        if not connected:
            self.pad.reset()  # after the step, so an e-stop read just before the loss still counts

    def publish_diagnostics(self) -> None:
        waiting = self.kinematics.waiting(self.controller.arming)
        if self.connected and waiting:
            level, message = DiagnosticStatus.WARN, f'pad connected; {waiting}'
        elif self.connected:
            level, message = DiagnosticStatus.OK, 'pad connected'
        elif self.ever_connected:
            level, message = DiagnosticStatus.ERROR, f'pad lost: {self.lost_reason}'
        else:
            level = DiagnosticStatus.WARN
            message = (f'waiting for the pad: {self.device.status}' if self.device is not None
                       else 'waiting for Joy messages')
        status = self.diagnostics.status('pad', level, message, [
            ('input', self.params.input), ('mapping', self.mapping.name), ('mode', self.controller.mode),
            ('engaged', self.controller.engaged), ('arming', self.controller.arming.pressing),
            ('speed_scale', self.controller.speed.scale), *self.output.diagnostic_values(),
            *self.kinematics.diagnostic_values(), *self.handover.diagnostic_values()])
        statuses = [status, self.handover.bad_input.diagnostic_status()]
        if self.device is None:
            statuses.append(self.joy_input.diagnostic_status())
        self.diagnostics.publish(statuses)

    def on_exit(self) -> None:
        """Stopping is a release: one zero if engaged (run() then waits for its acknowledgement)."""
        self.output.perform(self.controller.disengage('stopping'))
        self.handover.update(self.controller.supervision)

    def destroy_node(self):
        if self.device is not None:
            self.device.close()
        return super().destroy_node()


def main(args=None):
    return run(JoystickNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
