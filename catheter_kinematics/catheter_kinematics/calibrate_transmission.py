"""calibrate_transmission: fit transmission_gains, backlash and bend_carryover from a tracker.

    ros2 run catheter_kinematics calibrate_transmission --output handle.yaml
    ros2 run catheter_kinematics calibrate_transmission --from-bag BAG --params-file kinematics.yaml \\
        --output handle.yaml

Live (the default), on a running graph (driver_node or sim_node, kinematics_node and a
``tip_pose`` source, geometry_msgs/PoseStamped in catheter_base): it reads kinematics_node's
robot description from its parameters, then drives a seeded sweep of configurations inside
``--extent`` of the bend limits through kinematics_node's bend mode (``bend_velocity``: every
limit holds, and kinematics_node stays the one writer of ``rack_command``), holding each for
``--hold`` s, and ends straight. From a bag (``--from-bag``), it reads ``rack_command`` and
``tip_pose`` of a recorded sweep (this tool's, or any with still holds) and the description
from ``--params-file`` (as kinematics_node was started; the defaults without one).

Either way it fits the transmission (``calibration.py``), prints the held-out tip error before
and after, and writes ``--output`` (a kinematics_node parameter file to pass after
kinematics.yaml). Exit code 2, saying why and writing nothing: no tip_pose, too few or too
noisy holds, a fit that does not beat the present parameters.

Two passes: the transmission is not linear over the whole range (near straight, within about
0.2 mm of rack, both tendons of a pair are taut and a rack bends about 1.6 times as far per mm
as beyond), and a sweep inside the uncalibrated limits covers only the small physical bends
(with tendons that stretch, about a fifth of the command). So run it once, restart
kinematics_node with its file, and run it again with ``--keep-backlash``: the second sweep,
inside the calibrated limits, covers the whole range and refits the gains and carryover from
the first pass's values; the play, which the first pass saw best, is kept.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import JointState

from catheter_common.arming import Press
from catheter_common.entry import run
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_common.stamps import stamp_seconds
from catheter_kinematics import calibration
from catheter_kinematics.model import CatheterModel, pose_from_quaternion
from catheter_kinematics.robot import from_dict
from catheter_kinematics.robot_parameters import ROBOT_PARAMETERS
from catheter_msgs.msg import BendVelocity, CatheterState

PERIOD = 0.02            # s between two bend_velocity commands
HOLD_MARGIN = 0.5        # s a hold lasts beyond --settle, at least


def parse_options(argv):
    parser = argparse.ArgumentParser(prog='calibrate_transmission', description=__doc__.split('\n\n')[0])
    parser.add_argument('--output', type=Path, help='the kinematics_node parameter file to write')
    parser.add_argument('--from-bag', type=Path, help='fit a recorded sweep instead of driving one')
    parser.add_argument('--params-file', type=Path, action='append', default=[],
                        help='--from-bag: the parameter files kinematics_node ran with, in order')
    parser.add_argument('--count', type=int, default=40, help='configurations of the sweep (40)')
    parser.add_argument('--hold', type=float, default=1.2, help='s of each hold (1.2)')
    parser.add_argument('--settle', type=float, default=0.6, help='s of a hold before the tip counts (0.6)')
    parser.add_argument('--extent', type=float, default=0.9, help='share of the bend limits swept (0.9)')
    parser.add_argument('--rate', type=float, default=0.3, help='largest bend rate of the sweep, rad/s (0.3)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the sweep (0)')
    parser.add_argument('--keep-backlash', action='store_true',
                        help="keep kinematics_node's backlash, fit the gains and carryover only (the second pass)")
    parser.add_argument('--held-out', type=float, default=0.25, help='share of holds kept out of the fit')
    parser.add_argument('--max-noise', type=float, default=1.0,
                        help="largest median spread of tip_pose within a hold, mm (1.0)")
    parser.add_argument('--timeout', type=float, default=20.0,
                        help="s to wait for kinematics_node's parameters and the first tip_pose (20)")
    parser.add_argument('--kinematics-node', default='kinematics_node', help="kinematics_node's name")
    parser.add_argument('--domain-id', type=int, help='ROS domain, as ROS_DOMAIN_ID')
    options = parser.parse_args(argv)
    problems = [(options.count >= 8, '--count: at least 8 configurations'),
                (options.settle > 0 and options.hold >= options.settle + HOLD_MARGIN,
                 f'--hold must be at least --settle + {HOLD_MARGIN:g} s (the tip is averaged after --settle, '
                 f'over at least {calibration.AVERAGED:g} s, and the hold must survive a tick of timing)'),
                (0 < options.extent <= 1, '--extent: in (0, 1]'),
                (0 < options.rate <= 5, '--rate: in (0, 5] rad/s'),
                (0 < options.held_out < 1, '--held-out: in (0, 1)')]
    for ok, problem in problems:
        if not ok:
            parser.error(problem)
    return options


def report(result, out=sys.stdout):
    b, a = result.before, result.after
    print(f'{result.fit_samples + result.held_out_samples} holds: {result.fit_samples} fitted, '
          f'{result.held_out_samples} held out; tracker spread within a hold {result.noise * 1e3:.3f} mm', file=out)
    print('held-out tip error   position max / RMS mm   heading max / RMS deg', file=out)
    for name, e in (('before', b), ('after', a)):
        print(f'  {name:7s}            {e.position_max * 1e3:7.2f} / {e.position_rms * 1e3:6.2f}'
              f'          {math.degrees(e.heading_max):6.2f} / {math.degrees(e.heading_rms):5.2f}', file=out)
    v = result.values
    print(f"transmission_gains {[round(float(g), 4) for g in v['transmission_gains']]}; "
          f"backlash {[round(float(x) * 1e3, 3) for x in v['backlash']]} mm "
          f"(fitted: {['yes' if f else 'no, kept' for f in result.backlash_fitted]}); "
          f"bend_carryover {[round(float(c), 4) for c in v['bend_carryover']]}; "
          f"pretension_stretch {round(float(v['pretension_stretch'][0]) * 1e3, 3)} mm", file=out)


def finish(robot_values, recorded, options, source):
    """Fit, print and write; the exit code."""
    try:
        robot = from_dict(robot_values)
        result = calibration.calibrate(robot, recorded, held_out=options.held_out,
                                       max_noise=options.max_noise * 1e-3, fit_backlash=not options.keep_backlash)
    except (calibration.CalibrationRefused, ValueError) as exc:
        print(f'calibrate_transmission: no calibration: {exc}', file=sys.stderr, flush=True)
        return 2
    report(result)
    if options.output is not None:
        options.output.write_text(calibration.parameter_file(result, source=source))
        print(f'wrote {options.output}: pass it after kinematics.yaml', flush=True)
    return 0


# -- from a bag ---------------------------------------------------------------

def robot_from_files(files):
    """The description in kinematics_node's parameter files (later files win), defaults elsewhere."""
    values = {}
    for path in files:
        content = yaml.safe_load(Path(path).read_text()) or {}
        for section in content.values():
            parameters = (section or {}).get('ros__parameters', {}) if isinstance(section, dict) else {}
            values.update({k: v for k, v in parameters.items() if k in ROBOT_PARAMETERS})
    return values


