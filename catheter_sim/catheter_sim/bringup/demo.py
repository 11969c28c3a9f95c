"""The main job: the whole graph on the simulator, steering into every target of a scene.

``make demo`` (or ``catheter_demo`` in the venv) starts, as separate
processes through their entry points, bag_record, sim_node (with the
insertion stage; or, with ``--hardware emulator``, driver_node against
emulated servos), kinematics_node, task_node and an input: by default
scripted_operator, which steers into each target branch of the aortic
scene; or you, on a gamepad or the keyboard. While it runs, one status line is refreshed in place; at the end it
prints a summary table and writes a figure (backbone snapshots, tip path,
targets) and the session as a rosbag2 bag, and exits 0 only when every
target was reached.

The graph runs in its own ROS domain (default 42), so a real handle on this
machine never hears the demo; watch it with ``ROS_DOMAIN_ID=42 rviz2``
(topic ``visualization``, fixed frame ``catheter_base``).
"""

import argparse
import math
import os
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
from catheter_msgs.msg import CatheterState, TaskProgress
from std_srvs.srv import SetBool, Trigger

from catheter_kinematics.model import CatheterModel
from catheter_sim.bringup.observer import PrivateNode
from catheter_common.qos import STATE_QOS
from catheter_kinematics.robot import default as default_robot
from catheter_sim.bringup.processes import ProcessGroup
from catheter_sim.scenes.scene import load_scene

DEFAULT_DOMAIN = 42
EMULATOR_START_TIMEOUT = 30.0  # s for the emulator's link and the driver's services
DEMO_WATCHDOG_TIMEOUT = 0.5    # s, the emulated servos' Bus Watchdog
SNAPSHOT_PERIOD = 2.0  # s between backbone snapshots in the figure


class Observer(PrivateNode):
    """The demo's own node: watches catheter_state and task_progress."""

    def __init__(self, domain_id, graph):
        super().__init__('demo_observer', domain_id, graph)
        self.state = None
        self.progress = None
        self.samples = []  # (monotonic s, q, insertion)
        self.node.create_subscription(CatheterState, 'catheter_state', self._on_state, STATE_QOS)
        self.node.create_subscription(TaskProgress, 'task_progress', self._on_progress, STATE_QOS)

    def _on_state(self, message):
        self.state = message
        if message.mode != CatheterState.MODE_WAITING:
            q = np.array([[s.u, s.v] for s in message.measured]).ravel()
            self.samples.append((time.monotonic(), q, message.insertion_measured))

    def _on_progress(self, message):
        self.progress = message


class StatusLine:
    """One line refreshed in place on a terminal; a line every few seconds into a log."""

    def __init__(self, out):
        self.out = out
        self.interactive = out.isatty()
        self.period = 0.1 if self.interactive else 5.0
        self.last = -math.inf

    def show(self, elapsed, state, progress):
        if elapsed - self.last < self.period:
            return
        self.last = elapsed
        if state is None or state.mode == CatheterState.MODE_WAITING:
            text = 'waiting for catheter_state'
        else:
            bends = ' '.join(f'seg{i + 1} {math.degrees(s.bend_angle):5.1f}deg' for i, s in enumerate(state.measured))
            text = f'{bends}  ins {1000 * state.insertion_measured:6.1f}mm  {state.mode:<6}'
        if progress is not None:
            text += f'  targets {sum(progress.reached)}/{len(progress.targets)}'
        line = f't={elapsed:6.1f}s  {text}'
        self.out.write(f'\r{line}\033[K' if self.interactive else f'{line}\n')
        self.out.flush()

    def close(self):
        if self.interactive:
            self.out.write('\n')


def start_emulated_handle(graph, output, scene):
    """dxl_emulator (four rack servos and the stage's, IDs 1-5) and driver_node on it."""
    link, control = output / 'ttyDXL', output / 'ttyDXL.sock'
    graph.start('dxl_emulator', name='dxl_emulator',
                args=['--ids', '1', '2', '3', '4', '5', '--link', str(link), '--control', str(control)])
    deadline = time.monotonic() + EMULATOR_START_TIMEOUT
    while not (link.exists() and control.exists()):
        graph.check_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f'the emulator made no link {link} within {EMULATOR_START_TIMEOUT:g} s')
        time.sleep(0.05)
    graph.start('driver_node', name='driver_node', params={
        'port': str(link), 'calibration_file': str(output / 'calibration.yaml'),
        'stage_joint': 'insertion', 'stage_id': 5, 'stage_limits': list(scene.insertion_limits),
        # the demo shares its machine (a CI runner, a laptop): a 100 ms stall of a process
        # would trip the default 0.1 s watchdog, a fault that a real handle must stop on
        'watchdog_timeout': DEMO_WATCHDOG_TIMEOUT})


