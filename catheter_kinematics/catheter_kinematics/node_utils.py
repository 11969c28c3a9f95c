"""What every node of the stack does the same way: parameters, refusals of bad
input, diagnostics and ``main()``.

This is the one module besides the nodes themselves that imports rclpy; the
logic it wraps lives in modules that do not.
"""

import argparse
import dataclasses
import functools
import os
import sys
from pathlib import Path
import time
from types import SimpleNamespace

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException, ParameterException

from catheter_kinematics.qos import DIAGNOSTICS_QOS


class ConfigurationError(ValueError):
    """A parameter or file that the node cannot work with; names the culprit."""


@dataclasses.dataclass(frozen=True)
class Param:
    """A parameter of a node.

    ``min`` and ``max`` become the descriptor's range, which rclpy enforces
    on start-up overrides and on later ``set_parameters`` calls. ``check`` is
    an optional ``value -> reason or None`` for what a range cannot say
    (array lengths, names); ``read_only`` parameters are read once at start.
    """

    default: object
    description: str
    min: float = None
    max: float = None
    check: object = None
    read_only: bool = True


def declare_parameters(node, specs):
    """Declare ``specs`` (name -> Param) on ``node`` and return their values.

    Raises
    ------
    ConfigurationError
        Naming the parameter, when an override is of the wrong type, out of
        range or fails its check.
    """
    values = {}
    for name, spec in specs.items():
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
        if spec.min is not None or spec.max is not None:
            if isinstance(spec.default, bool) or not isinstance(spec.default, (int, float)):
                raise TypeError(f'{name}: a range needs a numeric default')
            if isinstance(spec.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(spec.min), to_value=int(spec.max), step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
        try:
            parameter = node.declare_parameter(name, spec.default, descriptor)
        except (InvalidParameterValueException, ParameterException, TypeError) as exc:
            raise ConfigurationError(f"parameter '{name}': {_range_text(spec)}: {exc}") from None
        value = parameter.value
        if isinstance(spec.default, float) and isinstance(value, int):
            value = float(value)
        if spec.check is not None:
            reason = spec.check(value)
            if reason:
                raise ConfigurationError(f"parameter '{name}' = {value!r}: {reason}")
        values[name] = value
    return SimpleNamespace(**values)


def _range_text(spec):
    if spec.min is None and spec.max is None:
        return f'expected a {type(spec.default).__name__}'
    return f'expected a {type(spec.default).__name__} in [{spec.min}, {spec.max}]'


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
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            if self.graph is not None:
                self.graph.check_alive()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                report = f'\n{self.graph.report()}' if self.graph is not None else ''
                raise AssertionError(f'timed out after {timeout} s waiting for {what}{report}')
            self.executor.spin_once(timeout_sec=min(0.05, remaining))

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


def stamp_now(node):
    """The node clock's time as a message stamp (sim time when use_sim_time)."""
    return node.get_clock().now().to_msg()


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


LOOPBACK_PROFILE = 'fastdds_loopback_only.xml'
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def loopback_profile():
    """Path of the Fast DDS loopback-only profile: the installed share/ copy, else the source."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidate = Path(get_package_share_directory('catheter_kinematics')) / 'config' / LOOPBACK_PROFILE
            if candidate.is_file():
                return candidate
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1] / 'config' / LOOPBACK_PROFILE


def apply_discovery_default(environ=os.environ):
    """Discovery on this machine only unless the user opted in to more (DESIGN.md, safety rules).

    ROS_AUTOMATIC_DISCOVERY_RANGE unset means LOCALHOST. LOCALHOST without ROS_STATIC_PEERS
    and without a profile of the user's also gets, for Fast DDS, the loopback-only profile:
    Fast DDS's LOCALHOST alone still answers a host elsewhere that names this one in its
    ROS_STATIC_PEERS. Returns what it set (name -> value).
    """
    chosen = {}
    if not environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        chosen['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    local = (environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'LOCALHOST') == 'LOCALHOST'
    if (local and not environ.get('ROS_STATIC_PEERS')
            and not any(environ.get(name) for name in PROFILE_VARIABLES)
            and environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') == 'rmw_fastrtps_cpp'):
        profile = loopback_profile()
        if profile.is_file():
            chosen['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    environ.update(chosen)
    return chosen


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
