"""link_node: the operator's host and the robot's joined over Zenoh, mutual TLS, default deny.

One on each host: ``role: robot`` listens on ``endpoint``, ``role: operator``
(or ``viewer``, which only watches) connects to it. Each relays the fixed
allowlist of ``catheter_link.contract`` one way, as the CDR bytes DDS carries,
and DDS itself stays on each host (the stack's discovery default). It refuses
to start (exit 2, naming the setting) without TLS, without mutual
authentication, with a key others can read, or with a certificate that is
expired or not the site CA's (``catheter_common.tls``, ``session_config``).

A heartbeat goes both ways every ``heartbeat_period``. On the robot's side,
when the operator's stops (1.5 periods, checked every half period) the link
stops relaying commands at once and reports an ERROR diagnostic; it relays
again only once the operator is back and a command timeout has passed since
the loss, so kinematics_node has timed out and waits for a fresh deadman
press (its re-arm rule). A command older than ``command_timeout`` when it
arrives is dropped and counted (``relay.CommandGate``).

Threads: Zenoh calls back on its own threads; those callbacks only decode,
decide under one lock and publish (rcl's publish is thread-safe). Timers,
services and diagnostics run on the node's executor.
"""

import functools
import importlib
import threading
import time

import zenoh
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future

from catheter_common import qos as contract_qos
from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.sampling import Sampler
from catheter_common.tls import check_tls_files
from catheter_link.contract import COMMAND_TOPICS, SERVICES, STATE_TOPICS, CONSOLE_RATE, heartbeat_key
from catheter_link.relay import CommandGate, PeerWatch, envelope, open_envelope
from catheter_link.session_config import ROLES, LinkSettings, check_settings, heartbeat_timeout, zenoh_config

QOS = {'command': contract_qos.COMMAND_QOS, 'state': contract_qos.STATE_QOS,
       'diagnostics': contract_qos.DIAGNOSTICS_QOS, 'action_feedback': contract_qos.ACTION_FEEDBACK_QOS,
       'action_status': contract_qos.ACTION_STATUS_QOS}
STATUS_PERIOD = 1.0   # s between two routine link diagnostics (a change is reported at once)


def _one_of(choices):
    return lambda value: None if value in choices else f"expected one of {', '.join(choices)}"


PARAMS = {
    'role': Param('', 'robot (listens on endpoint, relays the commands into its graph), operator (connects, '
                      'relays the teleop and the console to the robot) or viewer (connects, only watches).',
                  check=_one_of(ROLES)),
    'endpoint': Param('', 'tls/<address>:<port>: where the robot listens (its address on the link), or the '
                          "robot's address the others connect to; only tls/."),
    'tls_ca': Param('', "The site CA's certificate (PEM): every peer's certificate must be signed by it."),
    'tls_certificate': Param('', "This host's certificate (PEM, signed by tls_ca; make_certs)."),
    'tls_key': Param('', "This host's private key (PEM; readable by its owner only, 0600)."),
    'robot_name': Param('robot', "The common name of the robot's certificate (the robot checks its own, the "
                                 "others accept the state only from it)."),
    'operator_names': Param(['operator'], 'Robot side: common names whose certificates may steer '
                                          '(commands, services, the action).'),
    'viewer_names': Param(['viewer'], 'Robot side: common names whose certificates may only watch the state.'),
    'heartbeat_period': Param(0.05, 's between two heartbeats each way; the peer is lost after 1.5 periods '
                                    'without one (reported within two).', min=0.01, max=1.0),
    'command_timeout': Param(0.2, "s: a command older than this when it arrives is dropped (kinematics_node's "
                                  'command_timeout: keep them equal).', min=0.01, max=5.0),
    'state_rate': Param(CONSOLE_RATE, 'Hz at most of the state the console draws (catheter_state, joint_states, '
                                      'tip_pose, backbone, contact_state, contact_markers): the newest sample.',
                        min=0.1, max=1000.0),
    'zenoh_config': Param('', "A lab's own Zenoh configuration file (JSON5) for what the link leaves open "
                              '(buffers, logging); one that touches TLS, access control, endpoints or '
                              'scouting is refused.'),
}


