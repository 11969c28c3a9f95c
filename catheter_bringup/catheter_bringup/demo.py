"""The main job: the whole graph on the simulator, steering into every target of a scene.

``make demo`` (or ``catheter_demo`` in the venv) starts, as separate
processes through their entry points, bag_record, sim_node (with the
insertion stage and, by default, the MuJoCo physics backend: a physical
catheter against the scene's walls, ``--backend kinematic`` for the rack
simulator alone; or, with ``--hardware emulator``, driver_node against
emulated servos), kinematics_node, task_node and an input: by default
(``--input scripted``) the scripted clinician, scripted_operator, which
steers into each target of the scene in order (on the physics it threads
rings on the tip and asks navigator_node, started unsupervised for it, for
each branch); or you, on a gamepad or the keyboard; and catheter_console, the
operator's console in a browser (its URL printed at start; ``--no-console``
leaves it out, ``--console-port`` moves it, ``--console-token-file`` gives it a
token: the URL printed never holds it). While it runs, one status line
is refreshed in place; at the end it prints a summary table (with the physics: the largest wall force and deepest
penetration on the way to each target) and writes a figure (backbone
snapshots, tip path, targets; with the physics: the lumen's outline, the
physical backbone and the wall contacts) and the session as a rosbag2 bag,
and exits 0 only when every target was reached. With the scripted clinician
the session ends when every target is reached or it has given the rest up
(its ``session`` diagnostic says so): the demo then prints the table, each
target given up and why, and exits 1.

On a scene that allows more than one access (``--access recommended``, the
default) the demo asks the navigator's planner offline which access to take
each target from, prints its word per target, and runs the graph once per
access with that access's targets (:func:`run_by_access`; the grouping and
the exit code are :mod:`catheter_bringup.access_plan`'s), each session's
figure, bag and logs in ``<output>/<access>/``, then one summary over all.

The graph runs in its own ROS domain (default 42, or the next free one; the
first line says which), held for the run (:func:`catheter_bringup.graph.hold_graph_domain`),
so that a test or a handle on this machine never hears the demo; watch it
with ``ROS_DOMAIN_ID=42 rviz2`` (topic ``visualization``, fixed frame ``catheter_base``).

The insertion stage of every node that has one (kinematics_node, and
sim_node or driver_node) comes from catheter_common's shared
``config/insertion_stage.yaml``; the scene's own insertion limits go on top.

The steps of ``main``: :func:`parse_args`; :func:`graph_processes` (what
runs, with which parameters); :func:`run_and_observe` (start, enable a
driver, watch until done: :func:`catheter_bringup.graph.run_graph`);
:func:`summarise` (table, figure, exit code); with a session per access, :func:`run_by_access`.
The figure is :mod:`catheter_bringup.figure`.
"""

import argparse
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path as PathMessage
from std_srvs.srv import SetBool, Trigger

from catheter_common.config_files import INSERTION_STAGE_FILE, config_file
from catheter_common.qos import DIAGNOSTICS_QOS, STATE_QOS
from catheter_harness.observer import PrivateNode
from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default as default_robot
from catheter_msgs.msg import CatheterState, ContactState, TaskProgress
from catheter_navigation.approach import planning_query, recommended
from catheter_navigation.cannulation import CannulationSettings
from catheter_navigation.scene_choice import SceneChoiceError, load_scene_for
from catheter_bringup.access_plan import (RECOMMENDED, demo_exit_code, largest_session, only_targets, plan_line,
                                          sessions_by_access)
from catheter_bringup.figure import save_figure
from catheter_bringup.graph import (BAG_DIR, LOG_DIR, Outcome, Process, StatusLine, add_graph_arguments,
                                    console_process, recorder_process, run_graph, take_graph)

