"""Two link_nodes on this machine, robot and operator, each side its own ROS domain (the DDS of one
"host" never sees the other's): what crosses, one way each; the services and the action; a stale
command dropped and counted; a lost operator stops the commands and raises the ERROR.

The same over two network namespaces, with the real graph, intruders and a packet capture:
tests/link/test_link_two_hosts.py.
"""

import time

import pytest
import zenoh
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from rclpy.action import ActionClient, ActionServer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from catheter_common.qos import COMMAND_QOS, DIAGNOSTICS_QOS, STATE_QOS
from catheter_link.contract import COMMAND_KEYS
from catheter_link.relay import envelope
from catheter_link.session_config import LinkSettings, zenoh_config
from catheter_msgs.action import Cannulate
from catheter_msgs.msg import CatheterState
from catheter_harness.waiting import wait_until
from tests.harness import DomainAllocator, Probe
from tests.link.linked import COMMAND_TIMEOUT, HEARTBEAT_PERIOD, BackgroundSpin, link_params, make_test_site

LINK_TIMEOUT = 20.0   # s for the two sides to find each other (DDS matching included; ~1 s measured)


def _port(domain):
    return 17000 + domain   # each test holds its domain: no two running tests share a port


@pytest.fixture
def operator_domain():
    domain, lock = DomainAllocator().acquire()
    try:
        yield domain
    finally:
        lock.close()


