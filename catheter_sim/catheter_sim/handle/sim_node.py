"""sim_node: the simulated handle and insertion stage. Stands in for driver_node.

Subscribes ``rack_command`` (sensor_msgs/JointState, m) and publishes
``joint_states`` (position m, velocity m/s, effort A) at ``rate``. Each rack
follows its command like an XL330 in position mode with a Profile Velocity
(``max_speed``) and Profile Acceleration (``max_acceleration``), within its
travel, optionally after a command latency and through a backlash. The
insertion stage (joint ``insertion_joint``, m along catheter_base +z) is one
more axis, commanded and reported beside the racks; a rack_command without
it leaves the stage where it is.

Services, the same as driver_node's, so the graph behaves alike on the
simulator and on hardware: ``enable`` (std_srvs/SetBool: follow commands or
not), ``estop`` (std_srvs/Trigger: stop where the axes are; only ``enable``
true leaves it), ``clear_fault`` (std_srvs/Trigger: the simulator has no
faults, so it only reports that).

A bad command (NaN/inf, unknown, missing or duplicate names, wrong length)
is refused with a rate-limited log line and a diagnostic; the axes keep
their last target.
"""

import collections

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.joint_command import BadCommand, check_travel, parse_joint_positions
from catheter_common.names import DEFAULT_ACTUATORS, INSERTION_JOINT
from catheter_common.params import (ConfigurationError, Param, declare_parameters, distinct_names,
                                    interval)
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_sim.handle.rack_dynamics import RackSimulator

PARAMETERS = {
    'actuator_names': Param(list(DEFAULT_ACTUATORS), 'Names of the simulated racks, as in rack_command.',
                            check=distinct_names),
    'rate': Param(100.0, 'joint_states publish and simulation rate, Hz.', min=1.0, max=1000.0),
    'max_speed': Param(0.05, 'Largest rack speed (Profile Velocity), m/s; XL330 no-load speed '
                       'on a 10 mm pinion is about 0.054 m/s.', min=1e-4, max=1.0),
    'max_acceleration': Param(2.0, 'Largest rack acceleration (Profile Acceleration), m/s^2.',
                              min=1e-3, max=1000.0),
    'travel': Param(0.03, 'Half rack travel, m: racks stay in [-travel, travel].', min=1e-3, max=0.5),
    'backlash': Param(0.0, 'Play between pinion and rack, m (0 = none).', min=0.0, max=0.01),
    'command_latency': Param(0.0, 'Delay before a command takes effect, s (bus and servo).',
                             min=0.0, max=1.0),
    'initial_positions': Param([0.0], 'Rack positions at start, m: one per actuator, or one for all.'),
    # The insertion_* names mean the same in kinematics_node and driver_node: one file
    # (catheter_common/config/insertion_stage.yaml) sets the stage for all three.
    'insertion_joint': Param('', f'Name of the insertion stage joint (e.g. {INSERTION_JOINT}); '
                             "'' for a handle without one."),
    'insertion_limits': Param([-0.05, 0.30], 'Travel of the insertion stage [lower, upper], m.',
                              check=interval),
    'insertion_max_speed': Param(0.01, 'Largest insertion speed (Profile Velocity), m/s.',
                                 min=1e-4, max=1.0),
    'insertion_max_acceleration': Param(0.1, 'Largest insertion acceleration (Profile '
                                        'Acceleration), m/s^2.', min=1e-3, max=100.0),
    'insertion_initial_position': Param(0.0, 'Insertion at start, m.', min=-1.0, max=1.0),
    'enable_on_start': Param(True, 'Follow rack_command from the start (else wait for enable).'),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
}