DRIVER_SERVICE_TIMEOUT = 30.0  # s for the driver's services (calibrate, enable) to answer
DEMO_WATCHDOG_TIMEOUT = 0.5    # s, the emulated servos' Bus Watchdog
RACK_IDS = (1, 2, 3, 4)        # driver_node's default ids; the stage's is the stage file's
FIGURE_FILE = 'session.png'
OUTPUT_ROOT = 'demo_output'
BACKENDS = ('mujoco', 'kinematic')  # sim_node's 'backend' parameter
SCRIPTED_TIMEOUT = 150.0            # s: the least a scripted session is given (--timeout's default)
SCRIPTED_TIMEOUT_PER_TARGET = 60.0  # s per target: a physical cannulation takes 20-45 s of wall time, a retry more
INPUTS = ('scripted', 'gamepad', 'keyboard')   # --input ('replay': scripted's old name, for one release)
# s between two recorded backbones or contact_states: the figure draws a snapshot every
# 2 s and the tip path from them; keeping each 100 Hz message would only cost memory.
SAMPLE_PERIOD = 0.1
PHYSICS_STATUS = 'physics'   # sim_node's diagnostic status of the physics ends in it
OPERATOR_SESSION_STATUS = 'scripted_operator: session'   # how the scripted session stands
GOAL_RESULT = 'result '      # its value per cannulate goal: 'result <target>'
GIVEN_UP = 'given up '       # its value per target given up: 'given up <target>', why
REAL_TIME_FACTOR = 'real_time_factor'


def keep_sampled(samples, sample, period=SAMPLE_PERIOD):
    """Add ``sample`` ((monotonic s, ...)) to ``samples``: they stay ``period`` apart, but for the
    last one, which is always the newest (the final pose of a session is in the figure)."""
    if len(samples) >= 2 and samples[-1][0] - samples[-2][0] < period:
        samples[-1] = sample   # the newest so far, too close to the one kept before it
    else:
        samples.append(sample)


class Observer(PrivateNode):
    """The demo's own node: watches catheter_state and task_progress, and the physics:
    backbone, contact_state and the real-time factor of sim_node's diagnostics."""

    def __init__(self, domain_id, graph):
        super().__init__('demo_observer', domain_id, graph)
        self.state = None
        self.progress = None
        self.samples = []    # (monotonic s, q, insertion)
        self.backbones = []  # (monotonic s, (N, 3) m): the physical centreline, SAMPLE_PERIOD apart
        self.contacts = []   # (monotonic s, x m, y m, z m, force N) of each contact, SAMPLE_PERIOD apart
        self.real_time_factor = None
        self.real_time_factors = []  # each one sim_node reported (once per diagnostics period)
        self.operator_done = False   # the scripted operator has reached or given up every target
        self.given_up = ''           # its words on the targets given up ('' when none)
        self.goal_results = {}       # target -> the cannulate goal's result, in words
        self.given_up_why = {}       # target -> why the scripted operator gave it up
        self.session_seen = False    # a scripted session reports: the demo ends when it is done
        self._last_contacts = -math.inf
        self.node.create_subscription(CatheterState, 'catheter_state', self._on_state, STATE_QOS)
        self.node.create_subscription(TaskProgress, 'task_progress', self._on_progress, STATE_QOS)
        self.node.create_subscription(PathMessage, 'backbone', self._on_backbone, STATE_QOS)
        self.node.create_subscription(ContactState, 'contact_state', self._on_contacts, STATE_QOS)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics, DIAGNOSTICS_QOS)

    def _on_state(self, message):
        self.state = message
        if message.mode != CatheterState.MODE_WAITING:
            q = np.array([[s.u, s.v] for s in message.measured]).ravel()
            self.samples.append((time.monotonic(), q, message.insertion_measured))

    def _on_progress(self, message):
        self.progress = message

    def _on_backbone(self, message):
        points = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in message.poses])
        if len(points) >= 2 and np.all(np.isfinite(points)):  # task_node reports a bad one
            keep_sampled(self.backbones, (time.monotonic(), points))

    def _on_contacts(self, message):
        now = time.monotonic()
        if not message.contacts or now - self._last_contacts < SAMPLE_PERIOD:
            return
        self._last_contacts = now
        self.contacts += [(now, c.position.x, c.position.y, c.position.z, c.force) for c in message.contacts]

    def _on_diagnostics(self, message):
        for status in message.status:
            if status.name == OPERATOR_SESSION_STATUS:
                self.session_seen = True
                values = {entry.key: entry.value for entry in status.values}
                self.operator_done = values.get('done') == 'true'
                self.given_up = status.message if values.get('given_up') else ''
                self.goal_results = {key[len(GOAL_RESULT):]: value for key, value in values.items()
                                     if key.startswith(GOAL_RESULT)}
                self.given_up_why = {key[len(GIVEN_UP):]: value for key, value in values.items()
                                     if key.startswith(GIVEN_UP)}
            if status.name.endswith(PHYSICS_STATUS):
                for entry in status.values:
                    if entry.key == REAL_TIME_FACTOR:
                        try:
                            self.real_time_factor = float(entry.value)
                        except ValueError:
                            continue
                        self.real_time_factors.append(self.real_time_factor)


