"""Parameters declared with descriptors and ranges, and the checks nodes share.

A bad value stops the node at start with a ConfigurationError that names the
parameter (``entry.run`` turns it into exit code 2).
"""

import dataclasses
from types import SimpleNamespace

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException, ParameterException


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


# -- checks (value -> reason or None) shared by several nodes -----------------

def distinct_names(names):
    """Actuator names: at least one, none empty, none twice."""
    if not names:
        return 'needs at least one actuator name'
    if len(set(names)) != len(names) or not all(names):
        return 'names must be non-empty and distinct'
    return None


def distinct(values):
    """A list of ids or names: at least one, none twice."""
    if not values:
        return 'needs at least one entry'
    if len(set(values)) != len(values):
        return 'entries must be distinct'
    return None


def interval(limits):
    """``[lower, upper]`` with lower < upper."""
    if len(limits) != 2 or not limits[0] < limits[1]:
        return 'expected [lower, upper] with lower < upper'
    return None


def choice(*options):
    """A check that the value is one of ``options``."""
    return lambda value: None if value in options else f'expected one of {list(options)}'
