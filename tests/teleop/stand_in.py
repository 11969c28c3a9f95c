"""A stand-in for kinematics_node's catheter_state in the teleop's process tests.

The teleop moves only once catheter_state shows a zero of its press in force
(catheter_common.arming). This probe-side kinematics_node follows from the first
command the test's collectors received on: before that it holds, after it it is in
bend mode, every ``period`` s while the probe spins, stamped now. So a press moves
once a zero reached the test, a command timeout after the press.
"""

from catheter_common.qos import STATE_QOS
from catheter_msgs.msg import CatheterState, SegmentState


class KinematicsStandIn:

    def __init__(self, probe, *collectors, period=0.02):
        self._probe = probe
        self._collectors = collectors
        self._following = False
        self._publisher = probe.publisher('catheter_state', CatheterState, STATE_QOS)
        probe.node.create_timer(period, self._publish)

    def _publish(self):
        self._following = self._following or any(c.messages for c in self._collectors)
        # two measured segments, as kinematics_node's: a node of the test's graph (navigator_node) steps on them
        message = CatheterState(measured=[SegmentState(), SegmentState()])
        message.header.stamp = self._probe.node.get_clock().now().to_msg()
        message.mode = CatheterState.MODE_BEND if self._following else CatheterState.MODE_HOLD
        self._publisher.publish(message)