class Linked:
    """The two links running, and a probe on each side (the robot's spun in the background)."""

    def __init__(self, graph, ros_domain, operator_domain, tmp_path):
        self.site, self.foreign = make_test_site(tmp_path)
        self.graph, self.endpoint = graph, f'tls/127.0.0.1:{_port(ros_domain)}'
        self.robot_link = graph.start('link_node', name='link_robot', params=link_params(
            'robot', self.site.hosts['robot'], self.endpoint))
        self.operator_domain = operator_domain
        self.operator_link = self.start_operator()
        self.robot = Probe(ros_domain, graph, name='robot_probe')
        self.operator = Probe(operator_domain, graph, name='operator_probe')
        self.robot_diagnostics = self.robot.collect('diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
        self.operator_diagnostics = self.operator.collect('diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
        self.spin = BackgroundSpin(self.robot)

    def start_operator(self, name='link_operator'):
        return self.graph.start('link_node', name=name, args=['--domain-id', str(self.operator_domain)],
                                params=link_params('operator', self.site.hosts['operator'], self.endpoint))

    def link_status(self, collector, role, predicate):
        """Wait for a new ``link_node: link`` status of ``role`` meeting ``predicate``; its values.

        On the robot's side, whose probe spins in the background, by looking; on the operator's, spinning."""
        cursor = len(collector.messages)

        def matching():
            nonlocal cursor
            for message in collector.messages[cursor:]:
                cursor += 1
                for s in message.status:
                    values = {kv.key: kv.value for kv in s.values}
                    if s.name == 'link_node: link' and values.get('role') == role and predicate(s):
                        return {**values, 'message': s.message}
            return None
        if collector in (self.robot_diagnostics,):
            return wait_until(matching, LINK_TIMEOUT, f'a link status of the {role}', detail=self.graph.report)
        return self.operator.wait_until(matching, LINK_TIMEOUT, f'a link status of the {role}')

    def close(self):
        self.spin.stop()
        self.operator.close()
        self.robot.close()


@pytest.fixture
def linked(graph, ros_domain, operator_domain, tmp_path):
    linked = Linked(graph, ros_domain, operator_domain, tmp_path)
    try:
        yield linked
    finally:
        linked.close()


def _connected(status):
    return status.level == DiagnosticStatus.OK


def _twist(probe, frame='catheter_base'):
    message = TwistStamped()
    message.header.stamp = probe.node.get_clock().now().to_msg()
    message.header.frame_id = frame
    message.twist.linear.x = 0.001
    return message


def test_commands_cross_to_the_robot_the_state_back_and_nothing_else_either_way(linked):
    robot, operator = linked.robot, linked.operator
    # the robot's own status crosses too: it is in the robot's diagnostics, relayed
    linked.link_status(linked.operator_diagnostics, 'robot', _connected)
    commands = robot.collect('tip_velocity', TwistStamped, COMMAND_QOS)
    racks = robot.collect('rack_command', JointState, COMMAND_QOS)
    states = operator.collect('catheter_state', CatheterState, STATE_QOS)
    echoed = operator.collect('tip_velocity', TwistStamped, COMMAND_QOS)
    operator_commands = operator.publisher('tip_velocity', TwistStamped)
    operator_racks = operator.publisher('rack_command', JointState)
    robot_state = robot.publisher('catheter_state', CatheterState, STATE_QOS)
    robot_commands = robot.publisher('tip_velocity', TwistStamped)

    def traffic():
        operator_commands.publish(_twist(operator, 'marker-frame'))
        operator_racks.publish(JointState(name=['rack_1'], position=[0.001]))
        robot_state.publish(CatheterState())
        robot_commands.publish(_twist(robot, 'from-the-robot'))
        return bool(commands.messages) and bool(states.messages)
    operator.wait_until(traffic, LINK_TIMEOUT, 'a command at the robot and a state at the operator')
    for _ in range(20):   # 1 s more of the same
        traffic()
        operator.spin_for(0.05)
    assert 'marker-frame' in {m.header.frame_id for m in commands.messages}
    assert not racks.messages, 'rack_command is not in the allowlist: it must not reach the robot'
    assert not [m for m in echoed.messages if m.header.frame_id == 'from-the-robot'], \
        'tip_velocity goes to the robot only'


def test_services_and_the_action_cross_from_the_operator(linked):
    robot, operator = linked.robot, linked.operator
    robot.node.create_service(Trigger, 'estop', lambda _, response: Trigger.Response(
        success=True, message='stopped on the robot'))

    def execute(goal):
        for phase in ('aim', 'turn', 'advance'):
            goal.publish_feedback(Cannulate.Feedback(phase=phase))
            time.sleep(0.05)
        goal.succeed()
        return Cannulate.Result(time=1.5, attempts=1)
    ActionServer(robot.node, Cannulate, 'cannulate', execute)
    linked.link_status(linked.operator_diagnostics, 'robot', _connected)

    answer = operator.call(Trigger, 'estop', timeout=LINK_TIMEOUT)
    assert answer.success and answer.message == 'stopped on the robot'
    missing = operator.call(Trigger, 'home', timeout=LINK_TIMEOUT)   # no home on the robot
    assert not missing.success and 'no home service on the robot' in missing.message

    client = ActionClient(operator.node, Cannulate, 'cannulate')
    operator.wait_until(client.server_is_ready, LINK_TIMEOUT, 'the cannulate server across the link')
    feedback = []
    sent = client.send_goal_async(Cannulate.Goal(target='left_renal'),
                                  feedback_callback=lambda m: feedback.append(m.feedback.phase))
    operator.wait_until(sent.done, LINK_TIMEOUT, 'the goal accepted')
    assert sent.result().accepted
    result = sent.result().get_result_async()
    operator.wait_until(result.done, LINK_TIMEOUT, 'the result')
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    assert result.result().result.time == 1.5
    assert feedback == ['aim', 'turn', 'advance']


def test_a_command_older_than_the_command_timeout_is_dropped_and_counted(linked):
    robot = linked.robot
    commands = robot.collect('tip_velocity', TwistStamped, COMMAND_QOS)
    linked.link_status(linked.robot_diagnostics, 'robot', _connected)
    # the operator's certificate, from another program: the robot takes it as the operator's
    operator_files = linked.site.hosts['operator']
    session = zenoh.open(zenoh_config(LinkSettings(
        'operator', linked.endpoint, str(operator_files.ca), str(operator_files.certificate),
        str(operator_files.key), 'robot', ('operator',))))
    key = f'{COMMAND_KEYS}/tip_velocity'
    try:
        stale = serialize_message(_twist(robot, 'stale'))

        def stale_counted():
            now = robot.node.get_clock().now().nanoseconds
            session.put(key, stale, attachment=envelope(now - int(2 * COMMAND_TIMEOUT * 1e9), 1))
            values = linked.link_status(linked.robot_diagnostics, 'robot', lambda s: True)
            return int(values['commands_stale']) > 0
        wait_until(stale_counted, LINK_TIMEOUT, 'the stale command counted')
        fresh = serialize_message(_twist(robot, 'fresh'))

        def fresh_relayed():
            session.put(key, fresh, attachment=envelope(robot.node.get_clock().now().nanoseconds, 2))
            return commands.messages
        wait_until(fresh_relayed, LINK_TIMEOUT, 'a fresh command relayed')
    finally:
        session.close()
    assert {m.header.frame_id for m in commands.messages} == {'fresh'}


def test_a_lost_operator_stops_the_commands_and_raises_the_error(linked):
    robot = linked.robot
    linked.link_status(linked.robot_diagnostics, 'robot', _connected)
    linked.graph.kill(linked.operator_link)
    values = linked.link_status(linked.robot_diagnostics, 'robot', lambda s: s.level == DiagnosticStatus.ERROR)
    silent = float(values['silent_ms_when_lost']) / 1000
    print(f'\noperator lost after {silent * 1000:.1f} ms without a heartbeat (period '
          f'{HEARTBEAT_PERIOD * 1000:g} ms)')
    # (the rule itself, seen within two periods, is relay's: tests/link/test_relay.py; here a loaded
    # machine may run the check late)
    assert 'commands stopped' in values['message']
    linked.operator_link = linked.start_operator('link_operator-again')
    linked.link_status(linked.robot_diagnostics, 'robot', _connected)
