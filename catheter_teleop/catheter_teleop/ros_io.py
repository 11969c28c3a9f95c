"""What joystick_node and keyboard_node share on the ROS side.

The parameters both take (speeds, speed steps, rate, service names,
handover timeout, kinematics_node's command timeout), the command publishers
(``tip_velocity``, ``bend_velocity``), the asynchronous home / estop /
clear_fault service calls, kinematics_node's ``catheter_state``, which a
press waits on (:class:`KinematicsState`), and the handover's ROS side
(:class:`HandoverIO`: the navigator's ``navigation/bend_velocity`` in,
``supervision`` out). The teleop logic itself lives in the rclpy-free modules.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import TwistStamped
from rclpy.duration import Duration
from std_srvs.srv import Trigger

from catheter_common.arming import COMMAND_TIMEOUT
from catheter_common.diagnostics import BadInputReporter
from catheter_common.names import FRAME_TIP
from catheter_common.params import ConfigurationError, Param
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_common.stamps import stamp_seconds
from catheter_msgs.msg import BendVelocity, CatheterState, Supervision
from catheter_teleop.commands import (ACTION_CLEAR_FAULT, ACTION_ESTOP, ACTION_HOME, BendCommand,
                                      Command, Limits, StepOutput, TipCommand)
from catheter_teleop.handover import STATE_NAMES, NavigatorRelay
from catheter_teleop.shaping import SpeedSteps


def _service_name(value):
    return None if value else 'must not be empty'


# Defaults suited to a catheter: 5 mm/s of lateral tip motion, 10 deg/s of
# bending (a full 36 deg bend of the distal segment in under 4 s), 2 mm/s of
# insertion, as the paper advances its linear stage "slowly".
SHARED_PARAMETERS = {
    'rate': Param(50.0, 'Command publish rate while moving, Hz (one zero is sent at once on stop); '
                  "well above 1 / kinematics_node's command_timeout.", min=10.0, max=200.0),
    'max_tip_speed': Param(0.005, 'Lateral tip speed at full deflection and speed scale 1, m/s (5 mm/s).',
                           min=1e-4, max=0.05),
    'max_bend_rate': Param(math.radians(10.0), 'Bending rate of one segment at full deflection and speed '
                           'scale 1, rad/s (0.1745 = 10 deg/s).', min=1e-3, max=2.0),
    'max_insertion_speed': Param(0.002, 'Insertion stage speed at full deflection and speed scale 1, m/s '
                                 '(2 mm/s).', min=1e-4, max=0.05),
    'insertion_enabled': Param(False, 'Drive a linear insertion stage (only where one is fitted): '
                               'BendVelocity.insertion_rate, or twist.linear.z of catheter_tip in tip mode.',
                               read_only=True),
    'speed_steps': Param([0.25, 0.5, 1.0], 'Speed scale factors in (0, 1], increasing; stepped by buttons/keys.'),
    'initial_speed_step': Param(1, 'Index into speed_steps at start.', min=0, max=31),
    'home_service': Param('home', 'std_srvs/Trigger service that straightens the catheter.', check=_service_name),
    'estop_service': Param('estop', 'std_srvs/Trigger service that stops everything.', check=_service_name),
    'clear_fault_service': Param('clear_fault', 'std_srvs/Trigger service that resets an e-stop or fault.',
                                 check=_service_name),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
    'handover_timeout': Param(0.2, 'While handed over, a navigator command (navigation/bend_velocity) is '
                              'relayed for this long after its arrival, s (node clock); after that, and '
                              "before the first, a zero. kinematics_node's command_timeout (0.2 s) cannot "
                              'catch a dead navigator: the relay restamps.', min=0.02, max=1.0),
    'command_timeout': Param(COMMAND_TIMEOUT, "kinematics_node's command_timeout, s (its default): a press "
                             'moves once catheter_state, stamped this long after its first zero, shows '
                             "kinematics_node following. Not below kinematics_node's.", min=0.01, max=10.0),
}

NAVIGATION_TOPIC = 'navigation/bend_velocity'
SUPERVISION_TOPIC = 'supervision'


def limits_from(params) -> Limits:
    return Limits(params.max_tip_speed, params.max_bend_rate, params.max_insertion_speed)


def speed_steps_from(params) -> SpeedSteps:
    try:
        return SpeedSteps(params.speed_steps, params.initial_speed_step)
    except ValueError as exc:
        raise ConfigurationError(f"parameter {exc}") from None


# s a press waits for catheter_state to show one of its zeros in force before the
# node says why nothing moves (a log line at most this often, and a WARN diagnostic)
PRESS_WAIT_REPORT = 2.0


class CommandOutput:
    """Publishes teleop commands and calls the action services for a node."""

    def __init__(self, node, params) -> None:
        self._node = node
        self._tip = node.create_publisher(TwistStamped, 'tip_velocity', COMMAND_QOS)
        self._bend = node.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self._clients = {
            ACTION_HOME: node.create_client(Trigger, params.home_service),
            ACTION_ESTOP: node.create_client(Trigger, params.estop_service),
            ACTION_CLEAR_FAULT: node.create_client(Trigger, params.clear_fault_service),
        }
        self.published = 0

    def perform(self, out: StepOutput) -> None:
        """Publish a step's commands, call its services and log its notes, in order."""
        for command in out.commands:
            self.publish(command)
        for action in out.actions:
            self.call(action)
        for note in out.notes:
            self._node.get_logger().info(note)

    def publish(self, command: Command) -> None:
        stamp = self._node.get_clock().now().to_msg()
        if isinstance(command, TipCommand):
            message = TwistStamped()
            message.header.stamp = stamp
            message.header.frame_id = FRAME_TIP  # the teleops steer in the tip frame
            message.twist.linear.x, message.twist.linear.y = command.x, command.y
            message.twist.linear.z = command.z  # the insertion stage rate, m/s
            self._tip.publish(message)
        elif isinstance(command, BendCommand):
            message = BendVelocity()
            message.header.stamp = stamp
            message.u_rate = list(command.u_rates)
            message.v_rate = list(command.v_rates)
            message.insertion_rate = command.insertion_rate
            self._bend.publish(message)
        self.published += 1

    def diagnostic_values(self) -> list:
        """What was published, and who listens: each command publisher's matched subscriptions,
        as this node sees them (discovery is per pair of nodes)."""
        return [('commands_published', self.published),
                ('tip_velocity_subscribers', self._tip.get_subscription_count()),
                ('bend_velocity_subscribers', self._bend.get_subscription_count())]

    def flush(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until every subscriber acknowledged what was sent.

        Only for a process about to stop (suspend): a zero still queued in
        the middleware would not leave a stopped process.
        """
        return all(p.wait_for_all_acked(Duration(seconds=timeout)) for p in (self._tip, self._bend))

    def call(self, action: str) -> None:
        """Call an action's service without waiting; the answer is logged."""
        client = self._clients[action]
        logger = self._node.get_logger()
        if not client.service_is_ready():
            # one call site per severity: rclpy refuses a call site whose severity changes
            text = f'{action}: service {client.srv_name} is not available; nothing was called'
            if action == ACTION_ESTOP:
                logger.error(text)
            else:
                logger.warning(text)
            return
        logger.info(f'{action}: calling {client.srv_name}')
        client.call_async(Trigger.Request()).add_done_callback(
            lambda future, name=client.srv_name: self._on_answer(action, name, future))

    def _on_answer(self, action, name, future) -> None:
        logger = self._node.get_logger()
        try:
            response = future.result()
        except Exception as exc:  # the call failed on the transport: report, never crash
            logger.error(f'{action}: {name} failed: {exc}')
            return
        if response.success:
            logger.info(f'{action}: {name} done: {response.message}')
        else:
            logger.warning(f'{action}: {name} refused: {response.message}')


class KinematicsState:
    """kinematics_node's ``catheter_state`` (``STATE_QOS``: the newest, read when the node acts),
    which a press waits on (:class:`catheter_common.arming.Press`), and why a press waits.

    No catheter_state (kinematics_node not running, or not discovered yet) means nothing
    moves: the press's zeros go on. A press that waits longer than PRESS_WAIT_REPORT says
    why, in a rate-limited WARN log line and in :meth:`waiting` for the node's diagnostic.
    """

    def __init__(self, node) -> None:
        self._node = node
        self.latest = None     # the newest catheter_state (None: none came)
        self.received = 0
        node.create_subscription(CatheterState, 'catheter_state', self._on_state, STATE_QOS)

    def _on_state(self, message: CatheterState) -> None:
        self.latest = message
        self.received += 1

    def now(self) -> float:
        """s of the node's clock, which stamps the commands (and a press's first zero)."""
        return self._node.get_clock().now().nanoseconds * 1e-9

    def waiting(self, press) -> str | None:
        """Why ``press`` has waited longer than PRESS_WAIT_REPORT, or None."""
        if not press.pressing or press.pressed_at is None or self.now() - press.pressed_at < PRESS_WAIT_REPORT:
            return None
        state = self.latest
        if state is None:
            return 'no catheter_state from kinematics_node: nothing moves (is kinematics_node running?)'
        age = self.now() - stamp_seconds(state.header.stamp)
        return (f'kinematics_node has not taken the press: catheter_state mode {state.mode!r}, '
                f'{age:.1f} s old: nothing moves')

    def report(self, press) -> None:
        """A tick: log why a press waits, at most every PRESS_WAIT_REPORT."""
        why = self.waiting(press)
        if why is not None:
            self._node.get_logger().warning(why, throttle_duration_sec=PRESS_WAIT_REPORT)

    def diagnostic_values(self) -> list:
        return [('catheter_state', self.latest.mode if self.latest is not None else 'none'),
                ('catheter_states_received', self.received)]


class HandoverIO:
    """The handover's ROS side for a teleop node.

    Subscribes the navigator's ``navigation/bend_velocity`` (``COMMAND_QOS``,
    as the navigator offers it) into a :class:`~catheter_teleop.handover.NavigatorRelay`;
    a refused message is reported through the node's bad-input path
    (:class:`~catheter_common.diagnostics.BadInputReporter`: a rate-limited
    warning and a WARN diagnostic ``<node>: input navigation/bend_velocity``).
    Publishes ``supervision`` (catheter_msgs/Supervision).
    """

    def __init__(self, node, params, segments: int, source: str, diagnostics) -> None:
        self._node = node
        self._source = source
        self.relay = NavigatorRelay(segments, params.handover_timeout, limits_from(params),
                                    params.insertion_enabled)
        self.bad_input = BadInputReporter(node, NAVIGATION_TOPIC, diagnostics)
        node.create_subscription(BendVelocity, NAVIGATION_TOPIC, self._on_command, COMMAND_QOS)
        # STATE_QOS (reliable, keep last 1, transient local): supervision is state, not a
        # command stream; a late subscriber (navigator_node restarted, a recorder, rviz) must
        # learn at once who may move the catheter, not only at the next tick.
        self._publisher = node.create_publisher(Supervision, SUPERVISION_TOPIC, STATE_QOS)
        self.state: int | None = None  # the last published

    def _now(self) -> float:
        return self._node.get_clock().now().nanoseconds * 1e-9

    def _on_command(self, message: BendVelocity) -> None:
        reason = self.relay.accept(message.u_rate, message.v_rate, message.insertion_rate, self._now())
        if reason is not None:
            self.bad_input.refuse(reason)

    def command(self) -> BendCommand:
        """What to relay now: the navigator's newest command while fresh, else a zero."""
        return self.relay.command(self._now())

    def publish(self, state: int) -> None:
        """Publish the state (every tick: the command rate)."""
        self.state = state
        message = Supervision()
        message.header.stamp = self._node.get_clock().now().to_msg()
        message.state = state
        message.source = self._source
        self._publisher.publish(message)

    def update(self, state: int) -> None:
        """Publish the state if it changed (outside a tick: at once)."""
        if state != self.state:
            self.publish(state)

    def diagnostic_values(self) -> list:
        return [('supervision', STATE_NAMES.get(self.state, 'none')),
                ('navigator_commands', self.relay.accepted),
                ('navigator_fresh', self.relay.fresh(self._now()))]
