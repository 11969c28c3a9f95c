"""The ``main()`` of every node: arguments, discovery, executor, shutdown and exit code."""

import argparse
import functools
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from catheter_common.discovery import apply_discovery_default
from catheter_common.params import ConfigurationError


def stamp_now(node):
    """The node clock's time as a message stamp (sim time when use_sim_time)."""
    return node.get_clock().now().to_msg()


def quiet_at_shutdown(callback):
    """For a node's timer callbacks: SIGINT/SIGTERM shut the context down from
    another thread, possibly mid-callback; a publish then raises, and that is
    the end of the process, not an error."""
    @functools.wraps(callback)
    def wrapper(self, *args):
        try:
            return callback(self, *args)
        except Exception:
            if self.context.ok():
                raise
    return wrapper


EXECUTORS = ('single', 'events')
# rclpy 7.1.6's EventsExecutor.spin_once() without a timeout (what rclpy.spin
# and Executor.spin call) busy-loops at a full core and never dispatches a
# callback, nor notices SIGINT; with a timeout it works. So run() spins with one.
SPIN_TIMEOUT = 0.5


def make_executor(kind, context=None):
    """A SingleThreadedExecutor ('single') or rclpy's experimental EventsExecutor ('events')."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor {kind!r}: expected one of {list(EXECUTORS)}')


def run(node_factory, args=None, executor_factory=None, executor='single'):
    """The Jazzy ``main()`` of every node; returns the process exit code.

    ``--domain-id N`` before ``--ros-args`` selects the DDS domain (as
    ROS_DOMAIN_ID does); ``--executor single|events`` overrides the node's
    ``executor`` (each node's is chosen by measurement: README, Performance).
    A ConfigurationError raised while the node is built ends the process
    with exit code 2 and one line naming the parameter.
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
    rclpy.init(args=argv, **init_kwargs)
    node = None
    try:
        node = node_factory()
        spinner = executor_factory() if executor_factory else make_executor(own.executor)
        spinner.add_node(node)
        try:
            while spinner.context.ok():
                spinner.spin_once(timeout_sec=SPIN_TIMEOUT)
        finally:
            spinner.remove_node(node)
    except ConfigurationError as exc:
        name = getattr(node_factory, '__name__', 'node')
        print(f'[{name}] configuration error: {exc}', file=sys.stderr, flush=True)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # SIGINT/SIGTERM shut the context down, possibly in the middle of a
        # callback whose next publish then raises: that is a shutdown too.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
