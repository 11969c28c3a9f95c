"""kinematics_node: operator commands -> rack positions, by resolved-rate control.

Subscribes ``tip_velocity`` (geometry_msgs/TwistStamped, m/s, frame
``catheter_base`` or ``catheter_tip``), ``bend_velocity``
(catheter_msgs/BendVelocity, rad/s) and ``joint_states`` (measured racks, m).
Publishes ``rack_command`` (sensor_msgs/JointState, m) at ``rate``,
``catheter_state`` (catheter_msgs/CatheterState), with each catheter_state
the measured frames on ``/tf`` (tf2_msgs/TFMessage: catheter_base ->
[catheter_insertion ->] catheter_segment_k_tip ... -> catheter_tip, see
``frames.py``), and ``diagnostics`` (``kinematics_node: link``: how old the
commands arrive and the gaps between them, ``link_quality.py``).
Service ``home`` (std_srvs/Trigger): back to straight at ``home_speed``.
With an insertion stage (``insertion_joint``), the stage is one more joint
in rack_command and joint_states (m along catheter_base +z), driven by
``bend_velocity.insertion_rate`` and, in tip-velocity mode, by the z
component of the tip velocity (the operator's forward/back), while the
bends resolve x/y.

The node is an adapter: its tick (which command is in force, the timeout,
the control step, what is published) is ``loop.py``, which the offline
replay of recorded sessions runs too; the model is ``model.py``, the control
steps and limits are ``control.py``, the robot description is ``robot.py``,
the insertion stage is ``insertion.py``.
Nothing is commanded before the first joint_states; the commanded state
starts from the measured racks, so there is no jump at start.
After start and after a command timeout a non-zero command is ignored
until a zero command arrives (a fresh deadman press): see ``loop.py``.
"""

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Pose, PoseStamped, TransformStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.joint_command import BadCommand, parse_joint_positions
from catheter_common.names import FRAME_BASE
from catheter_common.params import ConfigurationError, Param, choice, declare_parameters
from catheter_common.qos import COMMAND_QOS, JOINT_FEEDBACK_QOS, STATE_QOS, TF_QOS
from catheter_kinematics.frames import FrameTree
from catheter_kinematics.link_quality import LinkQuality, asks_for_motion
from catheter_kinematics.loop import MAX_STEP_PERIODS, WAITING_FOR_ZERO, build_loop
from catheter_kinematics.robot_parameters import ROBOT_PARAMETERS, declare_robot_model
from catheter_kinematics.tip_feedback import FeedbackSettings
from catheter_msgs.msg import BendVelocity, CatheterState, SegmentState

__all__ = ['KinematicsNode', 'ROBOT_PARAMETERS', 'INSERTION_PARAMETERS', 'CONTROL_PARAMETERS',
           'FEEDBACK_PARAMETERS', 'MAX_STEP_PERIODS', 'main']

INSERTION_PARAMETERS = {
    'insertion_joint': Param('', "Joint name of the insertion stage; '' for a handle without one."),
    'insertion_limits': Param([-0.05, 0.30], 'Insertion stage travel [lower, upper], m.'),
    'insertion_max_speed': Param(0.01, 'Insertion stage speed limit, m/s.', min=1e-5, max=1.0),
    'insertion_following_window': Param(0.005, 'How far the commanded insertion may run ahead '
                                        'of the measured one, m.', min=1e-5, max=1.0),
}
CONTROL_PARAMETERS = {
    'rate': Param(100.0, 'Control and rack_command rate, Hz.', min=1.0, max=1000.0),
    'stepping': Param('event', 'event: a new command steps at once (dt: the time since the '
                      'previous step), the timer 1.5 periods later and then at rate; timer: '
                      'steps at rate only.', check=choice('event', 'timer')),
    'command_timeout': Param(0.2, 'A command older than this counts as zero, s.', min=0.01, max=10.0),
    'startup_timeout': Param(10.0, 'Complain when no joint_states arrived after this long, s.',
                             min=0.1, max=3600.0),
    'damping': Param(0.001, 'Damping of the least-squares inverse, m/rad.', min=1e-6, max=1.0),
    'segment_weights': Param([4.0, 1.0], 'Cost of moving each segment, base to tip (> 0); '
                             'higher = moves less.'),
    'following_window': Param(0.0002, 'How far a commanded rack may run ahead of the measured one, m.',
                              min=1e-6, max=0.06),
    'home_speed': Param(0.3, 'Bend rate while homing, rad/s.', min=1e-3, max=10.0),
    'backlash_take_up_share': Param(0.8, "The least share of a reversing rack's speed that takes up its "
                                    'play (the whole step slows for it); 0: only what the step leaves.',
                                    min=0.0, max=0.95),
    'max_tip_speed': Param(0.05, 'A faster tip_velocity is refused as absurd, m/s.', min=1e-4, max=10.0),
    'max_bend_rate': Param(5.0, 'A faster bend_velocity rate is refused as absurd, rad/s.',
                           min=1e-3, max=100.0),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
    # the "link" diagnostic (link_quality.py) over the last diagnostics_period
    'link_age_warn': Param(0.05, 'Warn when a command arrives older than this (header stamp to arrival), '
                           's; across machines only with synchronised clocks.', min=0.001, max=10.0),
    'link_gap_warn': Param(0.1, 'Warn when commands in motion arrive further apart than this, s '
                           "(above the teleop's period, below command_timeout).", min=0.001, max=10.0),
}

