"""driver_node's parameters -> :class:`catheter_driver.driver_core.DriverSettings`, without ROS.

The parameters arrive in SI units (m, m/s, A, s, us), each already within its
declared range and through its own check (``driver_node.PARAMETERS``); what
this adds is what no single parameter can say (lengths against
``actuator_names``, a stage that collides with a rack) and the conversion
to the servos' raw units (Profile Velocity, Current Limit, Bus Watchdog and
Return Delay Time counts). A bad combination raises a ConfigurationError
that names the parameter.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

from catheter_common.params import ConfigurationError
from catheter_driver import driver_core as core
from catheter_driver.bus import BusConfig, watchdog_counts
from catheter_driver.units import (amps_to_current_counts, pitch_radius,
                                   rack_speed_to_profile_velocity)

#: Profile Velocity(112)'s largest value, counts of 0.229 rev/min
PROFILE_VELOCITY_MAX = 32767


def driver_settings(params) -> core.DriverSettings:
    """The core's settings from driver_node's parameters.

    ``params``: a mapping of parameter name -> value, or an object with them
    as attributes (what ``declare_parameters`` returns). The actuators are
    the racks in ``actuator_names`` order, then the insertion stage when
    ``insertion_joint`` is set.

    Raises
    ------
    ConfigurationError
        Naming the parameter, for ids/directions of another length than
        actuator_names, a stage whose joint or ID is a rack's, or a speed
        beyond what Profile Velocity can hold on that pinion or lead.
    """
    p = params if isinstance(params, Mapping) else vars(params)
    names = list(p['actuator_names'])
    ids, directions = list(p['ids']), list(p['directions'])
    for name, values in (('ids', ids), ('directions', directions)):
        if len(values) != len(names):
            raise ConfigurationError(f"parameter '{name}': {len(values)} values for "
                                     f'{len(names)} actuator_names')
    try:
        rack_radius = pitch_radius(p['pinion_module'], p['pinion_teeth'])
    except ValueError as exc:
        raise ConfigurationError(f"parameter 'pinion_module' / 'pinion_teeth': {exc}") from None
    radii = [rack_radius] * len(ids)          # m of rack per rad of pinion
    travel = [(-p['travel'], p['travel'])] * len(ids)
    speeds = [p['max_speed']] * len(ids)      # m/s, 0 = the servo's Velocity Limit
    speed_names = ['max_speed'] * len(ids)
    joint = p['insertion_joint']
    if joint:
        if joint in names:
            raise ConfigurationError(f"parameter 'insertion_joint': {joint!r} is also an "
                                     'actuator name')
        if p['insertion_id'] in ids:
            raise ConfigurationError(f"parameter 'insertion_id': {p['insertion_id']} is also "
                                     "in 'ids'")
        names.append(joint)
        ids.append(p['insertion_id'])
        directions.append(p['insertion_direction'])
        # a lead screw turns a revolution into insertion_travel_per_rev m: m per rad
        radii.append(p['insertion_travel_per_rev'] / (2.0 * math.pi))
        travel.append(tuple(p['insertion_limits']))
        speeds.append(p['insertion_max_speed'])
        speed_names.append('insertion_max_speed')
    profile_velocity = tuple(rack_speed_to_profile_velocity(v, r) for v, r in zip(speeds, radii))
    for counts, speed, radius, name in zip(profile_velocity, speeds, radii, speed_names):
        if counts > PROFILE_VELOCITY_MAX:   # a tiny pinion or lead
            raise ConfigurationError(
                f"parameter '{name}' = {speed} m/s: {counts} Profile Velocity counts at "
                f'{radius * 1e3:.3g} mm per rad, beyond the register\'s {PROFILE_VELOCITY_MAX}')
    return core.DriverSettings(
        names=names, ids=ids, radius=radii, directions=directions,
        travel=travel, max_step=p['max_goal_step'],
        bus_config=BusConfig(
            operating_mode=core.OPERATING_MODES[p['operating_mode']],
            current_limit=amps_to_current_counts(p['current_limit']),
            return_delay_time=p['return_delay'] // 2,     # 2 us per count
            profile_velocity=profile_velocity,
            bus_watchdog=watchdog_counts(p['watchdog_timeout'])),
        operating_mode=p['operating_mode'],
        calibration_file=os.path.expanduser(p['calibration_file']),
        error_tolerance=p['error_tolerance'], status_period=1.0 / p['status_rate'],
        estop_torque_off=p['estop_action'] == 'torque_off',
        goals_on_command=p['stepping'] == 'event')