def enable_emulated_handle(observer):
    """What a user does at a real handle: calibrate at the straight pose, then enable."""
    for service_type, name, request in [(Trigger, 'calibrate', None),
                                        (SetBool, 'enable', SetBool.Request(data=True))]:
        response = observer.call(service_type, name, request, timeout=EMULATOR_START_TIMEOUT)
        if not response.success:
            raise AssertionError(f'driver_node {name}: {response.message}')


def start_graph(graph, args, scene, bag, output):
    """Start every process of the demo, the recorder first."""
    graph.start('bag_record', name='bag_record', args=['-o', str(bag)])  # every topic of the contract
    stage = {'insertion_joint': 'insertion', 'insertion_limits': list(scene.insertion_limits)}
    if args.hardware == 'emulator':
        start_emulated_handle(graph, output, scene)
    else:
        graph.start('sim_node', name='sim_node', params=stage)
    graph.start('kinematics_node', name='kinematics_node', params=stage)
    graph.start('task_node', name='task_node', params={'scene': args.scene})
    if args.input == 'replay':
        graph.start('scripted_operator', name='scripted_operator', params={'scene': args.scene})
    elif args.input == 'gamepad':
        graph.start('joystick_node', name='joystick_node',
                    params={'device': args.device, 'insertion_enabled': True})
    else:  # the terminal is the keyboard node's; the status line shares it
        graph.start('keyboard_node', name='keyboard_node', params={'insertion_enabled': True},
                    stdin=sys.stdin)