def recording_from_bag(path, robot_values):
    """(rack times, racks, pose times, poses) of a bag's rack_command and tip_pose (header stamps, s)."""
    from rclpy.serialization import deserialize_message

    from catheter_bags.bag_format import bag_info, read_messages

    names = list(robot_values.get('actuator_names', ROBOT_PARAMETERS['actuator_names'].default))
    rack_times, racks, pose_times, poses = [], [], [], []
    wanted = [t for t in bag_info(path).topics if t.split('/')[-1] in ('rack_command', 'tip_pose')]
    for message in read_messages(path, topics=wanted):
        if message.topic.endswith('rack_command'):
            decoded = deserialize_message(message.payload, JointState)
            row = _rack_row(decoded, names)
            if row is not None:
                rack_times.append(stamp_seconds(decoded.header.stamp))
                racks.append(row)
        else:
            decoded = deserialize_message(message.payload, PoseStamped)
            pose = _pose_matrix(decoded)
            if pose is not None:
                pose_times.append(stamp_seconds(decoded.header.stamp))
                poses.append(pose)
    return rack_times, racks, pose_times, poses


def _rack_row(message, names):
    """The racks in actuator order, then the stage if one more joint is named; None if a rack is missing."""
    positions = dict(zip(message.name, message.position))
    if not all(n in positions for n in names):
        return None
    extra = [n for n in message.name if n not in names]
    return [positions[n] for n in names] + ([positions[extra[0]]] if len(extra) == 1 else [])