_FEEDBACK = FeedbackSettings()
FEEDBACK_PARAMETERS = {
    'tip_feedback': Param('none', "none: open loop; tip_pose: tip-velocity commands close the loop on a "
                          "tracker's tip_pose (catheter_base); the bend mode stays open loop.",
                          check=choice('none', 'tip_pose')),
    'tip_pose_timeout': Param(_FEEDBACK.timeout, 'tip_pose older than this opens the loop, s.',
                              min=0.005, max=10.0),
    'tip_feedback_gain': Param(_FEEDBACK.gain, 'Correction speed per m of tip error, 1/s.', min=0.01, max=100.0),
    'tip_feedback_max_speed': Param(_FEEDBACK.max_speed, 'Largest correction, m/s.', min=1e-5, max=1.0),
    'tip_feedback_max_error': Param(_FEEDBACK.max_error, 'How far the reference tip may lead the measured '
                                    'one, m.', min=1e-5, max=0.1),
    'tip_feedback_max_jump': Param(_FEEDBACK.max_jump, 'A tip_pose further than this from the last one is a '
                                   'fault (opens the loop), m.', min=1e-4, max=1.0),
    'tip_feedback_rejoin': Param(_FEEDBACK.rejoin, 'Consistent tip_pose samples after a fault before the '
                                 'loop closes again.', min=1, max=1000),
    'tip_feedback_deadband': Param(_FEEDBACK.deadband, "A tip error within this is left alone (the tracker's "
                                   'noise), m.', min=0.0, max=0.01),
    'tip_feedback_smoothing': Param(_FEEDBACK.smoothing, "Time constant of the measured tip's smoothing, s "
                                    '(0: none).', min=0.0, max=1.0),
}

# Event stepping: after a command's step, the timer's next step comes this many periods later.
EVENT_TIMER_PERIODS = 1.5