def graph_processes(args, scene, output, targets=()):
    """The processes of the demo's graph, in start order: the recorder first. ``targets``: the target
    branches task_node scores and the scripted clinician steers into (() for every one)."""
    stage_file = config_file('catheter_common', INSERTION_STAGE_FILE)
    stage_file_args = ['--params-file', str(stage_file)]
    # the scene plans within its own insertion limits, so the handle and kinematics keep to them
    scene_stage_parameters = {'insertion_limits': list(scene.insertion_limits)}
    processes = [recorder_process(output)]  # every topic of the contract
    if args.hardware == 'emulator':
        stage_id = yaml.safe_load(stage_file.read_text())['/**']['ros__parameters']['insertion_id']
        processes += emulated_handle(output, [*RACK_IDS, stage_id], scene_stage_parameters, stage_file_args)
    # every node that loads the scene loads it for the same access: all work in its catheter_base
    # recommended names no access of a node: a graph runs on one, the scene's first unless one is chosen
    scene_parameters = {'scene': args.scene, 'access': '' if args.access == RECOMMENDED else args.access}
    if args.hardware != 'emulator':  # the physics builds the scene's walls: sim_node's scene is task_node's
        processes.append(Process('sim_node', params={**scene_stage_parameters, 'backend': args.backend,
                                                     **scene_parameters}, ros_args=stage_file_args))
    processes.append(Process('kinematics_node', params=scene_stage_parameters, ros_args=stage_file_args))
    # a session of one access (--access recommended) scores and steers into its own targets only
    session_parameters = {**scene_parameters, 'targets': ','.join(targets)} if targets else scene_parameters
    processes.append(Process('task_node', params=session_parameters))
    if args.input == 'scripted':
        if uses_navigator(args, scene):
            # the clinician asks the navigator for each branch; unsupervised: nobody holds a deadman here
            processes.append(Process('navigator_node',
                                     params={**scene_parameters, 'require_supervision': False}))
        processes.append(Process('scripted_operator', params=session_parameters))
    elif args.input == 'gamepad':
        processes.append(Process('joystick_node',
                                 params={'device': args.device, 'insertion_enabled': True}))
    else:  # the terminal is the keyboard node's; the status line shares it
        processes.append(Process('keyboard_node', params={'insertion_enabled': True},
                                 stdin=sys.stdin))
    if args.console:   # the operator's page: it acts on a click only, never by itself
        processes.append(console_process(args.console_port, scene_parameters, args.console_token_file))
    return processes


def uses_navigator(args, scene):
    """The scripted clinician enters branches through the cannulate action: the scene has target branches,
    and a tip pose to close on (the physics backend; the emulated handle and the kinematic backend have no
    tip_pose: it steers the kinematic plan there)."""
    return args.hardware == 'sim' and args.backend == 'mujoco' and any(b.target for b in scene.branches)