def interface_class(name):
    """The Python class of 'pkg/msg/Type', 'pkg/srv/Type' or 'pkg/action/Type:Part'."""
    path, _, part = name.partition(':')
    package, kind, type_name = path.split('/')
    found = getattr(importlib.import_module(f'{package}.{kind}'), type_name)
    return getattr(found.Impl, part) if part else found


class LinkNode(Node):
    def __init__(self, **kwargs):
        super().__init__('link_node', **kwargs)
        p = declare_parameters(self, PARAMS)
        self.settings = LinkSettings(
            role=p.role, endpoint=p.endpoint, tls_ca=p.tls_ca, tls_certificate=p.tls_certificate, tls_key=p.tls_key,
            robot_name=p.robot_name, operator_names=tuple(n for n in p.operator_names if n),
            viewer_names=tuple(n for n in p.viewer_names if n))
        try:
            check_settings(self.settings)
            identity = check_tls_files(p.tls_ca, p.tls_certificate, p.tls_key, names={
                'ca': 'tls_ca', 'certificate': 'tls_certificate', 'key': 'tls_key'})
            if p.role == 'robot' and identity.common_name != p.robot_name:
                raise ValueError(f'robot_name: {p.robot_name!r}, but the certificate names '
                                 f'{identity.common_name!r}: the operators would refuse its state')
            config = zenoh_config(self.settings, p.zenoh_config)
        except ValueError as exc:
            raise ConfigurationError(str(exc)) from None
        self.role, self.robot = p.role, p.role == 'robot'
        self.period = p.heartbeat_period
        self.diagnostics = Diagnostics(self)
        self.refusals = {}
        self._lock = threading.Lock()   # the watch and the gate, shared with Zenoh's threads
        self.peer = PeerWatch(heartbeat_timeout(p.heartbeat_period))
        self.gate = CommandGate(p.command_timeout)
        self._sequence = 0
        self._wake = self.create_guard_condition(lambda: None)   # a reply arrived on Zenoh's thread

        zenoh.init_log_from_env_or('error')
        self.session = zenoh.open(config)
        self._relay_topics(p.state_rate)
        if self.robot:
            self._answer_services()
        elif self.role == 'operator':
            self._offer_services()
        if self.role != 'viewer':   # a viewer's heartbeat would count for nothing: it may not steer
            self._heartbeat = self.session.declare_publisher(
                heartbeat_key(self.role), priority=zenoh.Priority.REAL_TIME, express=True,
                congestion_control=zenoh.CongestionControl.DROP)
        self.session.declare_subscriber(heartbeat_key('operator' if self.robot else 'robot'), self._on_heartbeat)

        steady = Clock(clock_type=ClockType.STEADY_TIME)   # a replayed clock must not stop the heartbeat
        if self.role != 'viewer':
            self.create_timer(self.period, self._send_heartbeat, clock=steady)
        self.create_timer(self.period / 2, self._check_peer, clock=steady)
        self.create_timer(STATUS_PERIOD, self._report, clock=steady)
        self.get_logger().info(
            f"{self.role} link as {identity.common_name!r} {'listening on' if self.robot else 'to'} {p.endpoint}, "
            f'heartbeat every {self.period * 1000:g} ms')

    # -- topics ---------------------------------------------------------------

    def _relay_topics(self, state_rate):
        """Each topic of the allowlist, from this host's graph to Zenoh or from Zenoh into it.

        A topic with a rate is sampled: its newest sample taken at that rate (nothing when none
        came since), so the handle's 100 Hz never wakes this node; the others go sample by sample.
        """
        outgoing = STATE_TOPICS if self.robot else (COMMAND_TOPICS if self.role == 'operator' else ())
        incoming = COMMAND_TOPICS if self.robot else STATE_TOPICS
        self.sampler = Sampler(self)
        sampled_at = {}   # Hz -> [(Sampled, Zenoh publisher)]
        for topic in outgoing:
            commands = topic.to_robot
            publisher = self.session.declare_publisher(
                topic.key, express=commands, congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.INTERACTIVE_HIGH if commands else zenoh.Priority.DATA)
            kind, qos = interface_class(topic.type), QOS[topic.qos]
            if topic.rate is None:
                self.create_subscription(kind, topic.name, functools.partial(self._send, publisher), qos, raw=True)
                continue
            rate = state_rate if topic.rate == CONSOLE_RATE else topic.rate
            sampled_at.setdefault(rate, []).append((self.sampler.subscribe(kind, topic.name, qos, raw=True),
                                                    publisher))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        for rate, sampled in sampled_at.items():
            self.create_timer(1.0 / rate, functools.partial(self._send_newest, sampled), clock=steady)
        for topic in incoming:
            kind = interface_class(topic.type)
            publisher = self.create_publisher(kind, topic.name, QOS[topic.qos])
            self.session.declare_subscriber(topic.key, functools.partial(
                self._on_command if self.robot else self._on_state, topic, kind, publisher))

    def _stamp(self):
        self._sequence += 1
        return envelope(self.get_clock().now().nanoseconds, self._sequence)

    def _send(self, publisher, payload):
        publisher.put(payload, attachment=self._stamp())

    def _send_newest(self, sampled):
        for subscription, publisher in sampled:
            newest = subscription.newest()
            if newest is not None:
                publisher.put(newest, attachment=self._stamp())

    def _decode(self, topic, kind, sample):
        """(payload, age s) of a relayed sample, or None after a visible refusal."""
        try:
            payload = sample.payload.to_bytes()
            stamp_ns, _ = open_envelope(None if sample.attachment is None else sample.attachment.to_bytes())
            deserialize_message(payload, kind)   # never hand this graph bytes its nodes cannot read
        except Exception as exc:  # noqa: BLE001 - any malformed sample is refused, never relayed
            self._refuse(topic.name, f'{type(exc).__name__}: {exc}')
            return None
        return payload, (self.get_clock().now().nanoseconds - stamp_ns) * 1e-9

    def _on_command(self, topic, kind, publisher, sample):
        decoded = self._decode(topic, kind, sample)
        if decoded is None:
            return
        with self._lock:
            admitted = self.gate.admit(time.monotonic(), decoded[1])
        if admitted:
            publisher.publish(decoded[0])

    def _on_state(self, topic, kind, publisher, sample):
        decoded = self._decode(topic, kind, sample)
        if decoded is not None:
            publisher.publish(decoded[0])

    def _refuse(self, input_name, reason):
        reporter = self.refusals.get(input_name)
        if reporter is None:
            reporter = self.refusals[input_name] = BadInputReporter(self, input_name, self.diagnostics)
        reporter.refuse(reason)

    # -- services and the action's services ------------------------------------

    def _offer_services(self):
        """Operator side: each allowlisted service here, answered by the robot's over Zenoh."""
        for service in SERVICES:
            self.create_service(interface_class(service.type), service.name,
                                functools.partial(self._forward_call, service))

    async def _forward_call(self, service, request, response):
        done, replies = Future(), []

        def finished():   # on Zenoh's thread, once every reply came or the timeout passed
            done.set_result(replies[0] if replies else None)
            self._wake.trigger()

        self.session.get(service.key, zenoh.handlers.Callback(replies.append, finished),
                         payload=serialize_message(request), timeout=service.timeout)
        reply = await done
        if reply is not None and reply.ok is not None:
            try:
                return deserialize_message(reply.ok.payload.to_bytes(), type(response))
            except Exception as exc:  # noqa: BLE001 - a malformed reply is a failed call
                reason = f'unreadable reply: {exc}'
        elif reply is not None:
            reason = reply.err.payload.to_bytes().decode(errors='replace')
        else:
            reason = f'no reply from the robot within {service.timeout:g} s'
        self.get_logger().warning(f'{service.name} over the link failed: {reason}')
        return _failed(response, f'link: {reason}')

    def _answer_services(self):
        """Robot side: a query on a service key calls this graph's service and replies with its answer."""
        self.clients_by_key = {}
        for service in SERVICES:
            kind = interface_class(service.type)
            client = self.create_client(kind, service.name)
            self.session.declare_queryable(service.key, functools.partial(self._on_query, service, kind, client))

    def _on_query(self, service, kind, client, query):
        try:
            request = deserialize_message(query.payload.to_bytes(), kind.Request)
        except Exception as exc:  # noqa: BLE001 - a malformed request is refused, never called
            self._refuse(service.name, f'{type(exc).__name__}: {exc}')
            query.reply_err(f'unreadable {service.name} request')
            query.drop()
            return
        if not client.service_is_ready():
            query.reply_err(f'no {service.name} service on the robot')
            query.drop()
            return
        client.call_async(request).add_done_callback(functools.partial(self._reply, query))

    @staticmethod
    def _reply(query, future):
        query.reply(query.key_expr, serialize_message(future.result()))
        query.drop()   # the last reply: the operator's call returns now, not at its timeout

    # -- heartbeat, loss, diagnostics -------------------------------------------

    def _send_heartbeat(self):
        self._heartbeat.put(self._stamp())

    def _on_heartbeat(self, sample):
        try:
            stamp_ns, _ = open_envelope(sample.payload.to_bytes())
        except ValueError as exc:
            self._refuse('heartbeat', str(exc))
            return
        offset = (self.get_clock().now().nanoseconds - stamp_ns) * 1e-9
        with self._lock:
            came_back = self.peer.heard(time.monotonic(), offset)
            if came_back and self.robot:
                self.gate.operator_back()
        if came_back:
            self.get_logger().info(f"{'operator' if self.robot else 'robot'} connected")

    def _check_peer(self):
        with self._lock:
            now = time.monotonic()
            lost = self.peer.check(now)
            if lost and self.robot:
                self.gate.operator_lost(now)
        if lost:
            who = 'operator' if self.robot else 'robot'
            self.get_logger().error(
                f'{who} lost: no heartbeat for {self.peer.timeout * 1000:g} ms'
                + (': commands stopped, a fresh deadman press is needed' if self.robot else ''))
            self._report()

    def _report(self):
        with self._lock:
            peer, gate = self.peer, self.gate.counts
            alive, losses, offset, silence = peer.alive, peer.losses, peer.offset, peer.silence
            counts = (gate.relayed, gate.stale, gate.while_lost)
        who = 'operator' if self.robot else 'robot'
        if alive:
            level, message = DiagnosticStatus.OK, f'{who} connected'
        elif losses:
            level, message = DiagnosticStatus.ERROR, f'{who} lost' + (
                ': commands stopped until it is back and the deadman is pressed afresh' if self.robot else '')
        else:
            level, message = DiagnosticStatus.WARN, f'waiting for the {who} ({self.settings.endpoint})'
        values = [('role', self.role), ('endpoint', self.settings.endpoint), ('losses', losses),
                  ('silent_ms_when_lost', 'never lost' if silence is None else f'{silence * 1000:.1f}'),
                  ('clock_offset_ms', 'unknown' if offset is None else f'{offset * 1000:.1f}')]
        if self.robot:
            values += [('commands_relayed', counts[0]), ('commands_stale', counts[1]),
                       ('commands_while_lost', counts[2])]
        values += [(f'refused_{name}', r.refused) for name, r in self.refusals.items()]
        self.diagnostics.publish([self.diagnostics.status('link', level, message, values)])

    def destroy_node(self):
        session = getattr(self, 'session', None)
        if session is not None:
            session.close()
        sampler = getattr(self, 'sampler', None)
        if sampler is not None:
            sampler.destroy()
        super().destroy_node()


def _failed(response, reason):
    """``response`` saying the call failed, in the words its type has."""
    if hasattr(response, 'success'):
        response.success = False
    if hasattr(response, 'message'):
        response.message = reason
    if hasattr(response, 'return_code'):   # action_msgs/CancelGoal
        response.return_code = response.ERROR_REJECTED
    return response


def link_node():
    return LinkNode()


def main(args=None):
    return run(link_node, args)
