"""An rclpy node in a context of its own, for programs that watch or drive a graph.

The demo's observer, the benches and the tests' probe use it; a node of the graph never does.
"""

import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from catheter_harness.waiting import wait_until


class PrivateNode:
    """An rclpy node in a context of its own, spun by the caller.

    For programs that watch or drive a graph from the outside (the demo,
    the tests' probe) without touching the process-wide default context.
    """

    def __init__(self, name, domain_id=None, graph=None):
        self.graph = graph   # a ProcessGroup whose processes the waits watch, or None
        self.context = Context()
        rclpy.init(context=self.context, **({} if domain_id is None else {'domain_id': domain_id}))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds):
        """Handle callbacks for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, deadline - time.monotonic())))

    def wait_until(self, condition, timeout, what):
        """Spin until ``condition()`` is truthy and return its value.

        Raises AssertionError naming ``what`` after ``timeout`` seconds, or
        at once when a process of ``graph`` ended unexpectedly.
        """
        return wait_until(condition, timeout, what, between=self._spin_watching,
                          detail=None if self.graph is None else self.graph.report)

    def _spin_watching(self, seconds):
        if self.graph is not None:
            self.graph.check_alive()
        self.executor.spin_once(timeout_sec=seconds)

    def call(self, service_type, name, request=None, timeout=10.0):
        """Call a service and return its response, waiting at most ``timeout`` s each
        for the service and for the answer."""
        client = self.node.create_client(service_type, name)
        try:
            self.wait_until(client.service_is_ready, timeout, f'service {name}')
            future = client.call_async(request if request is not None else service_type.Request())
            self.wait_until(future.done, timeout, f'a response from {name}')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