def save_figure(path, scene, samples, progress):
    """Front and side views: the scene, backbone snapshots and the tip path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    model = CatheterModel(default_robot())
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.5))
    reached = {n for n, r in zip(progress.targets, progress.reached) if r} if progress else set()
    tips = np.array([model.forward_kinematics(q, ins)[-1][:3, 3] for _, q, ins in samples]) if samples else np.zeros((0, 3))
    snapshots, last = [], -math.inf
    for t, q, ins in samples:
        if t - last >= SNAPSHOT_PERIOD:
            snapshots.append((q, ins))
            last = t
    if samples:
        snapshots.append(samples[-1][1:])  # the final pose
    for ax, (h, label) in zip(axes, [(0, 'x'), (1, 'y')]):
        for vessel in scene.vessels:
            for side in (-1, 1):
                ax.plot([vessel.start[h] + side * vessel.radius, vessel.end[h] + side * vessel.radius],
                        [vessel.start[2], vessel.end[2]], color='0.7', lw=1)
        for branch in scene.branches:
            a, b = branch.point(branch.ostium), branch.point(branch.ostium + branch.length)
            colour = ('tab:green' if branch.name in reached else 'tab:red') if branch.target else '0.8'
            ax.plot([a[h], b[h]], [a[2], b[2]], color=colour, lw=6, alpha=0.35, solid_capstyle='round')
            if branch.target:
                ax.annotate(branch.name, (b[h], b[2]), fontsize=8)
        for ring in scene.rings:
            colour = 'tab:green' if ring.name in reached else 'tab:red'
            ax.plot([ring.center[h] - ring.inner_radius, ring.center[h] + ring.inner_radius],
                    [ring.center[2]] * 2, color=colour, lw=3)
            ax.annotate(ring.name, (ring.center[h] + ring.outer_radius, ring.center[2]), fontsize=8)
        for i, (q, ins) in enumerate(snapshots):
            points = model.backbone_points(q, 10, ins)
            shade = 0.25 + 0.75 * (i + 1) / len(snapshots)
            ax.plot([0.0, 0.0], [min(scene.insertion_limits[0], 0.0) - 0.02, ins], color='0.5', lw=1)  # the shaft
            ax.plot(points[:11, h], points[:11, 2], color='tab:blue', alpha=shade, lw=1.5)
            ax.plot(points[10:, h], points[10:, 2], color='tab:orange', alpha=shade, lw=1.5)
        if len(tips):
            ax.plot(tips[:, h], tips[:, 2], color='k', lw=0.8, label='tip path')
        ax.set_xlabel(f'{label} (m)')
        ax.set_ylabel('z (m), along the stage')
        ax.set_aspect('equal')
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        ax.grid(alpha=0.3)
    axes[0].set_title('front view (x-z)')
    axes[1].set_title('side view (y-z)')
    fig.suptitle(f'{scene.name}: {len(reached)}/{len(scene.targets)} targets reached '
                 '(blue: segment 1, orange: segment 2, later snapshots darker)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary_table(progress, scene):
    rows = [f'{"target":<22}{"reached":>9}{"after (s)":>11}']
    reached = dict(zip(progress.targets, zip(progress.reached, progress.reached_after))) if progress else {}
    for name in scene.targets:
        ok, after = reached.get(name, (False, math.nan))
        rows.append(f'{name:<22}{"yes" if ok else "NO":>9}{after if ok else math.nan:>11.1f}')
    return '\n'.join(rows)


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scene', default='aorta', help='aorta (default), rings, or a scene YAML file')
    parser.add_argument('--input', choices=['replay', 'gamepad', 'keyboard'], default='replay',
                        help='replay: the bundled scripted operator (default); gamepad or keyboard: you')
    parser.add_argument('--device', default='/dev/input/js0', help='joystick device for --input gamepad')
    parser.add_argument('--hardware', choices=['sim', 'emulator'], default='sim',
                        help='sim: sim_node stands in for the handle (default); emulator: driver_node '
                             'through dynamixel-sdk against emulated XL330 servos on a pseudo-terminal')
    parser.add_argument('--timeout', type=float, default=None,
                        help='give up after this many seconds (default 150 for replay, none interactive)')
    parser.add_argument('--domain-id', type=int, default=DEFAULT_DOMAIN,
                        help=f'ROS domain of the demo graph (default {DEFAULT_DOMAIN})')
    parser.add_argument('--output-dir', type=Path, default=None,
                        help='where the figure, the bag and the node logs go (default demo_output/<time>)')
    args = parser.parse_args(argv)
    if args.timeout is None:
        args.timeout = 150.0 if args.input == 'replay' else math.inf
    return args


def main(argv=None):
    args = parse_args(argv)
    try:
        scene = load_scene(args.scene)
    except ValueError as exc:
        print(f'--scene: {exc}', file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    output = args.output_dir or Path('demo_output') / datetime.now().strftime('%Y%m%d-%H%M%S')
    output.mkdir(parents=True, exist_ok=True)
    print(f'catheter demo: scene {scene.name}, input {args.input}, handle {args.hardware}, '
          f'ROS domain {args.domain_id}; output in {output}')

    graph = ProcessGroup(args.domain_id, output / 'logs')
    (output / 'logs').mkdir(exist_ok=True)
    observer = None
    status = StatusLine(sys.stdout)
    interrupted = False
    bag = output / 'session_bag'
    try:
        start_graph(graph, args, scene, bag, output)
        if args.input == 'keyboard':
            print('steer with the keyboard in this terminal: see catheter_teleop/README.md')
        observer = Observer(args.domain_id, graph)
        if args.hardware == 'emulator':
            enable_emulated_handle(observer)
        start = time.monotonic()
        while time.monotonic() - start < args.timeout:
            graph.check_alive()
            observer.spin_for(0.05)
            status.show(time.monotonic() - start, observer.state, observer.progress)
            if observer.progress is not None and observer.progress.done:
                observer.spin_for(0.5)  # the last samples for the figure
                break
        status.close()
    except AssertionError as exc:
        status.close()
        print(f'demo failed: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        status.close()
        interrupted = True
    finally:
        if observer is not None:
            observer.close()
        graph.close()

    progress = observer.progress if observer else None
    figure = output / 'session.png'
    save_figure(figure, scene, observer.samples if observer else [], progress)
    print(summary_table(progress, scene))
    print(f'figure: {figure}')
    print(f'bag: {bag} (ros2 bag info / bag_play)')
    print(f'node logs: {output / "logs"}')
    done = progress is not None and progress.done
    print('every target reached' if done else ('interrupted' if interrupted else 'not every target was reached'))
    return 0 if done else 1


if __name__ == '__main__':
    sys.exit(main())
