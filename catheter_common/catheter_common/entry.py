"""The ``main()`` of every node: arguments, discovery, executor, shutdown and exit code.

SIGINT and SIGTERM stop a node in order, while the middleware still runs:
the spin loop ends, the node says its last words (``on_exit``, such as a
teleop's zero command), its reliable publishers wait (bounded) until every
matched subscriber acknowledged what they sent, and only then is the node
destroyed and the context shut down. rclpy's own signal handlers shut the
context down first, and a sample still unacknowledged then dies with its
writer, so ``run()`` installs its own.
"""

import argparse
import signal
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from catheter_common.discovery import apply_discovery_default
from catheter_common.params import ConfigurationError


EXECUTORS = ('single', 'events')
# rclpy 7.1.6's EventsExecutor.spin_once() without a timeout (what rclpy.spin
# and Executor.spin call) busy-loops at a full core and never dispatches a
# callback, nor notices SIGINT; with a timeout it works. So run() spins with one,
# short enough that a stop request is seen within it when nothing else wakes the loop.
SPIN_TIMEOUT = 0.1
# s a stopping program waits for its reliable samples to be acknowledged (a
# subscriber that never acknowledges must not keep it from stopping).
EXIT_ACK_TIMEOUT = 1.0


def make_executor(kind, context=None):
    """A SingleThreadedExecutor ('single') or rclpy's experimental EventsExecutor ('events')."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor {kind!r}: expected one of {list(EXECUTORS)}')


def wait_for_acknowledgements(node, timeout):
    """Wait up to ``timeout`` s in all until every matched subscriber of each of
    ``node``'s reliable publishers acknowledged every sample; True if they did."""
    deadline = time.monotonic() + timeout
    acknowledged = True
    for publisher in node.publishers:
        if publisher.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue  # best effort: nothing will ever acknowledge it
        remaining = max(0.0, deadline - time.monotonic())
        acknowledged &= publisher.wait_for_all_acked(Duration(seconds=remaining))
    return acknowledged


def stop_requests():
    """An Event that SIGINT or SIGTERM sets, instead of rclpy's handlers shutting the context."""
    requested = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda _signum, _frame: requested.set())
    return requested


def _say_goodbye(node):
    """The node's last words (``on_exit``, if it has one), then the acknowledgements."""
    if not node.context.ok():
        return  # shut down from elsewhere: nothing can be sent any more
    last_words = getattr(node, 'on_exit', None)
    if last_words is not None:
        last_words()
    if not wait_for_acknowledgements(node, EXIT_ACK_TIMEOUT):
        print(f'[{node.get_name()}] stopping with samples a subscriber did not acknowledge '
              f'within {EXIT_ACK_TIMEOUT:g} s', file=sys.stderr, flush=True)


def run(node_factory, args=None, executor_factory=None, executor='single'):
    """The Jazzy ``main()`` of every node; returns the process exit code.

    ``--domain-id N`` before ``--ros-args`` selects the DDS domain (as
    ROS_DOMAIN_ID does); ``--executor single|events`` overrides the node's
    ``executor`` (each node's is chosen by measurement: docs/performance.md).
    A ConfigurationError raised while the node is built ends the process
    with exit code 2 and one line naming the parameter. A node that sets its
    ``exit_code`` attribute to an int (a player at the end of its bag) ends
    the process with that code; SIGINT and SIGTERM with 0 (see the module
    docstring for the order of a stop).
    """
    argv = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument('--domain-id', type=int, default=None)
    parser.add_argument('--executor', choices=EXECUTORS, default=executor)
    ros_start = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    own, rest = parser.parse_known_args(argv[1:ros_start])
    argv = argv[:1] + rest + argv[ros_start:]

    init_kwargs = {} if own.domain_id is None else {'domain_id': own.domain_id}
    apply_discovery_default()  # before init: the middleware reads the environment then
    stop = stop_requests()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO, **init_kwargs)
    node = None
    try:
        node = node_factory()
        spinner = executor_factory() if executor_factory else make_executor(own.executor)
        spinner.add_node(node)
        try:
            while (spinner.context.ok() and not stop.is_set()
                   and getattr(node, 'exit_code', None) is None):
                spinner.spin_once(timeout_sec=SPIN_TIMEOUT)
        finally:
            spinner.remove_node(node)
        _say_goodbye(node)
        return getattr(node, 'exit_code', None) or 0
    except ConfigurationError as exc:
        name = getattr(node_factory, '__name__', 'node')
        print(f'[{name}] configuration error: {exc}', file=sys.stderr, flush=True)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except Exception:
        # the context shut down from elsewhere, possibly in the middle of a
        # callback whose next publish then raises: that is a shutdown too.
        if rclpy.ok():
            raise
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
