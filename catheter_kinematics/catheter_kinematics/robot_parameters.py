"""The robot description as ROS parameters, shared by every node that needs the model.

kinematics_node, task_node, scripted_operator and navigator_node declare
the same parameters (sim_node too, with its physics backend, but for its own
``actuator_names`` and ``backlash``), so one parameter file (``/**:``)
configures them all alike.
"""

from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_kinematics import robot as robot_description
from catheter_kinematics.model import CatheterModel

_ROBOT = robot_description.DEFAULTS
ROBOT_PARAMETERS = {
    'segment_lengths': Param(_ROBOT['segment_lengths'], 'Arc length of each segment, base to tip, m.'),
    'segment_offsets': Param(_ROBOT['segment_offsets'],
                             'Rotation about z of each segment from the previous tip frame, rad.'),
    'pitch_radii': Param(_ROBOT['pitch_radii'], 'Tendon distance from the backbone per segment, m.'),
    'bend_limits': Param(_ROBOT['bend_limits'], 'Largest bend angle per segment, rad.'),
    'bend_carryover': Param([_ROBOT['bend_carryover']] * len(_ROBOT['segment_lengths']),
                            "Share of the distal segments' bend each segment takes on (0 = ideal)."),
    'actuator_names': Param(_ROBOT['actuator_names'], 'Rack names, as in rack_command/joint_states.'),
    'actuator_segments': Param(_ROBOT['actuator_segments'],
                               'Segment (1-based) where each actuator\'s tendons end.'),
    'actuator_angles': Param(_ROBOT['actuator_angles'],
                             'Angle of each pair\'s first tendon in its segment\'s frame, rad.'),
    'actuator_directions': Param(_ROBOT['actuator_directions'],
                                 '+1: a positive rack pulls the first tendon; -1: the second.'),
    'transmission_gains': Param(_ROBOT['transmission_gains'],
                                "Share of a rack's displacement that bends its segment (1 = ideal)."),
    'backlash': Param(_ROBOT['backlash'], 'Dead band per pair, m of rack travel (0 = none).'),
    'pretension_stretch': Param([_ROBOT['pretension_stretch']] * len(_ROBOT['actuator_names']),
                                "Stretch of each pair's tendons under their pretension, m of rack travel "
                                '(0 = none): within it of straight both pull.'),
    'rack_travel': Param(_ROBOT['rack_travel'], 'Half travel per rack, m.'),
    'rack_speed_limit': Param(_ROBOT['rack_speed_limit'], 'Speed limit per rack, m/s.'),
}


def declare_robot_model(node):
    """Declare ROBOT_PARAMETERS on ``node`` and build its CatheterModel.

    Raises ConfigurationError naming the field of a bad description.
    """
    values = declare_parameters(node, ROBOT_PARAMETERS)
    try:
        return CatheterModel(robot_description.from_dict(vars(values)))
    except ValueError as exc:
        raise ConfigurationError(f'robot description: parameter {exc}') from None
