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

``backend``: ``kinematic`` (the above, and nothing more) or ``mujoco``: the
racks and the stage then drive the physical catheter of
``catheter_sim.physics`` in the ``scene`` (the same values as task_node's;
empty for free space), and sim_node also publishes, each step, ``tip_pose``
(geometry_msgs/PoseStamped, catheter_base: the physical tip, as a tracker at
the tip reports it: at ``tip_pose_rate``, with ``tip_pose_noise``, after
``tip_pose_latency``; by default the true tip every step), ``backbone``
(nav_msgs/Path, catheter_base: the centreline, base to tip, a pose per link
joint) and ``contact_state``
(catheter_msgs/ContactState), and ``contact_markers`` (visualization_msgs)
at ``marker_rate``. joint_states' effort is then the motor current the
tendons' pull demands through the pinion, saturating at the physics file's
``motor.current_limit`` as the servo's Present Current does. A bad physical
property or scene stops the node at start (exit code 2, naming the field). A
physics step that goes wrong is recovered (a WARN with its cause, counted in
the ``physics`` diagnostic; never a NaN). Physics that stays stuck (every
step recovered for half a second) is a fault: sim_node stops following
rack_command (state ``fault``, an ERROR diagnostic saying why, joint_states
still published) until ``clear_fault`` puts the catheter back, straight, at
the start.
"""

import collections
import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.joint_command import BadCommand, check_travel, parse_joint_positions
from catheter_common.names import DEFAULT_ACTUATORS, INSERTION_JOINT, HandleState
from catheter_common.params import (ConfigurationError, Param, choice, declare_parameters,
                                    distinct_names, interval)
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_kinematics import robot as robot_description
from catheter_kinematics.robot_parameters import ROBOT_PARAMETERS
from catheter_msgs.msg import ContactState
from catheter_sim.handle.rack_dynamics import RackSimulator
from catheter_sim.physics.messages import (BackboneMessages, contact_markers, contact_state_message,
                                           tip_pose_message)
from catheter_sim.physics.tracker import Tracker


def noise_pair(values):
    """[position m, angle rad]: two finite values >= 0."""
    if len(values) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in values):
        return 'expected [position m, angle rad], both finite and >= 0'
    return None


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
    'backend': Param('kinematic', "kinematic: the racks and stage only; mujoco: they drive the physical "
                     'catheter in the scene (tip_pose, backbone, contact_state).',
                     check=choice('kinematic', 'mujoco')),
    'scene': Param('', "mujoco: the scene's walls: a bundled name (aorta, rings), a scene YAML file, "
                   "or '' for free space."),
    'access': Param('', "mujoco: the scene's access the catheter comes in by (a branch from the groin, a vessel "
                    "from above), one the scene allows; '' for the scene's first."),
    'physics_file': Param('', "mujoco: the physical properties (YAML); '' for catheter_sim's "
                          'config/physics.yaml.'),
    'tendons': Param('inextensible', 'mujoco: inextensible (what transmission gains of 1 assume) or '
                     "physical (the tendons' own stiffness: the bend falls short of the command).",
                     check=choice('inextensible', 'physical')),
    'link_length': Param(0.0, "mujoco: length of the catheter's rigid links, m (0: the physics file's).",
                         min=0.0, max=0.05),
    'marker_rate': Param(10.0, 'mujoco: contact_markers rate, Hz.', min=0.1, max=100.0),
    # tip_pose as a tracker at the tip reports it (catheter_sim.physics.tracker); the defaults: the true tip
    # every step. An NDI Aurora: rate 40, noise [0.00014, 0.0087] (0.14 mm, 0.5 deg).
    'tip_pose_rate': Param(0.0, 'mujoco: tip_pose sample rate, Hz (0: every step).', min=0.0, max=1000.0),
    'tip_pose_noise': Param([0.0, 0.0], 'mujoco: tip_pose noise, one standard deviation: [position m, '
                            'angle rad].', check=noise_pair),
    'tip_pose_latency': Param(0.0, 'mujoco: delay before a tip_pose sample is published, s (stamped when '
                              'it was taken).', min=0.0, max=1.0),
    'tip_pose_seed': Param(0, 'mujoco: seed of the tip_pose noise (the same seed, the same noise).',
                           min=0, max=2 ** 31 - 1),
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
        self.physics = self._build_physics() if p.backend == 'mujoco' else None
        if self.physics is not None and self.physics.access is not None and p.insertion_joint:
            highest = self.physics.access.highest_insertion()
            if upper[-1] > highest:   # the shaft ends there: the stage stops there
                self.get_logger().warn(
                    f"parameter 'insertion_limits': the physical shaft reaches insertion {highest:.3f} m in "
                    f'scene {p.scene}, short of {upper[-1]} m: the stage stops there')
                upper[-1] = highest
        extra = 1 if p.insertion_joint else 0
        self._axes_settings = dict(
            count=len(self.names), max_speed=[p.max_speed] * count + [p.insertion_max_speed] * extra,
            lower=lower, upper=upper,
            max_accel=[p.max_acceleration] * count + [p.insertion_max_acceleration] * extra,
            backlash=[p.backlash] * count + [0.0] * extra, initial=initial)
        self.axes = self._rack_simulator()
        if self.physics is not None:
            self.physics.engine.reset(self._initial_insertion())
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
        if self.physics is not None:
            self.tip_pose = self.create_publisher(PoseStamped, 'tip_pose', STATE_QOS)
            self.tracker = Tracker(p.tip_pose_rate, *p.tip_pose_noise, p.tip_pose_latency, p.tip_pose_seed)
            self.backbone = self.create_publisher(Path, 'backbone', STATE_QOS)
            self.backbone_messages = BackboneMessages()
            self.contact_state = self.create_publisher(ContactState, 'contact_state', STATE_QOS)
            self.contact_markers = self.create_publisher(MarkerArray, 'contact_markers', STATE_QOS)
            self.create_timer(1.0 / p.marker_rate, self.publish_contact_markers)
            self.sample = None
            self.physics_recovery = ''   # the last recovered step's cause, until a diagnostics period passes
            self.physics_fault = ''      # why the physics is stuck ('' while it is not)
            self.real_time_factor = math.nan
        self.last_step = self.get_clock().now()
        self.create_timer(1.0 / p.rate, self.on_step)
        self.create_timer(p.diagnostics_period, self.publish_diagnostics)
        self.get_logger().info(f'simulating {self.names} at {p.rate:g} Hz'
                               + ('' if self.enabled else '; call enable to follow rack_command'))

    def _initial_insertion(self):
        return self.params.insertion_initial_position if self.params.insertion_joint else 0.0

    def _rack_simulator(self):
        """The racks and the stage as they are at start."""
        return RackSimulator(**self._axes_settings)

    def _build_physics(self):
        """The physical catheter: the kinematics' robot description, the physics file, the scene."""
        from catheter_sim.physics.properties import load_properties
        from catheter_sim.physics.simulation import PhysicalCatheter
        from catheter_navigation.scene_choice import SceneChoiceError, load_scene_for
        p = self.params
        # the robot description parameters are kinematics_node's (one file configures both);
        # actuator_names is already ours
        robot_values = vars(declare_parameters(
            self, {k: v for k, v in ROBOT_PARAMETERS.items() if k not in PARAMETERS}))
        try:
            robot = robot_description.from_dict({**robot_values, 'actuator_names': list(p.actuator_names)})
        except ValueError as exc:
            raise ConfigurationError(f'robot description: parameter {exc}') from None
        try:
            properties = load_properties(robot.n_segments, p.physics_file)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'physics_file': {exc}") from None
        try:
            scene = load_scene_for(p.scene, p.access) if p.scene else None
        except SceneChoiceError as exc:
            raise ConfigurationError(f"parameter '{exc.field}': {exc}") from None
        try:
            physics = PhysicalCatheter(robot, properties, scene, p.tendons, p.link_length or None)
        except ValueError as exc:  # a wall with a gap, a model MuJoCo refuses
            raise ConfigurationError(f"parameter 'scene' ({p.scene}): {exc}") from None
        self.get_logger().info(
            f"physics: {physics.n_links} links, {len(physics.pieces)} wall pieces "
            f"({p.scene or 'free space'}), {p.tendons} tendons, "
            f'{1000 * properties.timestep:g} ms steps')
        return physics

    @property
    def state(self):
        if self.physics is not None and self.physics.engine.fault:
            return HandleState.FAULT
        if self.estopped:
            return HandleState.ESTOP
        return HandleState.ENABLED if self.enabled else HandleState.CONFIGURED

    def on_rack_command(self, message):
        try:
            targets = parse_joint_positions(message.name, message.position, self.names, allow_subset=True)
            missing = [n for n, t in zip(self.rack_names, targets) if math.isnan(t)]
            if missing:
                raise BadCommand(f'missing names {missing}')
            check_travel(self.names, targets, self.axes.lower, self.axes.upper)
        except BadCommand as exc:   # the last target holds
            self.command_input.refuse(str(exc))
            return
        if not self.enabled or self.state == HandleState.FAULT:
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
        # An axis a command does not name (NaN: the stage) keeps its target.
        targets = [old if math.isnan(t) else t for t, old in zip(targets, self.axes.target)]
        self.axes.command(targets)   # clips only the rounding check_travel lets through

    def on_step(self):
        now = self.get_clock().now()
        dt = (now - self.last_step).nanoseconds * 1e-9
        self.last_step = now
        if self.enabled:
            self._apply_due_commands(now)
        # A stalled process or a clock reset (a looping bag) must not teleport the axes.
        dt = min(dt, 5.0 / self.params.rate) if dt > 0 else 0.0
        self.axes.step(dt)
        stamp = now.to_msg()
        effort = self.axes.effort() if self.physics is None else self._step_physics(dt, now, stamp)
        message = JointState()
        message.header.stamp = stamp
        message.name = self.names
        message.position = self.axes.position.tolist()
        message.velocity = self.axes.velocity.tolist()
        message.effort = effort.tolist()
        self.joint_states.publish(message)

    def _step_physics(self, dt, now, stamp):
        """Step the physical catheter to the axes' positions, publish its shape; the axes' currents."""
        count = len(self.rack_names)
        position = self.axes.position
        insertion = float(position[count]) if len(position) > count else 0.0
        sample = self.physics.step(position[:count], insertion, dt)
        if sample.fault:
            if not self.physics_fault:   # once: the axes stop where they are
                self.physics_fault = sample.fault
                self.axes.hold()
                self.pending.clear()
                self.get_logger().error(f'physics stuck: {sample.fault}; rack_command is ignored until '
                                        'clear_fault puts the catheter back, straight, at the start')
        elif sample.recovery:
            self.physics_recovery = sample.recovery
            self.get_logger().warning(f'physics: a step was recovered: {sample.recovery}',
                                      throttle_duration_sec=2.0)
        self.sample = sample
        for taken, pose in self.tracker.update(now.nanoseconds * 1e-9, sample.tip_pose, stamp):
            self.tip_pose.publish(tip_pose_message(pose, taken))
        self.backbone.publish(self.backbone_messages.update(sample.backbone_points, sample.backbone_frames, stamp))
        self.contact_state.publish(contact_state_message(sample.contacts, stamp))
        currents = self.physics.rack_currents(sample.rack_forces)
        extra = len(self.names) - count
        effort = self.axes.effort(tension_current=list(currents) + [0.0] * extra)
        effort[:count] = self.physics.present_current(effort[:count])   # a stalled rack reads the limit
        return effort

    def publish_contact_markers(self):
        if self.sample is not None:
            self.contact_markers.publish(MarkerArray(
                markers=contact_markers(self.sample.contacts, self.get_clock().now().to_msg())))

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
        self.publish_diagnostics()   # the new state at once (a console shows it), not at the next period
        return response

    def on_estop(self, request, response):
        self.estopped = True
        self.enabled = False
        self.pending.clear()
        self.axes.hold()
        response.success = True
        response.message = 'e-stop: holding where the axes are; call enable (true) to resume'
        self.get_logger().warning(response.message)
        self.publish_diagnostics()
        return response

    def on_clear_fault(self, request, response):
        if self.state != HandleState.FAULT:
            response.success = True
            response.message = f'no fault to clear (state {self.state})'
            return response
        # stuck physics: the catheter straight at the start, the axes where they started
        self.physics.engine.reset(self._initial_insertion())
        self.axes = self._rack_simulator()
        self.physics_fault = ''
        self.pending.clear()
        response.success = True
        response.message = f'physics reset: the catheter straight at the start (state {self.state})'
        self.get_logger().info(response.message)
        self.publish_diagnostics()
        return response

    def publish_diagnostics(self):
        level = DiagnosticStatus.WARN if self.estopped else DiagnosticStatus.OK
        summary = self.diagnostics.status(
            'axes', level, self.state.value,
            [('state', self.state)] + [(n, f'{x:.6f}') for n, x in zip(self.names, self.axes.position)])
        statuses = [summary, self.command_input.diagnostic_status()]
        if self.physics is not None:
            statuses.append(self._physics_status())
        self.diagnostics.publish(statuses)

    def _physics_status(self):
        factor = self.physics.real_time_factor()
        if math.isfinite(factor):
            self.real_time_factor = factor
        recovery, self.physics_recovery = self.physics_recovery, ''
        sample = self.sample
        values = [('real_time_factor', f'{self.real_time_factor:.2f}'),
                  ('steps_recovered', str(self.physics.engine.recoveries)),
                  ('contacts', str(len(sample.contacts) if sample else 0)),
                  ('max_contact_force', f'{max((c.force for c in sample.contacts), default=0.0):.4f}'
                   if sample else '0')]
        if self.physics_fault:
            return self.diagnostics.status('physics', DiagnosticStatus.ERROR,
                                           f'stuck, not following rack_command: {self.physics_fault}; '
                                           'call clear_fault', values)
        if recovery:
            return self.diagnostics.status('physics', DiagnosticStatus.WARN,
                                           f'a step went wrong and was recovered: {recovery}', values)
        return self.diagnostics.status('physics', DiagnosticStatus.OK,
                                       f'real-time factor {self.real_time_factor:.2f}', values)


def main(args=None):
    return run(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
