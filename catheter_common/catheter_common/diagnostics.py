"""Diagnostics of a node on ``diagnostics``, and visible refusals of bad input."""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from catheter_common.qos import DIAGNOSTICS_QOS


class Diagnostics:
    """Publishes ``diagnostic_msgs/DiagnosticArray`` on ``diagnostics`` for a node."""

    def __init__(self, node):
        self._node = node
        self._publisher = node.create_publisher(DiagnosticArray, 'diagnostics', DIAGNOSTICS_QOS)

    def publish(self, statuses):
        """Publish ``DiagnosticStatus`` messages, stamped from the node's clock."""
        message = DiagnosticArray()
        message.header.stamp = self._node.get_clock().now().to_msg()
        message.status = list(statuses)
        self._publisher.publish(message)

    def status(self, name, level, message, values=()):
        """Build a status named ``<node>: <name>`` with key/value pairs."""
        return DiagnosticStatus(
            level=level, name=f'{self._node.get_name()}: {name}', message=message,
            hardware_id=self._node.get_fully_qualified_name(),
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values])


class BadInputReporter:
    """Refuses bad messages on one input visibly, without flooding the log.

    Each refusal is counted; the log line and the WARN diagnostic are
    rate-limited to one per ``period`` seconds (of wall time: a replayed
    clock must not silence or flood it).
    """

    def __init__(self, node, input_name, diagnostics, period=1.0):
        self._node = node
        self._input = input_name
        self._diagnostics = diagnostics
        self._period = period
        self._last_report = -float('inf')
        self.refused = 0
        self.last_reason = ''

    def refuse(self, reason):
        self.refused += 1
        self.last_reason = reason
        now = time.monotonic()
        if now - self._last_report < self._period:
            return
        self._last_report = now
        self._node.get_logger().warning(
            f'refused {self._input} (holding the last safe state; {self.refused} refused so far): {reason}')
        self._diagnostics.publish([self.diagnostic_status()])

    def diagnostic_status(self):
        level = DiagnosticStatus.WARN if self.refused else DiagnosticStatus.OK
        message = f'refused: {self.last_reason}' if self.refused else 'no bad input'
        return self._diagnostics.status(f'input {self._input}', level, message,
                                        [('refused', self.refused), ('last_reason', self.last_reason)])
