"""catheter_handle: the graph around a real handle, in one command.

It starts, as separate processes through their entry points, driver_node on
a serial port (``--port``, the U2D2; its calibration file, the shared
insertion stage file and, if given, a lab's own driver parameter file),
kinematics_node (with the same stage), the person's input (joystick_node on
``--device``, or keyboard_node on this terminal), catheter_console (unless
``--no-console``) and, with ``--record``, bag_record; it writes every
node's log (and the bag) into an output folder and prints a status line
(the measured bends and insertion, and the driver's words on the handle)
until Ctrl-C or SIGTERM, which stop every node: the driver switches torque
off (``safe_state_on_exit: torque_off``: nobody steers a stopped graph) and
the recorder closes its bag.

It never calibrates or enables the driver: the catheter must be straight,
by hand, before ``calibrate``, and a person decides when torque goes on
(catheter_driver's README, Calibration). It says so at start, with the
service calls; the console's ``enable`` button does the second.

The parts it shares with ``catheter_demo`` (the processes, the domain, the
run and the stop) are :mod:`catheter_bringup.graph`'s.
"""

import argparse
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray

from catheter_common.config_files import INSERTION_STAGE_FILE, config_file
from catheter_common.qos import DIAGNOSTICS_QOS, STATE_QOS
from catheter_harness.observer import PrivateNode
from catheter_msgs.msg import CatheterState
from catheter_bringup.graph import (BAG_DIR, LOG_DIR, Outcome, Process, StatusLine, add_graph_arguments,
                                    console_process, recorder_process, run_graph, take_graph, teleop_process)

OUTPUT_ROOT = 'handle_output'
DRIVER_STATUS = 'driver_node: bus'   # the driver's diagnostic on the handle as a whole
EXIT_SAFE_STATE = 'torque_off'


class HandleObserver(PrivateNode):
    """catheter_handle's own node: catheter_state, and the driver's words on the handle."""

    def __init__(self, domain_id, graph):
        super().__init__('handle_observer', domain_id, graph)
        self.state = None
        self.handle = None   # the driver's bus diagnostic message ('configured, not calibrated: ...')
        self.node.create_subscription(CatheterState, 'catheter_state', self._on_state, STATE_QOS)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics, DIAGNOSTICS_QOS)

    def _on_state(self, message):
        self.state = message

    def _on_diagnostics(self, message):
        for status in message.status:
            if status.name == DRIVER_STATUS:
                self.handle = status.message


def handle_processes(args, output):
    """The processes of the handle's graph, in start order: the recorder first (when asked)."""
    stage_file_args = ['--params-file', str(config_file('catheter_common', INSERTION_STAGE_FILE))]
    processes = [recorder_process(output)] if args.record else []
    # a lab's file first (ids, directions, pinion), then the graph's stage, then this command's own
    driver_files = ['--params-file', str(args.driver_params)] if args.driver_params else []
    driver = {'port': args.port, 'safe_state_on_exit': EXIT_SAFE_STATE}
    if args.calibration_file is not None:
        driver['calibration_file'] = str(args.calibration_file)
    processes.append(Process('driver_node', params=driver, ros_args=[*driver_files, *stage_file_args]))
    processes.append(Process('kinematics_node', ros_args=stage_file_args))
    processes.append(teleop_process(args.input, args.device))
    if args.console:
        processes.append(console_process(args.console_port, token_file=args.console_token_file))
    return processes


def enable_instructions(domain_id):
    """What a person does before the racks move: the driver starts with torque off."""
    ros2 = f'ROS_DOMAIN_ID={domain_id} ros2 service call'
    return ('the driver starts with torque off, and this command never calibrates or enables it:\n'
            '  1. straighten the catheter by hand (both segments straight, the racks at mid travel);\n'
            f'  2. calibrate: {ros2} /calibrate std_srvs/srv/Trigger\n'
            f'  3. enable:    {ros2} /enable std_srvs/srv/SetBool "{{data: true}}"'
            '  (or the console\'s enable button)')


def watch(args, graph):
    """The status line until Ctrl-C or SIGTERM (or a process of the graph ends)."""
    observer = HandleObserver(args.domain_id, graph)
    status = StatusLine(sys.stdout)
    start = time.monotonic()
    try:
        while True:
            graph.check_alive()
            observer.spin_for(0.05)
            status.show(time.monotonic() - start, observer.state, None, handle=observer.handle)
    finally:
        status.close()
        observer.close()


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--port', default='/dev/ttyUSB0',
                        help="the handle's serial port, the U2D2 (default /dev/ttyUSB0)")
    parser.add_argument('--calibration-file', type=Path, default=None,
                        help="the driver's calibration file (default driver_node's, "
                             '~/.ros/catheter_driver/calibration.yaml)')
    parser.add_argument('--driver-params', type=Path, default=None,
                        help="a parameter file of this handle's driver_node (ids, directions, pinion, ...), "
                             'before the shared insertion stage file')
    parser.add_argument('--input', choices=['gamepad', 'keyboard'], default='gamepad',
                        help='gamepad: joystick_node on --device (default); keyboard: keyboard_node on '
                             'this terminal')
    parser.add_argument('--device', default='/dev/input/js0', help='joystick device for --input gamepad')
    parser.add_argument('--record', action='store_true',
                        help='record the session as a rosbag2 bag into the output folder (session_bag/)')
    add_graph_arguments(parser, OUTPUT_ROOT)
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    taken = take_graph(args, OUTPUT_ROOT)
    if taken is None:
        return 2
    domain_lock, output = taken   # the domain stays held until main returns (the lock closes then)
    print(f'catheter handle: port {args.port}, input {args.input}, ROS domain {args.domain_id}; '
          f'output in {output}')
    print(enable_instructions(args.domain_id), flush=True)
    if args.input == 'keyboard':
        print('steer with the keyboard in this terminal: see catheter_teleop/README.md')
    outcome = run_graph(args.domain_id, handle_processes(args, output), output / LOG_DIR,
                        lambda graph: watch(args, graph), 'catheter_handle')
    print(f'node logs: {output / LOG_DIR}')
    if args.record:
        print(f'bag: {output / BAG_DIR} (ros2 bag info / bag_play)')
    return 1 if outcome is Outcome.FAILED else 0


if __name__ == '__main__':
    sys.exit(main())
