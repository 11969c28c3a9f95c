"""driver_node: the XL330 servos of the handle, over dynamixel-sdk.

A thin adapter over :class:`catheter_driver.driver_core.DriverCore` (the
state machine, limits and faults) and a :class:`catheter_driver.bus.Bus`
(a :class:`catheter_driver.bus.DynamixelBus`, or one injected: a test's fake).

Topics: subscribes ``rack_command`` (sensor_msgs/JointState, m); publishes
``joint_states`` (position m, velocity m/s, effort = motor current A, signed
like the rack) at ``control_rate`` and ``diagnostics``. With ``insertion_joint``
set, an insertion stage servo is one more joint of both (m, m/s, A).
Services: ``enable`` (std_srvs/SetBool: torque on, holding the measured
positions / torque off), ``estop`` (Trigger: hold or torque off, per
``estop_action``; only ``enable`` true resumes), ``clear_fault`` (Trigger:
REBOOT, re-configure, restart from the measured positions, torque off),
``calibrate`` (Trigger, torque off: the present pose becomes the zero and is
written to ``calibration_file``).

The parameters become the core's settings in ``settings.py`` (no ROS); this
node declares them, connects (a few retries), and wires topics and services.
"""

from __future__ import annotations

import sys
import time
from typing import Optional

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.joint_command import BadCommand, parse_joint_positions
from catheter_common.names import DEFAULT_ACTUATORS, INSERTION_JOINT, HandleState
from catheter_common.params import (ConfigurationError, Param, choice, declare_parameters, distinct,
                                    distinct_names)
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_driver import control_table as ct, driver_core as core
from catheter_driver.bus import Bus, BusError, DynamixelBus, latency_timer_warning
from catheter_driver.settings import driver_settings

CONNECT_ATTEMPTS = 3        # at start, before a bus failure counts as a configuration error
CONNECT_RETRY_DELAY = 0.2  # s


PARAMETERS = {
    'port': Param('/dev/ttyUSB0', 'Serial device of the U2D2 (or the emulator link /tmp/ttyDXL).',
                  check=lambda v: None if v else 'needs a device path'),
    'baud': Param(1_000_000, 'Bus speed, bit/s: an XL330 Baud Rate(8) setting.',
                  check=lambda v: None if v in ct.BAUD_CODES else f'expected one of {sorted(ct.BAUD_CODES)}'),
    'ids': Param([1, 2, 3, 4], 'Servo ID per actuator, in actuator order.', check=distinct),
    'actuator_names': Param(list(DEFAULT_ACTUATORS), 'Actuator names, as in rack_command.',
                            check=distinct_names),
    'directions': Param([1, 1, 1, 1], 'Per actuator +1/-1: servo rotation sign that moves the '
                        'rack in +x (pulls the pair\'s first tendon).',
                        check=lambda v: None if all(d in (1, -1) for d in v) else 'each must be 1 or -1'),
    'pinion_module': Param(0.0005, 'Pinion module, m (paper: 0.5 mm).', min=1e-5, max=0.01),
    'pinion_teeth': Param(20, 'Pinion teeth (not in the paper; 20 gives a 5 mm pitch radius).',
                          min=6, max=200),
    'calibration_file': Param('~/.ros/catheter_driver/calibration.yaml',
                              'Zero ticks per actuator, written by the calibrate service.',
                              check=lambda v: None if v else 'needs a path'),
    'travel': Param(0.03, 'Half rack travel, m: goals stay in [-travel, travel].', min=1e-3, max=0.1),
    'current_limit': Param(1.0, 'Current Limit(38) in A: bounds the tendon tension in '
                           'current-based position mode.', min=0.01, max=1.75),
    'max_speed': Param(0.05, 'Rack speed limit, m/s, as Profile Velocity(112); 0 = servo limit.',
                       min=0.0, max=0.1),
    'max_goal_step': Param(0.002, 'Largest distance of a goal from the present position, m.',
                           min=1e-5, max=0.02),
    'control_rate': Param(100.0, 'Control cycles (read + write) per second, Hz.', min=1.0, max=1000.0),
    'stepping': Param('event', 'event: the goals of a new rack_command are written at once (one '
                      'Sync Write) and a cycle writes goals only when they changed; timer: one '
                      'Sync Write of goals every cycle.', check=choice('event', 'timer')),
    'status_rate': Param(2.0, 'Hardware error / voltage / temperature reads per second, Hz.',
                         min=0.1, max=50.0),
    'diagnostics_rate': Param(1.0, 'diagnostics publications per second, Hz.', min=0.1, max=10.0),
    'error_tolerance': Param(0.5, 'Consecutive bus errors tolerated for this long before a fault, s.',
                             min=0.0, max=10.0),
    'watchdog_timeout': Param(0.1, 'Bus Watchdog(98): servos stop this long after the last '
                              'packet, s (20 ms steps; 0 disables: not recommended).',
                              min=0.0, max=2.54),
    'return_delay': Param(0, 'Return Delay Time(9), us (2 us steps).', min=0, max=508),
    'operating_mode': Param('current_based_position', 'current_based_position or extended_position.',
                            check=choice(*core.OPERATING_MODES)),
    'safe_state_on_exit': Param('hold', 'On SIGINT/SIGTERM: hold (torque on at the present '
                                'position) or torque_off.', check=choice('hold', 'torque_off')),
    'estop_action': Param('hold', 'E-stop: hold (torque on at the present position) or torque_off.',
                          check=choice('hold', 'torque_off')),
    'enable_on_start': Param(False, 'Enable torque once connected and calibrated.'),
    # An optional linear insertion stage: one more servo on the same bus, a joint beside the
    # racks. The insertion_* names mean the same in kinematics_node and sim_node, so one file
    # (catheter_common/config/insertion_stage.yaml) sets the stage for all three.
    'insertion_joint': Param('', f'Joint name of the insertion stage (e.g. {INSERTION_JOINT}); '
                             "'' when no stage is fitted (joint_states then has the racks only)."),
    'insertion_id': Param(5, 'Servo ID of the stage.', min=0, max=252),
    'insertion_direction': Param(1, '+1/-1: servo rotation sign that advances the stage.',
                                 check=lambda v: None if v in (1, -1) else 'must be 1 or -1'),
    'insertion_travel_per_rev': Param(0.008, 'Stage advance per servo revolution, m (lead '
                                      'screw lead, or belt pinion circumference).',
                                      min=1e-4, max=0.2),
    'insertion_limits': Param([-0.05, 0.30], 'Stage travel [lower, upper], m from the '
                              'calibrated pose; must contain 0.', check=lambda v: None if
                              len(v) == 2 and v[0] <= 0.0 <= v[1] and v[0] < v[1] else
                              'expected [lower, upper] with lower <= 0 <= upper, lower < upper'),
    'insertion_max_speed': Param(0.01, 'Stage speed limit, m/s, as Profile Velocity(112); '
                                 '0 = servo limit.', min=0.0, max=0.2),
}


