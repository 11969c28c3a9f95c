"""Node-graph test harness: real entry points as processes, and a test-side node.

``Graph`` (catheter_harness.processes.ProcessGroup, which the demo uses too)
starts the node executables (the same ones ``ros2 run`` finds) as processes
in the test's own ROS domain, keeps their output in files, and always stops
them: SIGINT first, then SIGKILL after a grace period. ``Probe`` is an rclpy
node in a private context that publishes, collects and calls services,
every wait bounded by a timeout.
"""

import os
import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from catheter_harness.domains import DOMAIN_RANGE, hold_domain
from catheter_harness.observer import PrivateNode
from catheter_harness.processes import NodeProcess, ProcessGroup as Graph  # noqa: F401

# Reliable and volatile matches every reliable publisher, latched or not;
# the deep history keeps every sample a test may want to look at.
COLLECT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


class DomainAllocator:
    """Hands out ROS domain ids no other test run on this machine holds (catheter_harness.domains)."""

    def __init__(self):
        self._next = DOMAIN_RANGE[os.getpid() % len(DOMAIN_RANGE)]

    def acquire(self):
        domain, lock = hold_domain(self._next)
        self._next = DOMAIN_RANGE[(DOMAIN_RANGE.index(domain) + 1) % len(DOMAIN_RANGE)]
        return domain, lock


class Collector:
    """Messages received on one topic, with their arrival times (monotonic s)."""

    def __init__(self, probe, topic):
        self._probe = probe
        self.topic = topic
        self.messages = []
        self.arrivals = []

    def _on_message(self, message):
        self.messages.append(message)
        self.arrivals.append(time.monotonic())

    @property
    def latest(self):
        return self.messages[-1] if self.messages else None

    def clear(self):
        self.messages.clear()
        self.arrivals.clear()

    def wait_for(self, predicate=None, timeout=10.0, what=None):
        """Spin until a message received from now on satisfies ``predicate``.

        Returns that message; raises AssertionError after ``timeout`` s.
        Messages collected before the call are not examined.
        """
        cursor = len(self.messages)

        def check():
            nonlocal cursor
            while cursor < len(self.messages):
                message = self.messages[cursor]
                cursor += 1
                if predicate is None or predicate(message):
                    return message
            return None

        return self._probe.wait_until(check, timeout, what or f'a matching message on {self.topic}')

    def wait_for_count(self, count, timeout=10.0):
        """Spin until at least ``count`` messages have been collected."""
        self._probe.wait_until(lambda: len(self.messages) >= count, timeout,
                               f'{count} messages on {self.topic} (have {len(self.messages)})')
        return self.messages


class Probe(PrivateNode):
    """A test-side rclpy node in a private context."""

    def __init__(self, domain_id, graph=None, name='test_probe'):
        super().__init__(name, domain_id, graph)

    def publisher(self, topic, message_type, qos=None):
        from catheter_common.qos import COMMAND_QOS
        return self.node.create_publisher(message_type, topic, qos or COMMAND_QOS)

    def collect(self, topic, message_type, qos=None):
        collector = Collector(self, topic)
        self.node.create_subscription(message_type, topic, collector._on_message, qos or COLLECT_QOS)
        return collector

    def wait_for_publishers(self, topic, count=1, timeout=15.0):
        self.wait_until(lambda: self.node.count_publishers(topic) >= count, timeout,
                        f'{count} publisher(s) on {topic}')

    def wait_for_subscribers(self, topic, count=1, timeout=15.0):
        self.wait_until(lambda: self.node.count_subscribers(topic) >= count, timeout,
                        f'{count} subscriber(s) on {topic}')

    def client(self, service_type, name):
        return self.node.create_client(service_type, name)