def emulated_handle(output, ids, scene_stage_parameters, stage_file_args):
    """dxl_emulator (four rack servos and the stage's: ``ids``) and driver_node on it."""
    link, control = output / 'ttyDXL', output / 'ttyDXL.sock'
    return [
        Process('dxl_emulator', args=['--ids', *map(str, ids), '--link', str(link),
                                      '--control', str(control)], ready=(link, control)),
        Process('driver_node', ros_args=stage_file_args, params={
            'port': str(link), 'calibration_file': str(output / 'calibration.yaml'),
            # the demo shares its machine (a CI runner, a laptop): a 100 ms stall of a process
            # would trip the default 0.1 s watchdog, a fault that a real handle must stop on
            'watchdog_timeout': DEMO_WATCHDOG_TIMEOUT, **scene_stage_parameters})]


def enable_emulated_handle(observer):
    """What a user does at a real handle: calibrate at the straight pose, then enable."""
    for service_type, name, request in [(Trigger, 'calibrate', None),
                                        (SetBool, 'enable', SetBool.Request(data=True))]:
        response = observer.call(service_type, name, request, timeout=DRIVER_SERVICE_TIMEOUT)
        if not response.success:
            raise AssertionError(f'driver_node {name}: {response.message}')


def reached_targets(progress):
    """The names of the targets reached, from a TaskProgress (or None)."""
    return {n for n, r in zip(progress.targets, progress.reached) if r} if progress else set()


def summary_table(progress, scene, goal_results=None):
    """The targets, whether and when each was reached; a physical session adds, per target,
    the largest wall force (N) and deepest penetration (mm) on the way to it, and a session
    through the navigator each cannulate goal's result (``goal_results``: target -> words)."""
    physical = progress is not None and progress.physical
    header = f'{"target":<22}{"reached":>9}{"after (s)":>11}'
    rows = [header + (f'{"wall (N)":>10}{"depth (mm)":>12}' if physical else '')
            + ('   cannulate: result, time, path, wall, attempts' if goal_results else '')]
    reached = dict(zip(progress.targets, zip(progress.reached, progress.reached_after))) if progress else {}
    walls = (dict(zip(progress.targets, zip(progress.max_wall_force, progress.max_penetration)))
             if physical else {})
    for name in scene.targets:
        ok, after = reached.get(name, (False, math.nan))
        row = f'{name:<22}{"yes" if ok else "NO":>9}{after if ok else math.nan:>11.1f}'
        if physical:
            force, depth = walls.get(name, (math.nan, math.nan))
            row += f'{force:>10.2f}{1000 * depth:>12.2f}'
        if goal_results:
            row += f'   {goal_results.get(name, "no goal")}'
        rows.append(row)
    return '\n'.join(rows)


OUT_OF_REACH_WORDS = ' is out of reach: '   # navigator_node's OUT_OF_REACH message: '<target> is out of reach: why'
KINEMATIC_PLAN_WORDS = 'the kinematic plan: '


def target_verdict(reached, why='', goal_result=''):
    """One target's line in the demo's summary: entered, or why not (out of reach and the reason,
    behind a graft with no fenestration, or failed and how)."""
    if reached:
        return 'entered'
    if not why:
        if goal_result.startswith('NONE'):
            return 'not counted: the cannulate goal ended in it, the evaluator did not count it'
        return 'not entered (not attempted before the session ended)'
    outcome, _, message = why.partition(': ')
    if outcome == 'OUT_OF_REACH':
        reason = message.split(OUT_OF_REACH_WORDS, 1)[-1]
    elif why.startswith(KINEMATIC_PLAN_WORDS):
        reason = why
    else:
        return f'failed: {why}'
    return reason if 'behind the graft' in reason else f'out of reach: {reason}'