class DriverNode(Node):

    def __init__(self, bus: Optional[Bus] = None, **kwargs):
        super().__init__('driver_node', **kwargs)
        p = self.params = declare_parameters(self, PARAMETERS)
        settings = driver_settings(p)
        self.names = list(settings.names)   # the racks, then the stage if fitted
        self.ids = list(settings.ids)
        self.bus = bus if bus is not None else DynamixelBus(p.port, p.baud, self.ids)
        self.core = core.DriverCore(self.bus, settings, log=self._log)
        warning = latency_timer_warning(p.port)
        if warning:
            self.get_logger().warning(warning)
        self._connect()

        self.diagnostics = Diagnostics(self)
        self.command_input = BadInputReporter(self, 'rack_command', self.diagnostics)
        self.joint_states = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.joint_message = JointState(name=self.names)   # built once, its numbers set per cycle
        self.create_subscription(JointState, 'rack_command', self.on_rack_command, COMMAND_QOS)
        self.create_service(SetBool, 'enable', self.on_enable)
        self.create_service(Trigger, 'estop', self._trigger(self.core.estop))
        self.create_service(Trigger, 'clear_fault',
                            self._trigger(lambda: self.core.clear_fault(self._now())))
        self.create_service(Trigger, 'calibrate', self._trigger(self.core.calibrate))
        # The servos live in real time: with use_sim_time a paused or absent
        # /clock must not stop the loop (the bus watchdog would then trip).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_cycle = None
        self._late_cycle = max(0.1, 5.0 / p.control_rate)   # s between cycles worth a warning
        self.create_timer(1.0 / p.control_rate, self.on_cycle, clock=steady)
        self.create_timer(1.0 / p.diagnostics_rate, self.publish_diagnostics, clock=steady)
        if p.enable_on_start:
            ok, message = self.core.enable(True)
            self.get_logger().info(f'enable on start: {message}')
        self.get_logger().info(f'driving {self.names} (IDs {self.ids}) on {p.port} at '
                               f'{p.baud} bit/s, {p.control_rate:g} Hz; state {self.core.state}')

    def _connect(self):
        """Connect at start; a bus that still fails after a few tries is a configuration error."""
        for attempt in range(1, CONNECT_ATTEMPTS + 1):
            try:
                self.core.connect(self._now())
                return
            except BusError as error:
                if attempt == CONNECT_ATTEMPTS:
                    # a missing or wrong servo at start is a configuration error: fail fast
                    raise ConfigurationError(f"parameter 'port' = {self.params.port!r} / "
                                             f"'ids' = {self.ids}: {error}") from None
                # one garbled or late reply is not a missing servo
                self._log('warn', f'connecting, attempt {attempt} of {CONNECT_ATTEMPTS}: {error}')
                time.sleep(CONNECT_RETRY_DELAY)   # at start only, before any timer runs

    # The bus timing (error tolerance, backoff) runs on the monotonic clock: a
    # replayed /clock must not make a live bus look dead. Stamps use the node clock.
    @staticmethod
    def _now():
        return time.monotonic()

    def _log(self, level, message):
        if not self.context.ok():
            # after SIGINT/SIGTERM the context is gone and rosout with it
            print(f'[{level.upper()}] [{self.get_name()}]: {message}', file=sys.stderr, flush=True)
            return
        logger = self.get_logger()
        if level == 'warn':
            logger.warning(message, throttle_duration_sec=1.0)
        elif level == 'error':
            logger.error(message)
        else:
            logger.info(message)

    def on_rack_command(self, message):
        try:
            self.core.command(parse_joint_positions(message.name, message.position, self.names),
                              self._now())
        except BadCommand as error:   # the last target holds
            self.command_input.refuse(str(error))

    def on_cycle(self):
        now = self._now()
        if self._last_cycle is not None and now - self._last_cycle > self._late_cycle:
            # say so: the servos stop after watchdog_timeout without a packet
            self._log('warn', f'control cycle {now - self._last_cycle:.3f} s after the previous '
                              'one: this process did not run (a loaded machine?)')
        self._last_cycle = now
        measurement = self.core.cycle(now)
        if self.core.take_fault():
            self.publish_diagnostics()   # a new fault is said at once, not at the next period
        if measurement is None:
            return
        message = self.joint_message
        message.header.stamp = self.get_clock().now().to_msg()
        message.position = measurement.position.tolist()
        message.velocity = measurement.velocity.tolist()
        message.effort = measurement.effort.tolist()
        self.joint_states.publish(message)

    def on_enable(self, request, response):
        response.success, response.message = self.core.enable(request.data)
        self.get_logger().info(f'enable {request.data}: {response.message}')
        return response

    def _trigger(self, action):
        def callback(request, response):
            response.success, response.message = action()
            self.get_logger().info(response.message)
            return response
        return callback

    def publish_diagnostics(self):
        c = self.core
        if c.state == HandleState.FAULT:
            level, text = DiagnosticStatus.ERROR, f'fault: {c.fault_reason}'
        elif c.state == HandleState.UNCONFIGURED:
            level, text = DiagnosticStatus.ERROR, 'not connected'
        elif not c.calibrated:
            level, text = DiagnosticStatus.WARN, f'{c.state}, not calibrated: {c.calibration_problem}'
        else:
            level, text = DiagnosticStatus.OK, c.state.value
        counters = c.counters
        statuses = [self.diagnostics.status('bus', level, text, [
            ('state', c.state), ('port', self.params.port), ('calibrated', c.calibrated),
            ('fast_sync_read', self.bus.fast_sync_read), ('cycles', counters.cycles),
            ('bus_errors', counters.bus_errors),
            ('consecutive_errors', counters.consecutive_errors),
            ('reconnects', counters.reconnects)])]
        straining = c.at_current_limit()
        following = c.following_error()
        for index, (name, dxl_id) in enumerate(zip(self.names, self.ids)):
            status = c.status.get(dxl_id)
            if status is None:
                statuses.append(self.diagnostics.status(
                    f'servo {dxl_id} ({name})', DiagnosticStatus.STALE, 'no status read yet',
                    [('id', dxl_id)]))
                continue
            errors = status.errors
            if errors:
                level, text = DiagnosticStatus.ERROR, 'hardware error: ' + ', '.join(errors)
            elif index in straining:
                level, text = (DiagnosticStatus.WARN, 'at the current limit (tendon tension '
                               'limit): rack stuck or stalled')
            else:
                level, text = DiagnosticStatus.OK, 'ok'
            current = c.raw.current[index] * 1e-3 if c.raw is not None else float('nan')
            error_m = following[index] if following is not None else float('nan')
            statuses.append(self.diagnostics.status(
                f'servo {dxl_id} ({name})', level, text,
                [('id', dxl_id), ('hardware_error_status', status.hardware_error),
                 ('errors', ','.join(errors)), ('voltage_V', f'{status.voltage:.1f}'),
                 ('temperature_C', f'{status.temperature:.0f}'),
                 ('current_A', f'{current:.3f}'), ('following_error_m', f'{error_m:.6f}'),
                 ('state', c.state)]))
        statuses.append(self.command_input.diagnostic_status())
        self.diagnostics.publish(statuses)

    def destroy_node(self):
        # SIGINT/SIGTERM end rclpy.spin; the safe state is set before the port closes.
        self.core.shutdown(torque_off=self.params.safe_state_on_exit == 'torque_off')
        self._log('info', f'safe state on exit: {self.params.safe_state_on_exit}; port closed')
        return super().destroy_node()


def main(args=None):
    # EventsExecutor: less CPU and timer jitter than the default (make bench; docs/performance.md, Executors)
    return run(DriverNode, args, executor='events')


if __name__ == '__main__':
    raise SystemExit(main())
