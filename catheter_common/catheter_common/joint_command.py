"""Validation of named joint vectors (rack_command, joint_states) without rclpy.

A ``sensor_msgs/JointState`` names its entries; a receiver must never guess
what a short, reordered or NaN-filled vector meant. This module turns the
message's ``name`` and ``position`` arrays into a vector in the receiver's
own actuator order, or refuses the whole message with a reason a person can
act on.
"""

import math

import numpy as np

#: m a commanded joint may lie beyond its travel and still be taken (clipped to it): the
#: float rounding of a command at the limit. Further is out of range: refused (docs/design.md, safety rules).
TRAVEL_ROUNDING = 1e-6


class BadCommand(ValueError):
    """A joint vector that must not be used; the message says why."""


def check_travel(names, positions, lower, upper):
    """Raise BadCommand naming every joint beyond its [lower, upper] (m); NaN: not commanded."""
    beyond = [f'{n} {p:.6g} m not in [{lo:g}, {hi:g}] m'
              for n, p, lo, hi in zip(names, positions, lower, upper)
              if p < lo - TRAVEL_ROUNDING or p > hi + TRAVEL_ROUNDING]
    if beyond:
        raise BadCommand('beyond the travel: ' + ', '.join(beyond))


def parse_joint_positions(names, positions, expected_names, *, allow_subset=False, ignore_unknown=False):
    """Return ``positions`` reordered to ``expected_names`` as a float array.

    Parameters
    ----------
    names, positions : sequence
        The message's ``name`` and ``position`` arrays.
    expected_names : sequence of str
        The receiver's actuators, in the order of the returned array.
    allow_subset : bool
        Accept a message that names only some of ``expected_names``; the
        missing entries are NaN in the result (an optional axis).
    ignore_unknown : bool
        Skip names that are not in ``expected_names``, as a consumer of
        ``joint_states`` should (it may carry other joints, such as the
        insertion stage); a command must not, so the default refuses them.

    Raises
    ------
    BadCommand
        On a length mismatch, duplicate, unknown or missing names, or a
        non-finite value.
    """
    names = list(names)
    positions = list(positions)
    expected = list(expected_names)
    if len(names) != len(positions):
        raise BadCommand(f'{len(names)} names but {len(positions)} positions')
    if len(set(names)) != len(names):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        raise BadCommand(f'duplicate names {duplicates}')
    unknown = [n for n in names if n not in expected]
    if unknown and not ignore_unknown:
        raise BadCommand(f'unknown names {unknown}; expected {expected}')
    missing = [n for n in expected if n not in names]
    if missing and not allow_subset:
        raise BadCommand(f'missing names {missing}')
    result = np.full(len(expected), np.nan)
    for name, value in zip(names, positions):
        if name not in expected:
            continue
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise BadCommand(f'{name}: {value!r} is not a number') from None
        if not math.isfinite(value):
            raise BadCommand(f'{name}: {value} is not finite')
        result[expected.index(name)] = value
    return result
