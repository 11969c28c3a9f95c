"""kinematics_node with tip_feedback: tip_pose, as a process beside sim_node; the test is the tracker.

The operator holds still (zero tip_velocity, the deadman held); the tracker says the tip was
pushed 2 mm, and the closed loop moves the racks to take it back; then the tracker fails (NaN,
then silence): the loop opens with a WARN, and no rack ever steps faster than its speed limit.
"""

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from sensor_msgs.msg import JointState

from catheter_common.qos import STATE_QOS
from catheter_kinematics.robot import default
from tests.kinematics.driving import drive

RATE = 50.0   # Hz, both nodes
PERIOD = 0.025  # s between two tracker samples (40 Hz)
STRAIGHT_TIP = (0.0, 0.0, 0.12)   # m, the default catheter straight, in catheter_base


def _pose(probe, position):
    message = PoseStamped()
    message.header.stamp = probe.node.get_clock().now().to_msg()
    message.header.frame_id = 'catheter_base'
    message.pose.position.x, message.pose.position.y, message.pose.position.z = position
    message.pose.orientation.w = 1.0
    return message


def _still():
    message = TwistStamped()
    message.header.frame_id = 'catheter_base'
    return message


def test_the_closed_loop_takes_a_push_back_and_opens_on_a_bad_or_silent_tracker(graph, probe):
    graph.start('sim_node', params={'rate': RATE})
    graph.start('kinematics_node', params={'rate': RATE, 'tip_feedback': 'tip_pose', 'diagnostics_period': 0.2})
    commands = probe.collect('rack_command', JointState)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    tracker = probe.publisher('tip_pose', PoseStamped, STATE_QOS)
    operator = probe.publisher('tip_velocity', TwistStamped)
    commands.wait_for(timeout=20.0, what='the first rack_command')
    probe.wait_for_subscribers('tip_pose', timeout=20.0)

    def hold_still(seconds, position, level=None, words=None, timeout=5.0):
        """Zero tip_velocity and (unless None) tip_pose at ``position`` for ``seconds``, and on until a
        tip_feedback diagnostic at ``level`` saying ``words`` came in this stretch (at most ``timeout``)."""
        cursor, started = len(diagnostics.messages), time.monotonic()

        def said():
            return level is None or any(s.name.endswith('tip_feedback') and s.level == level and words in s.message
                                        for m in diagnostics.messages[cursor:] for s in m.status)

        while time.monotonic() - started < seconds or not said():
            assert time.monotonic() - started < seconds + timeout, \
                f'no tip_feedback diagnostic saying {words!r}{graph.report()}'
            if position is not None:
                tracker.publish(_pose(probe, position))
            message = _still()
            message.header.stamp = probe.node.get_clock().now().to_msg()
            operator.publish(message)
            probe.spin_for(PERIOD)

    drive(probe, operator, _still, seconds=0.1)   # the deadman press
    hold_still(0.5, STRAIGHT_TIP, DiagnosticStatus.OK, 'closed loop')
    before = np.array(commands.latest.position)
    pushed = (0.002, 0.0, 0.12)   # the tracker: the tip is 2 mm off along +x, and stays there
    hold_still(1.0, pushed)
    moved = np.array(commands.latest.position) - before
    assert np.max(np.abs(moved)) > 1e-6, 'the closed loop did not act on the measured tip'

    hold_still(0.2, (math.nan, 0.0, 0.12), DiagnosticStatus.WARN, 'open loop: tip_pose refused')
    hold_still(0.5, pushed, DiagnosticStatus.OK, 'closed loop')   # consistent again: closed
    hold_still(0.6, None, DiagnosticStatus.WARN, 'stale')          # the tracker falls silent
    output = graph.processes[1].output()
    assert 'open loop' in output

    speed = default().array('max_speed')
    racks = np.array([m.position[:4] for m in commands.messages])
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in commands.messages])
    steps = np.abs(np.diff(racks, axis=0))
    allowed = speed * np.maximum(np.diff(stamps), 1.0 / RATE)[:, None] * 1.01 + 1e-12
    assert np.all(steps <= allowed), 'a rack stepped faster than its speed limit'