def _pose_matrix(message):
    p, o = message.pose.position, message.pose.orientation
    try:
        return pose_from_quaternion((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
    except ValueError:
        return None   # not finite, or no rotation: a tracker's dropout


# -- live ---------------------------------------------------------------------

class CalibrateTransmissionNode(Node):
    """Drives the sweep through kinematics_node's bend mode and records rack_command and tip_pose.

    A timer steps one phase at a time: parameters, the first tip_pose, a
    deadman press (zeros until catheter_state shows one in force:
    ``catheter_common.arming.Press``), then the sweep (``calibration.Sweep``:
    per target a move and a hold, at the end back to straight), pressing
    again if kinematics_node stops following.
    ``exit_code`` ends the process (``catheter_common.entry.run``).
    """

    def __init__(self, options):
        super().__init__('calibrate_transmission')
        self.options = options
        self.exit_code = None
        self.robot_values = None
        self.model = None
        self.rack_times, self.racks, self.pose_times, self.poses = [], [], [], []
        self.state = None
        self.press = None          # with kinematics_node's command_timeout, once read
        self.command = self.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self.create_subscription(JointState, 'rack_command', self._on_rack_command, COMMAND_QOS)
        self.create_subscription(PoseStamped, 'tip_pose', self._on_tip_pose, STATE_QOS)
        self.create_subscription(CatheterState, 'catheter_state', self._on_state, STATE_QOS)
        self.parameters = self.create_client(GetParameters, f'{options.kinematics_node}/get_parameters')
        self.pending = None
        self.started = self._now()
        self.phase, self.phase_started = 'parameters', self.started
        self.sweep = None
        self.timer = self.create_timer(PERIOD, self._tick)

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_rack_command(self, message):
        if self.robot_values is not None:
            row = _rack_row(message, self.robot_values['actuator_names'])
            if row is not None:
                self.rack_times.append(stamp_seconds(message.header.stamp))
                self.racks.append(row)

    def _on_tip_pose(self, message):
        pose = _pose_matrix(message)
        if pose is not None:
            self.pose_times.append(stamp_seconds(message.header.stamp))
            self.poses.append(pose)

    def _on_state(self, message):
        self.state = message

    def _fail(self, why):
        self.get_logger().error(f'no calibration: {why}')
        self.exit_code = 2

    def _send(self, rates=None):
        rates = np.zeros(self.model.n_dof) if rates is None else rates
        message = BendVelocity(u_rate=[float(x) for x in rates[0::2]], v_rate=[float(x) for x in rates[1::2]],
                               insertion_rate=0.0)
        message.header.stamp = self.get_clock().now().to_msg()
        self.command.publish(message)

    def _enter(self, phase):
        self.phase, self.phase_started = phase, self._now()

    def _commanded(self):
        if self.state is None or len(self.state.commanded) != self.model.n_segments:
            return None
        return np.array([[s.u, s.v] for s in self.state.commanded]).ravel()

    def _tick(self):
        if self.exit_code is not None:
            return
        now = self._now()
        waited = now - self.phase_started
        getattr(self, f'_phase_{self.phase}')(now, waited)

    def _phase_parameters(self, now, waited):
        if self.pending is None and self.parameters.service_is_ready():
            names = list(ROBOT_PARAMETERS) + ['command_timeout', 'max_bend_rate']
            self.pending = (names, self.parameters.call_async(GetParameters.Request(names=names)))
        if self.pending is not None and self.pending[1].done():
            names, future = self.pending
            values = dict(zip(names, (parameter_value_to_python(v) for v in future.result().values)))
            self.press = Press(float(values.pop('command_timeout')))
            self.max_rate = min(self.options.rate, 0.9 * float(values.pop('max_bend_rate')))
            self.robot_values = {k: list(v) for k, v in values.items()}   # every robot field is a list
            self.model = CatheterModel(from_dict(self.robot_values))
            self.sweep = calibration.Sweep(
                calibration.sweep_targets(self.model, self.options.count, self.options.extent, self.options.seed),
                self.max_rate, self.options.hold)
            self.get_logger().info(f'{self.options.kinematics_node}: {self.model.n_segments} segments, '
                                   f'{len(self.robot_values["actuator_names"])} racks; waiting for tip_pose')
            self._enter('tip')
        elif waited > self.options.timeout:
            self._fail(f"no answer from {self.options.kinematics_node}'s parameters within "
                       f'{self.options.timeout:g} s: is kinematics_node running?')

    def _phase_tip(self, now, waited):
        if self.poses and self._commanded() is not None:
            self.get_logger().info(f'tip_pose arrives; sweeping {self.options.count} configurations '
                                   f'({self.options.extent:g} of the bend limits, {self.options.hold:g} s holds)')
            self._press()
        elif waited > self.options.timeout:
            self._fail(f'no tip_pose within {self.options.timeout:g} s: start the tracker (or sim_node '
                       'with backend mujoco)' if not self.poses else 'no catheter_state from kinematics_node')

    def _press(self):
        self.press.start()
        self._enter('press')

    def _phase_press(self, now, waited):
        """Zeros until one is in force: a catheter_state a command timeout later, in a following mode."""
        if not self.press.zero_due(self.state, now):
            self._enter('sweep')
        elif waited > self.options.timeout:
            mode = self.state.mode if self.state else None
            self._fail(f'kinematics_node does not follow bend_velocity (mode {mode})')
        else:
            self._send()

    def _phase_sweep(self, now, waited):
        q = self._commanded()
        if q is None:   # kinematics_node restarted or lost its feedback: press again (bounded by --timeout)
            self._press()
            return
        if self.press.zero_due(self.state, now):
            # kinematics_node timed out (a stall) and waits for a fresh press
            self.get_logger().info(self.press.note or 'pressing again')
            self._enter('press')
            self._send()
            return
        rates = self.sweep.rates(q, now)
        if rates is None:
            self._send()
            self.exit_code = self._fit()
        else:
            self._send(rates)

    def _fit(self):
        recorded = calibration.holds(self.rack_times, self.racks, self.pose_times, self.poses,
                                     len(self.robot_values['actuator_names']), settle=self.options.settle)
        return finish(self.robot_values, recorded, self.options, f'a live sweep of {self.options.count} configurations')


def main(args=None):
    argv = list(sys.argv if args is None else args)
    ros_start = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    options = parse_options(argv[1:ros_start])
    if options.from_bag is not None:
        robot_values = robot_from_files(options.params_file)
        try:
            recording = recording_from_bag(options.from_bag, robot_values)
        except Exception as exc:  # no bag (BagError), or a payload that is no such message
            print(f'calibrate_transmission: cannot read {options.from_bag}: {exc}', file=sys.stderr)
            return 2
        n = len(robot_values.get('actuator_names', ROBOT_PARAMETERS['actuator_names'].default))
        recorded = calibration.holds(*recording, n, settle=options.settle)
        if not recording[2]:
            print(f'calibrate_transmission: no calibration: no tip_pose in {options.from_bag}', file=sys.stderr)
            return 2
        return finish(robot_values, recorded, options, f'{options.from_bag.name}')
    ros = argv[:1] + (['--domain-id', str(options.domain_id)] if options.domain_id is not None else []) \
        + argv[ros_start:]

    def CalibrateTransmission():  # noqa: N802 - named for run()'s error line
        return CalibrateTransmissionNode(options)

    return run(CalibrateTransmission, ros)


if __name__ == '__main__':
    raise SystemExit(main())