class SimNode(Node):

    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        p = self.params = declare_parameters(self, PARAMETERS)
        self.rack_names = list(p.actuator_names)
        initial = list(p.initial_positions)
        if len(initial) == 1:
            initial = initial * len(self.rack_names)
        if len(initial) != len(self.rack_names):
            raise ConfigurationError(
                f"parameter 'initial_positions': {len(initial)} values for {len(self.rack_names)} actuators")
        self.names = self.rack_names + ([p.insertion_joint] if p.insertion_joint else [])
        if len(set(self.names)) != len(self.names):
            raise ConfigurationError(f"parameter 'insertion_joint': {p.insertion_joint!r} is also a rack name")
        count = len(self.rack_names)
        lower = [-p.travel] * count + ([p.insertion_limits[0]] if p.insertion_joint else [])
        upper = [p.travel] * count + ([p.insertion_limits[1]] if p.insertion_joint else [])
        if p.insertion_joint:
            if not lower[-1] <= p.insertion_initial_position <= upper[-1]:
                raise ConfigurationError(
                    f"parameter 'insertion_initial_position': {p.insertion_initial_position} m "
                    f'is outside insertion_limits {p.insertion_limits}')
            initial.append(p.insertion_initial_position)
        extra = 1 if p.insertion_joint else 0
        self.axes = RackSimulator(
            len(self.names), [p.max_speed] * count + [p.insertion_max_speed] * extra,
            lower=lower, upper=upper,
            max_accel=[p.max_acceleration] * count + [p.insertion_max_acceleration] * extra,
            backlash=[p.backlash] * count + [0.0] * extra, initial=initial)

        self.enabled = p.enable_on_start
        self.estopped = False
        self.pending = collections.deque()  # (time due, targets) under command latency
        self.diagnostics = Diagnostics(self)
        self.command_input = BadInputReporter(self, 'rack_command', self.diagnostics)
        self.joint_states = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.create_subscription(JointState, 'rack_command', self.on_rack_command, COMMAND_QOS)
        self.create_service(SetBool, 'enable', self.on_enable)
        self.create_service(Trigger, 'estop', self.on_estop)
        self.create_service(Trigger, 'clear_fault', self.on_clear_fault)
        self.last_step = self.get_clock().now()
        self.create_timer(1.0 / p.rate, self.on_step)
        self.create_timer(p.diagnostics_period, self.publish_diagnostics)
        self.get_logger().info(f'simulating {self.names} at {p.rate:g} Hz'
                               + ('' if self.enabled else '; call enable to follow rack_command'))

    @property
    def state(self):
        return 'estop' if self.estopped else ('enabled' if self.enabled else 'configured')

    def on_rack_command(self, message):
        try:
            targets = parse_joint_positions(message.name, message.position, self.names, allow_subset=True)
            missing = [n for n, t in zip(self.rack_names, targets) if t != t]
            if missing:
                raise BadCommand(f'missing names {missing}')
            check_travel(self.names, targets, self.axes.lower, self.axes.upper)
        except BadCommand as exc:   # the last target holds
            self.command_input.refuse(str(exc))
            return
        if not self.enabled:
            self.get_logger().warning(f'rack_command ignored: {self.state}', throttle_duration_sec=2.0)
            return
        due = self.get_clock().now().nanoseconds + int(self.params.command_latency * 1e9)
        self.pending.append((due, targets))

    def _apply_due_commands(self, now):
        targets = None
        while self.pending and self.pending[0][0] <= now.nanoseconds:
            targets = self.pending.popleft()[1]
        if targets is None:
            return
        # An axis a command does not name (the stage) keeps its target.
        targets = [t if t == t else old for t, old in zip(targets, self.axes.target)]
        self.axes.command(targets)   # clips only the rounding check_travel lets through

    def on_step(self):
        now = self.get_clock().now()
        dt = (now - self.last_step).nanoseconds * 1e-9
        self.last_step = now
        if self.enabled:
            self._apply_due_commands(now)
        # A stalled process or a clock reset (a looping bag) must not teleport the axes.
        self.axes.step(min(dt, 5.0 / self.params.rate) if dt > 0 else 0.0)
        message = JointState()
        message.header.stamp = now.to_msg()
        message.name = self.names
        message.position = self.axes.position.tolist()
        message.velocity = self.axes.velocity.tolist()
        message.effort = self.axes.effort().tolist()
        self.joint_states.publish(message)

    def on_enable(self, request, response):
        if request.data:
            self.estopped = False
            self.enabled = True
            self.pending.clear()
            self.axes.hold()  # restart from where the axes are, not from an old target
            response.message = 'enabled: following rack_command'
        else:
            self.enabled = False
            self.axes.hold()
            response.message = 'disabled: holding, rack_command ignored'
        response.success = True
        self.get_logger().info(response.message)
        return response

    def on_estop(self, request, response):
        self.estopped = True
        self.enabled = False
        self.pending.clear()
        self.axes.hold()
        response.success = True
        response.message = 'e-stop: holding where the axes are; call enable (true) to resume'
        self.get_logger().warning(response.message)
        return response

    def on_clear_fault(self, request, response):
        response.success = True
        response.message = f'no fault to clear (state {self.state})'
        return response

    def publish_diagnostics(self):
        level = DiagnosticStatus.WARN if self.estopped else DiagnosticStatus.OK
        summary = self.diagnostics.status(
            'axes', level, self.state,
            [('state', self.state)] + [(n, f'{x:.6f}') for n, x in zip(self.names, self.axes.position)])
        self.diagnostics.publish([summary, self.command_input.diagnostic_status()])


def main(args=None):
    return run(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
