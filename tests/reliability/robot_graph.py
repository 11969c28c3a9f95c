"""The graph of the reliability tests: servo emulator + driver_node + kinematics_node on the
robot's side, joystick_node reading a fake pad on the operator's side, and the arithmetic
of a hold (when the racks last moved).

The numbers are chosen to make motion easy to see on a loaded machine: a fast bend rate
(0.5 rad/s: about 0.4 mm/s, 50 ticks/s of rack_1) and 50 Hz everywhere.
"""

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus

from catheter_driver.calibration import Calibration, save_calibration

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
IDS = [1, 2, 3, 4]
ZERO_TICKS = 2048
METRES_PER_TICK = 2 * np.pi * 0.005 / 4096  # 5 mm pitch radius: 7.7 um
DEADMAN, LX = 4, 0                           # xbox mapping: LB; left stick x drives segment 1's u
AXIS_FULL = 32767
TRIGGERS_AT_REST = {2: -AXIS_FULL, 5: -AXIS_FULL}
COMMAND_TIMEOUT = 0.2                        # s, kinematics_node
FOLLOWING_WINDOW = 0.0002                    # m, kinematics_node's default
HOLD_BOUND = 1.5                             # s beyond a timeout that still counts as holding
# s, Bus Watchdog: long enough that a driver starved on a loaded 2-core machine does not trip it
WATCHDOG_TIMEOUT = 1.0

KINEMATICS = {'rate': 50.0, 'command_timeout': COMMAND_TIMEOUT, 'diagnostics_period': 0.2}


def joystick_params(device):
    return {'rate': 50.0, 'device': str(device), 'initial_mode': 'bend',
            'initial_speed_step': 2, 'max_bend_rate': 0.5}


def wait_teleop_ready(diagnostics, node='joystick_node', timeout=30.0):
    """Until ``node`` has its pad, sees kinematics_node's bend_velocity subscription itself and
    has its catheter_state (``diagnostics``: a probe's collector). The probe seeing both nodes is
    not enough: discovery is per pair, and a press waits for catheter_state to show it taken."""
    def ready(message):
        for s in message.status:
            values = {kv.key: kv.value for kv in s.values}
            if (s.name == f'{node}: pad' and s.level == DiagnosticStatus.OK
                    and values.get('bend_velocity_subscribers', '0') != '0'
                    and values.get('catheter_state', 'none') != 'none'):
                return True
        return False
    diagnostics.wait_for(ready, timeout=timeout, what=f'{node} with its pad, heard on bend_velocity, '
                                                      'with catheter_state')


def write_calibration(path):
    """The straight pose at ZERO_TICKS for every servo, as the calibrate service writes it."""
    save_calibration(str(path), Calibration({n: ZERO_TICKS for n in NAMES}, dict(zip(NAMES, IDS)),
                                            'current_based_position'))


def driver_params(link, calibration_file, **overrides):
    params = {'port': link, 'calibration_file': str(calibration_file), 'directions': [1, 1, 1, 1],
              'control_rate': 50.0, 'watchdog_timeout': WATCHDOG_TIMEOUT, 'diagnostics_rate': 5.0,
              'max_speed': 0.01, 'enable_on_start': True}
    params.update(overrides)
    return params


def start_robot(graph, tmp_path, prefix=(), env=None, driver_overrides=None):
    """Emulator and driver_node (calibrated, enabled at start); returns (driver, link, control)."""
    link, control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
    graph.start('dxl_emulator', args=['--link', link, '--control', control,
                                      '--positions', *[str(ZERO_TICKS)] * len(IDS)],
                name='dxl_emulator', prefix=prefix, ready=(link, control))
    calibration = tmp_path / 'calibration.yaml'
    write_calibration(calibration)
    driver = graph.start('driver_node', params=driver_params(link, calibration, **(driver_overrides or {})),
                         name='driver_node', prefix=prefix, env=env)
    return driver, link, control


def last_motion(times, samples, since, tolerance):
    """Time of the last sample after ``since`` that differs from its predecessor by > ``tolerance``.

    ``since`` itself when nothing moved after it. ``samples``: arrays, one per time.
    """
    last = since
    for k in range(1, len(samples)):
        if times[k] > since and np.max(np.abs(np.asarray(samples[k]) - np.asarray(samples[k - 1]))) > tolerance:
            last = times[k]
    return last


def largest_step(samples):
    """Largest change of any joint between two consecutive samples."""
    if len(samples) < 2:
        return 0.0
    values = np.asarray(samples, dtype=float)
    return float(np.max(np.abs(np.diff(values, axis=0))))
