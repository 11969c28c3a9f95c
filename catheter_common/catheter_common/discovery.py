"""The discovery default of every entry point: this machine only, unless the user opts in.

Must run before ``rclpy.init``: the middleware reads the environment then.
"""

import os

from catheter_common.config_files import LOOPBACK_PROFILE, config_file

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def loopback_profile():
    """Path of the Fast DDS loopback-only profile that the default loads."""
    return config_file('catheter_common', LOOPBACK_PROFILE)


def apply_discovery_default(environ=os.environ):
    """Discovery on this machine only unless the user opted in to more.

    ROS_AUTOMATIC_DISCOVERY_RANGE unset means LOCALHOST. LOCALHOST without ROS_STATIC_PEERS
    and without a profile of the user's is, for Fast DDS, the loopback-only profile with
    the range SYSTEM_DEFAULT (the profile decides):
    - rmw_fastrtps's LOCALHOST keeps the profile's transports but adds UDP on every interface
      (which answers a host elsewhere that names this one in its ROS_STATIC_PEERS) and
      shared memory, whose ``publish()`` waits while it opens the port of a peer that just
      started or died: driver_node's joint_states publish stalled 0.33 s at a kinematics_node
      restart and 2 s after a SIGKILL, long enough to trip the servos' Bus Watchdog.
    Returns what it set (name -> value).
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
            chosen['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    environ.update(chosen)
    return chosen