def verdict_lines(progress, scene, given_up_why=None, goal_results=None):
    """Per target, entered or why not (target_verdict), one line each."""
    reached = dict(zip(progress.targets, progress.reached)) if progress else {}
    given_up_why, goal_results = given_up_why or {}, goal_results or {}
    lines = []
    for name in scene.targets:
        words = target_verdict(reached.get(name, False), given_up_why.get(name, ''), goal_results.get(name, ''))
        lines.append(f'{name}: {words}')
    return '\n'.join(lines)


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scene', default='cranial_phantom',
                        help='cranial_phantom (default), aaa, aaa_fevar, rings, or a scene YAML file')
    parser.add_argument('--access', default=RECOMMENDED,
                        help=f"the way the catheter comes in: {RECOMMENDED} (default: on a scene with several "
                             "accesses, each target from the one the navigator's planner recommends, a session "
                             "per access; else the scene's only one), or one of the scene's accesses, e.g. "
                             'aorta for an access from above; every node loads the scene for it')
    parser.add_argument('--input', choices=[*INPUTS, 'replay'], default='scripted',
                        metavar='{' + ','.join(INPUTS) + '}',
                        help='scripted: the bundled scripted clinician (default); gamepad or keyboard: you')
    parser.add_argument('--device', default='/dev/input/js0', help='joystick device for --input gamepad')
    parser.add_argument('--hardware', choices=['sim', 'emulator'], default='sim',
                        help='sim: sim_node stands in for the handle (default); emulator: driver_node '
                             'through dynamixel-sdk against emulated XL330 servos on a pseudo-terminal')
    parser.add_argument('--backend', choices=BACKENDS, default='mujoco',
                        help="sim_node's handle: mujoco, a physical catheter against the scene's walls "
                             "(default); kinematic, the racks alone (the model's shape, no walls). "
                             'Ignored with --hardware emulator')
    parser.add_argument('--timeout', type=float, default=None,
                        help=f'give up a session after this many seconds (default, scripted: '
                             f'{SCRIPTED_TIMEOUT_PER_TARGET:.0f} per target branch, {SCRIPTED_TIMEOUT:.0f} at least; '
                             'none when you steer)')
    add_graph_arguments(parser, OUTPUT_ROOT)
    args = parser.parse_args(argv)
    if args.input == 'replay':   # the old name, for one release: "replay" means bag replay everywhere else
        print("catheter_demo: --input replay is deprecated and will be removed: use --input scripted",
              file=sys.stderr)
        args.input = 'scripted'
    if args.timeout is None and args.input != 'scripted':
        args.timeout = math.inf   # a person steers until done (Ctrl-C)
    return args


@dataclass
class Session:
    """What the demo saw of a run."""

    progress: object      # the last catheter_msgs/TaskProgress, or None
    samples: list         # (monotonic s, q rad, insertion m) from catheter_state
    interrupted: bool     # ended by Ctrl-C
    backbones: list = field(default_factory=list)  # (monotonic s, (N, 3) m) from backbone (physics)
    contacts: list = field(default_factory=list)   # (monotonic s, x, y, z m, force N) from contact_state
    real_time_factors: list = field(default_factory=list)  # the physics' reports, about one a second
    given_up: str = ''    # the scripted operator's words on the targets it gave up
    goal_results: dict = field(default_factory=dict)   # target -> its cannulate goal's result, in words
    given_up_why: dict = field(default_factory=dict)   # target -> why the scripted operator gave it up


def session_timeout(args, scene):
    """s the demo gives a session of ``scene``'s targets: ``--timeout``, or by default (scripted) enough for
    each target branch at about a physical cannulation's wall time on a busy machine (rings are quick)."""
    if args.timeout is not None:
        return args.timeout
    branches = sum(1 for b in scene.branches if b.target)
    return max(SCRIPTED_TIMEOUT, SCRIPTED_TIMEOUT_PER_TARGET * branches)


