"""Whether a catheter_state can be steered or scored on; no rclpy.

The nodes that read kinematics_node's measurements (task_node, navigator_node)
refuse the same states: another number of measured segments than their
model's, or a measurement that is not finite. kinematics_node's waiting
state (no joint_states yet, no measured segments) measures nothing and is no
bad input.
"""

import math

from catheter_common.names import MODE_WAITING


def measures_nothing_yet(message):
    """kinematics_node's MODE_WAITING before the handle's first joint_states, with no measured segments."""
    return message.mode == MODE_WAITING and not message.measured


def measured_state_problem(message, n_segments):
    """Why the measured segments and insertion of ``message`` cannot be used with a model of ``n_segments``
    segments, or None."""
    if len(message.measured) != n_segments:
        return f'{len(message.measured)} measured segments for {n_segments}'
    values = [x for s in message.measured for x in (s.u, s.v)] + [message.insertion_measured]
    if not all(math.isfinite(x) for x in values):
        return f'measured u, v, insertion {values} not finite'
    return None