class KinematicsNode(Node):

    def __init__(self, **kwargs):
        super().__init__('kinematics_node', **kwargs)
        self.model = declare_robot_model(self)
        robot = self.model.robot
        self.params = declare_parameters(self, CONTROL_PARAMETERS)
        stage_parameters = declare_parameters(self, INSERTION_PARAMETERS)
        feedback = declare_parameters(self, FEEDBACK_PARAMETERS)
        settings = None if feedback.tip_feedback == 'none' else FeedbackSettings(
            gain=feedback.tip_feedback_gain, timeout=feedback.tip_pose_timeout,
            max_jump=feedback.tip_feedback_max_jump, max_speed=feedback.tip_feedback_max_speed,
            max_error=feedback.tip_feedback_max_error, rejoin=feedback.tip_feedback_rejoin,
            deadband=feedback.tip_feedback_deadband, smoothing=feedback.tip_feedback_smoothing)
        try:
            self.loop = build_loop(self.model, vars(self.params), vars(stage_parameters), settings)
        except ValueError as exc:
            raise ConfigurationError(str(exc)) from None
        self.names = list(robot.actuator_names)
        self.insertion_joint = self.loop.insertion_joint  # the stage's joint name, if fitted
        # joint names of rack_command / joint_states: the racks, then the stage
        self.axis_names = self.names + ([self.insertion_joint] if self.insertion_joint else [])
        self.limit_hits = 0
        self.started = self.get_clock().now()
        self.startup_warned = False
        self.last_held_report = -float('inf')  # monotonic s of the last "waiting for a zero" line

        self.diagnostics = Diagnostics(self)
        self.link = LinkQuality(self.params.link_age_warn, self.params.link_gap_warn,
                                self.params.diagnostics_period)
        inputs = ('tip_velocity', 'bend_velocity', 'joint_states') + (('tip_pose',) if self.loop.feedback else ())
        self.inputs = {name: BadInputReporter(self, name, self.diagnostics) for name in inputs}
        self.rack_command = self.create_publisher(JointState, 'rack_command', COMMAND_QOS)
        self.state = self.create_publisher(CatheterState, 'catheter_state', STATE_QOS)
        # /tf is absolute, as tf2 listens
        self.frames = FrameTree(self.model, has_stage=bool(self.insertion_joint))
        self.tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        # Each output message is built once; a tick sets its stamp and what changed (a tick
        # while holding, the servos at rest, reports the same configurations as the last).
        self.rack_message = JointState(name=self.axis_names)
        self.state_message = CatheterState()
        self.state_message.header.frame_id = FRAME_BASE
        self.state_of = None   # (commanded, measured, limits, mode) the state message holds
        self.tf_message = TFMessage(transforms=[_transform_stamped(parent, child)
                                                for parent, child in self.frames.edges])
        self.tf_of = None      # the measured report the tf message holds
        self.create_subscription(TwistStamped, 'tip_velocity', self.on_tip_velocity, COMMAND_QOS)
        self.create_subscription(BendVelocity, 'bend_velocity', self.on_bend_velocity, COMMAND_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_joint_states, JOINT_FEEDBACK_QOS)
        if self.loop.feedback is not None:
            self.create_subscription(PoseStamped, 'tip_pose', self.on_tip_pose, STATE_QOS)
        self.create_service(Trigger, 'home', self.on_home)
        self.event_stepping = self.params.stepping == 'event'
        self.period_ns = int(round(self.loop.period * 1e9))
        self.step_timer = self.create_timer(self.loop.period, self.on_step)
        self.create_timer(self.params.diagnostics_period, self.publish_diagnostics)
        self.get_logger().info(
            f'{robot.n_segments} segments, joints {self.axis_names}, {self.params.rate:g} Hz; '
            'waiting for joint_states')

    # -- inputs -------------------------------------------------------------

    def on_tip_velocity(self, message):
        linear = message.twist.linear
        stamp, now = _stamp_ns(message.header.stamp), self._now_ns()
        self.link.received(stamp, now, asks_for_motion((linear.x, linear.y, linear.z)))
        refused = self.loop.accept_tip_velocity(
            [linear.x, linear.y, linear.z], message.header.frame_id, stamp, now)
        self._report('tip_velocity', refused)
        self._step_for_command()

    def on_bend_velocity(self, message):
        stamp, now = _stamp_ns(message.header.stamp), self._now_ns()
        self.link.received(stamp, now, asks_for_motion((*message.u_rate, *message.v_rate,
                                                        message.insertion_rate)))
        refused = self.loop.accept_bend_velocity(
            message.u_rate, message.v_rate, message.insertion_rate, stamp, now)
        self._report('bend_velocity', refused)
        self._step_for_command()

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _report(self, input_name=None, refused=None):
        """Log a refusal of ``input_name``, and what the loop says happened."""
        if refused:
            self.inputs[input_name].refuse(refused)
        for kind, detail in self.loop.events:
            if kind == 'refused':
                self.inputs[detail[0]].refuse(detail[1])
            elif kind == 'held':
                self._report_held(*detail)
            elif kind == 'warn':   # the closed loop opened
                self.get_logger().warning(detail)
                self.publish_diagnostics()
            else:
                self.get_logger().info(detail)
        self.loop.events.clear()

    def _report_held(self, input_name, reason):
        """A non-zero command ignored while disarmed: one log line and diagnostic per second."""
        now = time.monotonic()
        if now - self.last_held_report < 1.0:
            return
        self.last_held_report = now
        self.get_logger().warning(f'holding, ignored {input_name} ({self.loop.waiting} so far): {reason}')
        self.publish_diagnostics()

    def on_joint_states(self, message):
        try:
            # other joints (an insertion stage) may share the message
            measured = parse_joint_positions(message.name, message.position, self.axis_names,
                                             ignore_unknown=True)
        except BadCommand as exc:
            return self.inputs['joint_states'].refuse(str(exc))
        if self.loop.measured is None:
            self.get_logger().info(f'first joint_states: {self.axis_names} at {measured.tolist()} m')
        self.loop.set_measured(measured, self._now_ns())

    def on_tip_pose(self, message):
        p, o = message.pose.position, message.pose.orientation
        refused = self.loop.accept_tip_pose((p.x, p.y, p.z), (o.x, o.y, o.z, o.w), self._now_ns())
        self._report('tip_pose', refused)

    def on_home(self, request, response):
        if not self.loop.start_homing():
            response.success = False
            response.message = 'no joint_states yet: nothing to home'
            return response
        response.success = True
        response.message = f'homing to straight at {self.params.home_speed:g} rad/s'
        return response

    # -- the control loop ---------------------------------------------------

    def on_step(self):
        if self.step_timer.timer_period_ns != self.period_ns:   # after a command's step
            self._next_timer_step(self.period_ns)
        now = self.get_clock().now()
        tick = self.loop.step(now.nanoseconds)
        self._report()
        if tick is None:
            self._complain_if_no_feedback(now)
            return
        self._publish_tick(now, tick)

    def _step_for_command(self):
        """Event stepping: a new command's step and rack_command at once.

        The timer steps again only if no command came for EVENT_TIMER_PERIODS periods, then
        at rate: a stream at the rate is stepped by its own commands, and a timer step just
        before a command would leave that command a step of microseconds, its motion on
        the racks only at the step after.
        """
        if not self.event_stepping:
            return
        now = self.get_clock().now()
        tick = self.loop.step_for_command(now.nanoseconds)
        if tick is None:
            return
        self._next_timer_step(int(self.period_ns * EVENT_TIMER_PERIODS))
        self._report()
        self._publish_tick(now, tick)

    def _next_timer_step(self, after_ns):
        """The timer's next step ``after_ns`` from now, and then every ``after_ns``."""
        self.step_timer.timer_period_ns = after_ns
        self.step_timer.reset()

    def _publish_tick(self, now, tick):
        if tick.active_limits:
            self.limit_hits += 1
        self._publish_rack_command(now, tick)
        self._publish_state(now, tick)
        self._publish_tf(now, tick)

    def _complain_if_no_feedback(self, now):
        waited = (now - self.started).nanoseconds * 1e-9
        if waited > self.params.startup_timeout and not self.startup_warned:
            self.startup_warned = True
            self.get_logger().error(
                f'no joint_states after {waited:.1f} s: is driver_node or sim_node running '
                f'and publishing {self.axis_names}? Nothing is commanded until it arrives.')

    # -- outputs ------------------------------------------------------------

    def _publish_rack_command(self, now, tick):
        message = self.rack_message
        message.header.stamp = now.to_msg()
        message.position = tick.rack_command.tolist()
        self.rack_command.publish(message)

    def _publish_state(self, now, tick):
        message = self.state_message
        message.header.stamp = now.to_msg()
        held = self.state_of
        if (held is None or tick.commanded is not held[0] or tick.measured is not held[1]
                or (tick.active_limits, tick.mode) != held[2:]):
            message.commanded = _segment_states(tick.commanded)
            message.measured = _segment_states(tick.measured)
            message.tip_pose_commanded = _pose(tick.commanded)
            message.tip_pose_measured = _pose(tick.measured)
            message.insertion_commanded = tick.commanded.insertion
            message.insertion_measured = tick.measured.insertion
            message.active_limits = list(tick.active_limits)
            message.mode = tick.mode
            self.state_of = (tick.commanded, tick.measured, tick.active_limits, tick.mode)
        self.state.publish(message)

    def _publish_tf(self, now, tick):
        """The frames of the measured configuration, stamped as catheter_state."""
        measured = tick.measured
        stamp = now.to_msg()
        transforms = self.tf_message.transforms
        if measured is not self.tf_of:
            q = np.column_stack([measured.u, measured.v]).ravel()
            for message, link in zip(transforms, self.frames.links(q, measured.insertion)):
                translation, rotation = message.transform.translation, message.transform.rotation
                translation.x, translation.y, translation.z = link.translation
                rotation.x, rotation.y, rotation.z, rotation.w = link.rotation
            self.tf_of = measured
        for message in transforms:
            message.header.stamp = stamp
        self.tf.publish(self.tf_message)

    def publish_diagnostics(self):
        mode, active_limits = self.loop.mode, self.loop.active_limits
        if self.loop.measured is None:
            # say so on catheter_state too (empty segments: nothing is known yet)
            waiting = CatheterState(mode=CatheterState.MODE_WAITING)
            waiting.header.stamp = self.get_clock().now().to_msg()
            waiting.header.frame_id = FRAME_BASE
            self.state.publish(waiting)
            waited = (self.get_clock().now() - self.started).nanoseconds * 1e-9
            level = DiagnosticStatus.ERROR if waited > self.params.startup_timeout else DiagnosticStatus.OK
            status = self.diagnostics.status('controller', level, 'waiting for joint_states',
                                             [('waited_s', f'{waited:.1f}')])
        else:
            level = DiagnosticStatus.WARN if 'following' in active_limits else DiagnosticStatus.OK
            text = f'{mode}; limits: {", ".join(active_limits)}' if active_limits else mode
            if self.loop.waiting:  # commands come, and are ignored until a zero
                level, text = DiagnosticStatus.WARN, f'{mode}; {WAITING_FOR_ZERO}'
            status = self.diagnostics.status('controller', level, text, [
                ('mode', mode), ('active_limits', ' '.join(active_limits)),
                ('steps_with_limits', self.limit_hits), ('armed', self.loop.armed),
                ('ignored_while_disarmed', self.loop.ignored)])
        feedback = self._feedback_status()
        link = self.link.report(self._now_ns())
        link_status = self.diagnostics.status(
            'link', DiagnosticStatus.WARN if link.warn else DiagnosticStatus.OK, link.message, link.values())
        self.diagnostics.publish([status, link_status] + feedback
                                 + [r.diagnostic_status() for r in self.inputs.values()])

    def _feedback_status(self):
        """The closed loop's status: OK closed, WARN open (and why); none without tip_feedback."""
        feedback = self.loop.feedback
        if feedback is None:
            return []
        level = DiagnosticStatus.OK if feedback.closed else DiagnosticStatus.WARN
        text = 'closed loop on tip_pose' if feedback.closed else f'open loop: {feedback.fault}'
        return [self.diagnostics.status('tip_feedback', level, text, [
            ('closed', feedback.closed), ('tip_pose_refused', feedback.refused)])]


def _stamp_ns(stamp):
    """A header stamp in ns; a negative one (rclpy's Time refuses it) counts as unstamped."""
    return max(0, stamp.sec * 1_000_000_000 + stamp.nanosec)


def _segment_states(report):
    return [SegmentState(bend_angle=float(report.bend_angles[k]),
                         bend_plane=float(report.bend_planes[k]), u=float(report.u[k]), v=float(report.v[k]),
                         curvature=float(report.curvatures[k]), length=float(report.lengths[k]))
            for k in range(len(report.u))]


def _transform_stamped(parent, child):
    message = TransformStamped()
    message.header.frame_id = parent
    message.child_frame_id = child
    return message


def _pose(report):
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(x) for x in report.tip_position)
    x, y, z, w = report.tip_orientation
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = x, y, z, w
    return pose


def main(args=None):
    # EventsExecutor: less CPU and timer jitter than the default (make bench; docs/performance.md, Executors)
    return run(KinematicsNode, args, executor='events')


if __name__ == '__main__':
    raise SystemExit(main())