def observe(observer, graph, status, timeout):
    """Show the status line until the scripted session is done (its last target reached or given
    up), every target is reached (no scripted session), or ``timeout`` s passed."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        graph.check_alive()
        observer.spin_for(0.05)
        status.show(time.monotonic() - start, observer.state, observer.progress, observer.real_time_factor)
        # a scripted session ends with its last goal; a person's, when every target is reached
        reached_all = observer.progress is not None and observer.progress.done and not observer.session_seen
        if reached_all or observer.operator_done:
            observer.spin_for(0.5)  # the last samples for the figure
            break


def run_and_observe(args, processes, output, timeout):
    """Start the graph, enable an emulated handle, watch; always stop every process.

    Returns the Session, or None when the graph failed (a process died, a wait
    timed out): that is printed at once, before the processes are stopped.
    """
    status = StatusLine(sys.stdout)
    observer = None

    def watch(graph):
        nonlocal observer
        if args.input == 'keyboard':
            print('steer with the keyboard in this terminal (the keys are on the console too): '
                  'see catheter_teleop/README.md')
        observer = Observer(args.domain_id, graph)
        try:
            if args.hardware == 'emulator':
                enable_emulated_handle(observer)
            observe(observer, graph, status, timeout)
        finally:
            status.close()
            observer.close()

    outcome = run_graph(args.domain_id, processes, output / LOG_DIR, watch, 'demo')
    if outcome is Outcome.FAILED:
        return None
    interrupted = outcome is Outcome.INTERRUPTED
    if observer is None:
        return Session(None, [], interrupted)
    return Session(observer.progress, observer.samples, interrupted, observer.backbones, observer.contacts,
                   observer.real_time_factors, observer.given_up, observer.goal_results, observer.given_up_why)


def report_session(session, scene, output):
    """A session's figure, table, per-target lines, the physics' real-time factor and where everything
    is."""
    progress = session.progress
    figure = output / FIGURE_FILE
    save_figure(figure, scene, session.samples, reached_targets(progress), session.backbones, session.contacts)
    print(summary_table(progress, scene, session.goal_results))
    print(verdict_lines(progress, scene, session.given_up_why, session.goal_results))
    factors = [f for f in session.real_time_factors if math.isfinite(f)]
    if factors:
        print(f'physics real-time factor: median {np.median(factors):.1f}x, lowest {min(factors):.1f}x '
              f'({len(factors)} reports)')
    print(f'figure: {figure}')
    print(f'bag: {output / BAG_DIR} (ros2 bag info / bag_play)')
    print(f'node logs: {output / LOG_DIR}')
    if session.given_up:
        print(f'scripted operator {session.given_up}')


def summarise(session, scene, output):
    """The figure, the table and where everything is; 0 only when every target was reached."""
    report_session(session, scene, output)
    done = session.progress is not None and session.progress.done
    print('every target reached' if done else ('interrupted' if session.interrupted
                                               else 'not every target was reached'))
    return 0 if done else 1


def recommend_sessions(scene_file):
    """The planner's pick per target of ``scene_file`` (approach.planning_query with the navigator's default
    settings and the robot description's default model, as the nodes load it): (sessions, out_of_reach,
    {target: Plan}); see access_plan.sessions_by_access."""
    best = recommended(planning_query(CatheterModel(default_robot()), scene_file, CannulationSettings()))
    accesses = [a.name for a in load_scene_for(scene_file).accesses]
    return (*sessions_by_access(best, accesses), best)


def describe_access(scene):
    """'access aorta (from above)': the access a Scene is built for, in words."""
    return f'access {scene.access} ({"from above" if scene.access_from_above else "from the groin"})'


def overall_lines(runs, out_of_reach, targets):
    """Per target of the scene (``targets``, in its order), the access it was taken from and entered or why
    not: ``runs`` is [(AccessSession, Session or None: not run)], ``out_of_reach`` {target: why} of those no
    access reaches."""
    lines = []
    for target in targets:
        if target in out_of_reach:
            lines.append(f'{target:<22}{"-":<14}out of reach from every access: {out_of_reach[target]}')
            continue
        run = next(((a, s) for a, s in runs if target in a.targets), None)
        if run is None:   # a ring, or a target of no session
            continue
        access, session = run
        if session is None:
            words = 'not run (the demo stopped before its session)'
        else:
            progress = session.progress
            reached = dict(zip(progress.targets, zip(progress.reached, progress.reached_after))) if progress \
                else {}
            ok, after = reached.get(target, (False, math.nan))
            words = (f'entered after {after:.1f} s' if ok else
                     target_verdict(False, session.given_up_why.get(target, ''),
                                    session.goal_results.get(target, '')))
        lines.append(f'{target:<22}{access.access:<14}{words}')
    return lines


def run_by_access(args, scene_file, output):
    """--access recommended on a scene with several accesses: the planner's line per target, then a session
    per access with its targets (its figure, bag and logs in ``output/<access>``), then one summary over
    all; the demo's exit code (access_plan.demo_exit_code)."""
    began = time.monotonic()
    print("asking the navigator's planner which access to take each target from ...", flush=True)
    sessions, out_of_reach, best = recommend_sessions(scene_file)
    for target, plan in best.items():
        print(f'  {plan_line(target, plan)}')
    if args.input != 'scripted':   # a person steers one session, every target: from the access most need
        session = largest_session(sessions)
        args.access = session.access if session else ''
        scene = load_scene_for(scene_file, args.access)
        print(f'you steer, {describe_access(scene)}: the access the planner recommends for the most targets')
        result = run_and_observe(args, graph_processes(args, scene, output), output, session_timeout(args, scene))
        return 1 if result is None else summarise(result, scene, output)
    runs = [(session, None) for session in sessions]
    reached = set()
    factors = []
    for index, access_session in enumerate(sessions):
        args.access = access_session.access
        scene = only_targets(load_scene_for(scene_file, access_session.access), access_session.targets)
        folder = output / access_session.access
        folder.mkdir(parents=True, exist_ok=True)
        print(f'session {index + 1}/{len(sessions)}: {describe_access(scene)}, targets '
              f'{", ".join(access_session.targets)}; output in {folder}', flush=True)
        started = time.monotonic()
        result = run_and_observe(args, graph_processes(args, scene, folder, access_session.targets), folder,
                                 session_timeout(args, scene))
        if result is None:
            return 1   # the failure is printed
        runs[index] = (access_session, result)
        report_session(result, scene, folder)
        got = reached_targets(result.progress)
        reached |= got
        factors += [f for f in result.real_time_factors if math.isfinite(f)]
        print(f'session {access_session.access}: {len(got & set(access_session.targets))}/'
              f'{len(access_session.targets)} targets in {time.monotonic() - started:.0f} s', flush=True)
        if result.interrupted:
            break
    print(f'summary over every access ({len(sessions)} session{"s" if len(sessions) != 1 else ""}, '
          f'{time.monotonic() - began:.0f} s in all):')
    print('\n'.join(overall_lines(runs, out_of_reach, load_scene_for(scene_file).targets)))
    if factors:
        print(f'physics real-time factor over every session: median {np.median(factors):.1f}x, '
              f'lowest {min(factors):.1f}x ({len(factors)} reports)')
    code = demo_exit_code(sessions, reached, out_of_reach)
    interrupted = any(s is not None and s.interrupted for _, s in runs)
    print('every target reached that an access reaches' if code == 0 else
          'interrupted' if interrupted else
          'not every target was reached' + (f' ({len(out_of_reach)} out of reach from every access)'
                                            if out_of_reach else ''))
    return code


def main(argv=None):
    args = parse_args(argv)
    try:
        scene = load_scene_for(args.scene, '' if args.access == RECOMMENDED else args.access)
    except SceneChoiceError as exc:
        print(f'--{exc.field}: {exc}', file=sys.stderr)
        return 2
    by_access = args.access == RECOMMENDED and len(scene.accesses) > 1
    if args.access == RECOMMENDED and not by_access:
        args.access = ''   # one access (or none): the scene's own, as every node's default
    taken = take_graph(args, OUTPUT_ROOT)
    if taken is None:
        return 2
    domain_lock, output = taken   # the domain stays held until main returns (the lock closes then)
    handle = args.hardware if args.hardware == 'emulator' else f'{args.hardware} ({args.backend})'
    access = (f", access {RECOMMENDED} (each target from the planner's)" if by_access else
              f', {describe_access(scene)}' if scene.access else '')
    print(f'catheter demo: scene {scene.name}{access}, input {args.input}, handle {handle}, '
          f'ROS domain {args.domain_id}; output in {output}')
    if by_access:
        return run_by_access(args, args.scene, output)
    session = run_and_observe(args, graph_processes(args, scene, output), output, session_timeout(args, scene))
    if session is None:
        return 1   # the failure is printed
    return summarise(session, scene, output)


if __name__ == '__main__':
    sys.exit(main())
