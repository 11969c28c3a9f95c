"""catheter_console: the operator's console in a browser, a node of the graph.

Serves a page on ``http://127.0.0.1:8080/`` (``--host``, ``--port``; a
non-loopback host needs a token, ``token_file`` or ``--token``, and TLS:
``tls_certificate``, ``tls_key``, ``tls_ca``, then it serves HTTPS and wss) that shows, live at ``rate`` Hz over
a websocket, the vessel map with the catheter in it (front and side
projections as a biplane C-arm shows them, and a 3D view), the wall-force
gauge, task progress, the teleop's and the handle's state, every node's
diagnostics, the keyboard's key map, the navigation goal and the planning
query (navigator_node's ``plan_cannulation``: per target and access, in
reach or not, the way in, the predicted force and time, the recommended
access); and offers controls that act on a click only: ``estop``,
``enable``, ``clear_fault``, ``home``, a ``cannulate`` goal per target,
``cancel_goal`` and ``replan``. The one call it makes by itself is the
planning query's, which moves nothing: once each time the service appears.

It subscribes (state topics with STATE_QOS, so a late console has the
current state at once) ``catheter_state``, ``backbone``, ``tip_pose``,
``contact_state``, ``task_progress``, ``diagnostics`` (DIAGNOSTICS_QOS)
and the ``cannulate`` action's feedback and status topics; it calls the
services and the action (through
:class:`~catheter_navigation.cannulate_client.CannulateClient`)
asynchronously, never blocking its executor. The
logic is in modules without rclpy: :mod:`catheter_console.state` (messages
to the snapshot), :mod:`catheter_console.views` (the scene, projections,
colours), :mod:`catheter_console.controls` (what a click may ask) and
:mod:`catheter_console.access` (token, Host and Origin checks); the web
server is :mod:`catheter_console.server`.
"""

import argparse
import os
import queue
import sys
from pathlib import Path

from action_msgs.msg import GoalStatusArray
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMessage
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import ACTION_FEEDBACK_QOS, ACTION_STATUS_QOS, DIAGNOSTICS_QOS, STATE_QOS
from catheter_common.sampling import Sampler
from catheter_console import controls
from catheter_console.access import AccessError, check_configuration, check_token, read_token_file, tls_context
from catheter_console.server import ConsoleServer
from catheter_console.state import ConsoleState, PlanningView
from catheter_console.views import colours, scene_shapes, views
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.action import Cannulate
from catheter_msgs.msg import CatheterState, ContactState, TaskProgress
from catheter_msgs.srv import PlanCannulation
from catheter_navigation.cannulate_client import CannulateClient
from catheter_navigation.vessel_map import load_scene
from catheter_teleop.keyboard import HELP as KEYBOARD_HELP

THREE_ENV = 'CATHETER_CONSOLE_THREE'   # a three.js package folder, instead of share/catheter_console/three
VIEW_ASPECT = 4 / 3                    # width / height of the page's projections
SAMPLED_DEPTH = 20                     # contact_state samples kept between two ticks (100 Hz / 20 Hz = 5)
PLANNER_WATCH_PERIOD = 0.5             # s between looks for navigator_node's plan_cannulation service


def _name(value):
    return None if value else 'must not be empty'


PARAMETERS = {
    'host': Param('127.0.0.1', 'Address to serve on (also --host); any but a loopback address needs a token.',
                  check=_name),
    'port': Param(8080, 'TCP port of the page (also --port); 0: any free port (the log says which).',
                  min=0, max=65535),
    'token_file': Param('', 'File (mode 0600) whose first line is the secret every request must carry '
                        "(?token=, then a cookie; also --token-file); '' (and no --token): none, on loopback only."),
    'tls_certificate': Param('', "PEM certificate to serve HTTPS and wss with (its chain after it); '': HTTP, "
                             'on loopback only.'),
    'tls_key': Param('', "PEM private key of tls_certificate, unencrypted, mode 0600."),
    'tls_ca': Param('', 'PEM certificate of the site CA that signed tls_certificate (the chain is checked at start).'),
    'rate': Param(20.0, 'Snapshots sent to the page per second, Hz.', min=1.0, max=60.0),
    'scene': Param('cranial_phantom', "The vessel map drawn: a bundled scene's name (cranial_phantom, aaa, aaa_fevar, rings) or a scene YAML file; "
                   "task_node's and navigator_node's.", check=_name),
    'access': Param('', "The way the catheter comes in: one of the scene's accesses ('' = its first), as the "
                    "other nodes'; the scene is in that access's catheter_base, drawn with the patient upright."),
    'force_threshold': Param(1.0, "Wall force of the gauge's line and of the colour scale's red, N "
                             "(the navigator's default max_wall_force).", min=0.01, max=100.0),
    'points_per_segment': Param(10, "Points per segment of the model's shape (without a physical backbone).",
                                min=1, max=100),
    'stale_after': Param(1.0, 'A backbone, tip_pose or contact_state older than this no longer shows, s.',
                         min=0.05, max=60.0),
    'estop_service': Param('estop', 'std_srvs/Trigger of the handle: the estop button.', check=_name),
    'enable_service': Param('enable', 'std_srvs/SetBool of the handle: the enable button (true).', check=_name),
    'clear_fault_service': Param('clear_fault', 'std_srvs/Trigger of the handle: the clear_fault button.',
                                 check=_name),
    'home_service': Param('home', "std_srvs/Trigger of kinematics_node: the home button.", check=_name),
    'cannulate_action': Param('cannulate', "navigator_node's action: a target's button sends a goal.",
                              check=_name),
    'plan_service': Param('plan_cannulation', "navigator_node's planning query (catheter_msgs/srv/PlanCannulation): "
                          'asked once it appears, and on the replan button.', check=_name),
    'goal_timeout': Param(0.0, "Timeout of a cannulate goal the console sends, s (0: the navigator's default).",
                          min=0.0, max=3600.0),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
}



def three_dir():
    """The three.js package folder that ``make setup`` fetched (or CATHETER_CONSOLE_THREE names), or None."""
    candidates = [os.environ.get(THREE_ENV)]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(str(Path(get_package_share_directory('catheter_console')) / 'three'))
    except (ImportError, LookupError, ValueError):
        pass
    for candidate in candidates:
        if candidate and (Path(candidate) / 'build' / 'three.module.js').is_file():
            return Path(candidate)
    return None


class ConsoleNode(Node):
    """``token``: the secret from ``--token`` (never a parameter: see catheter_console.access)."""

    def __init__(self, parameter_overrides=(), token='', **kwargs):
        super().__init__('catheter_console', parameter_overrides=list(parameter_overrides), **kwargs)
        # rclpy has no public view of the overrides; a token given as one would be published on
        # /parameter_events the moment it were declared, so it is refused before anything is
        if 'token' in self._parameter_overrides:
            raise ConfigurationError("parameter 'token': the token is no parameter any more (rclpy publishes "
                                     "every parameter's value on /parameter_events): give token_file, a file "
                                     'of mode 0600, or --token')
        self.params = p = declare_parameters(self, PARAMETERS)
        try:
            self.token, self.token_source = self._token(token, p.token_file)
            ssl_context = tls_context(p.tls_certificate, p.tls_key, p.tls_ca)
            check_configuration(p.host, self.token, tls=ssl_context is not None)
        except AccessError as exc:
            raise ConfigurationError(str(exc)) from None
        try:
            self.scene = load_scene(p.scene, p.access or None)
        except (ValueError, OSError) as exc:
            field = 'access' if p.access and str(exc).startswith('access:') else 'scene'
            raise ConfigurationError(f"parameter '{field}': {exc}") from None
        model = declare_robot_model(self)
        self.three = three_dir()
        if self.three is None:
            raise ConfigurationError(
                f"three.js is not installed (share/catheter_console/three, or ${THREE_ENV}): "
                'make setup fetches it; see catheter_console/README.md')
        self.targets = [b.name for b in self.scene.branches if b.target]
        self.state = ConsoleState(model, p.force_threshold, p.points_per_segment, p.stale_after)
        self.diagnostics = Diagnostics(self)
        self.page_input = BadInputReporter(self, 'websocket', self.diagnostics)
        self.refusals = BadInputReporter(self, 'http', self.diagnostics)
        self.inbox = queue.SimpleQueue()      # (kind, text) from the server's thread
        self.seq = 0

        # The state topics come at the handle's rate (100 Hz) and the page shows them at 20 Hz: they
        # are sampled at each tick (catheter_common.sampling), the newest of catheter_state, backbone
        # and tip_pose (depth 1: the middleware drops the older ones) and every contact_state (so the
        # gauge's largest force on an approach misses none). Woken 400 times a second instead, the
        # executor alone cost more CPU than everything else the console does.
        self.sampler = Sampler(self)
        every = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLED_DEPTH,
                           reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.newest = [(self.sampler.subscribe(CatheterState, 'catheter_state', STATE_QOS),
                        lambda m, now: self.state.on_catheter_state(m)),
                       (self.sampler.subscribe(PathMessage, 'backbone', STATE_QOS), self.state.on_backbone),
                       (self.sampler.subscribe(PoseStamped, 'tip_pose', STATE_QOS), self.state.on_tip_pose)]
        self.contacts = self.sampler.subscribe(ContactState, 'contact_state', every)
        self.create_subscription(TaskProgress, 'task_progress', self.state.on_progress, STATE_QOS)
        self.create_subscription(DiagnosticArray, 'diagnostics', lambda m: self.state.on_diagnostics(m, self.now()),
                                 DIAGNOSTICS_QOS)
        action = p.cannulate_action
        self.create_subscription(Cannulate.Impl.FeedbackMessage, f'{action}/_action/feedback',
                                 self.state.on_goal_feedback, ACTION_FEEDBACK_QOS)
        self.create_subscription(GoalStatusArray, f'{action}/_action/status', self.state.on_goal_status,
                                 ACTION_STATUS_QOS)
        self.control_clients = {controls.ESTOP: self.create_client(Trigger, p.estop_service),
                                controls.ENABLE: self.create_client(SetBool, p.enable_service),
                                controls.CLEAR_FAULT: self.create_client(Trigger, p.clear_fault_service),
                                controls.HOME: self.create_client(Trigger, p.home_service)}
        self.cannulate = CannulateClient(self, action)
        self.planning = PlanningView(p.plan_service)
        self.plan_client = self.create_client(PlanCannulation, p.plan_service)
        self.planner_up = False       # the service was there at the last look
        self.plan_call = None         # the Future of the call in flight: only its answer counts
        self.planning_sent = None     # the PlanningView.version the page has
        # the server's thread wakes the executor at once: a click's e-stop waits for no timer
        self.wake = self.create_guard_condition(self.on_inbox)

        shapes = scene_shapes(self.scene)
        scene = {'type': 'scene', 'scene': shapes, 'targets': self.targets,
                 'views': views(shapes['bounds'], VIEW_ASPECT, shapes['axes']), 'aspect': VIEW_ASPECT,
                 'keymap': KEYBOARD_HELP.strip('\n'), 'threshold': p.force_threshold, 'colours': colours(),
                 'controls': [controls.button_id(c) for c in controls.CONTROLS if c != controls.CANNULATE]
                 + [controls.button_id(controls.CANNULATE, t) for t in self.targets]}
        self.server = ConsoleServer(p.host, p.port, self.token, scene, self.three,
                                    on_message=lambda text: self._post('message', text),
                                    on_refused=lambda reason: self._post('refused', reason),
                                    ssl_context=ssl_context)
        try:
            self.server.start()
        except OSError as exc:
            self.sampler.destroy()
            raise ConfigurationError(f"parameter 'port' = {p.port} on host {p.host!r}: {exc}") from None
        self.create_timer(1.0 / p.rate, self.on_tick)
        self.create_timer(p.diagnostics_period, self.publish_diagnostics)
        self.create_timer(PLANNER_WATCH_PERIOD, self.watch_planner)
        self._send_planning()
        # the URL as one line of its own: the demo and the tests read it from the log; never the token
        self.get_logger().info(f'console at {self.server.url()} ({self.token_source})')

    @staticmethod
    def _token(given, token_file):
        """(the token or '', where it is in words) from ``--token`` or ``token_file`` (one of them)."""
        if given and token_file:
            raise AccessError("parameter 'token_file': give the token once, in token_file or --token, not both")
        if token_file:
            return read_token_file(token_file), f'its token: the first line of {token_file}; add ?token=<it> once'
        check_token(given)
        if given:
            return given, 'its token: as given by --token; add ?token=<it> once'
        return '', 'no token: this machine only'

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _sample(self):
        """Take what the sampled subscriptions hold: the newest of each, every contact_state."""
        now = self.now()
        for sampled, handler in self.newest:
            newest = sampled.newest()
            if newest is not None:
                handler(newest, now)
        for contacts in self.contacts.each():
            self.state.on_contacts(contacts, now)

    # -- the page's messages (server thread -> executor) --------------------------------

    def _post(self, kind, text):
        self.inbox.put((kind, text))
        self.wake.trigger()

    def on_inbox(self):
        while True:
            try:
                kind, text = self.inbox.get_nowait()
            except queue.Empty:
                return
            if kind == 'refused':
                self.refusals.refuse(text)
                continue
            try:
                control = controls.parse_control(text, self.targets)
            except controls.ControlError as exc:
                self.state.refused += 1
                self.page_input.refuse(str(exc))
                continue
            self.act(control)

    def act(self, control):
        """One click: a service call or a goal, asynchronous; its answer shows on the page."""
        name = control.name
        if name == controls.CANNULATE:
            return self.send_goal(control.target)
        if name == controls.CANCEL_GOAL:
            return self.cancel_goal()
        if name == controls.REPLAN:
            return self.replan()
        client = self.control_clients[name]
        if not client.service_is_ready():
            self.answer(name, False, f'service {client.srv_name} is not available; nothing was called')
            return
        self.get_logger().info(f'{name}: calling {client.srv_name} (a click on the console)')
        request = SetBool.Request(data=True) if name == controls.ENABLE else Trigger.Request()
        client.call_async(request).add_done_callback(lambda future: self._on_service_answer(name, future))

    def _on_service_answer(self, name, future):
        try:
            response = future.result()
        except Exception as exc:  # noqa: BLE001 (the transport failed: report, never crash)
            return self.answer(name, False, f'failed: {exc}')
        self.answer(name, response.success, response.message)

    def answer(self, name, ok, message):
        self.state.on_control_answer(name, ok, message, self.now())
        if not ok:
            self.get_logger().warning(f'{name}: {message}')
        self.on_tick()   # at once, not at the next tick

    def send_goal(self, target):
        if not self.cannulate.server_ready:
            return self.answer(controls.CANNULATE, False, f'{target}: no {self.params.cannulate_action} '
                               'action server (navigator_node); nothing was sent')
        self.get_logger().info(f'cannulate: sending a goal for {target} (a click on the console)')
        goal_id = self.cannulate.send(
            target, timeout=self.params.goal_timeout,
            on_accepted=lambda: self.answer(controls.CANNULATE, True, f'{target}: goal accepted'),
            on_result=self._on_result)
        self.state.on_goal_sent(goal_id, target)

    def _on_result(self, ended):
        if ended.accepted:
            self.state.on_goal_result(ended.goal_id, int(ended.outcome), ended.message)
        self.answer(controls.CANNULATE, ended.succeeded,
                    f'{ended.target}: ' + ('reached' if ended.succeeded else ended.message))

    def cancel_goal(self):
        if not self.cannulate.cancel(on_done=lambda accepted: self.answer(
                controls.CANCEL_GOAL, True, 'cancel requested')):
            self.answer(controls.CANCEL_GOAL, False, 'no goal of this console to cancel')

    # -- the planning query --------------------------------------------------------------

    def watch_planner(self):
        """Ask the planning query each time its service appears; say so when it is gone."""
        up = self.plan_client.service_is_ready()
        if up and not self.planner_up:
            self.ask_planner('the service appeared')
        elif not up:
            self.plan_call = None   # a call to a server that went away is never answered
            self.planning.absent()
        self.planner_up = up
        self._send_planning()

    def ask_planner(self, why):
        self.get_logger().info(f'planning: calling {self.plan_client.srv_name} ({why})')
        self.planning.asked()
        call = self.plan_call = self.plan_client.call_async(PlanCannulation.Request())
        call.add_done_callback(lambda future: self._on_planning_answer(future))
        self._send_planning()

    def _on_planning_answer(self, future):
        if future is not self.plan_call:
            return   # an older call's, after a re-plan or a server gone
        self.plan_call = None
        try:
            self.planning.answered(future.result())
        except Exception as exc:  # noqa: BLE001 (the transport failed: report, never crash)
            self.planning.failed(f'{self.plan_client.srv_name} failed: {exc}')
        self._send_planning()

    def replan(self):
        if not self.plan_client.service_is_ready():
            return self.answer(controls.REPLAN, False, f'service {self.plan_client.srv_name} is not available; '
                                                       'nothing was called')
        self.ask_planner('a click on the console')
        self.answer(controls.REPLAN, True, f'asked {self.plan_client.srv_name} again')

    def _send_planning(self):
        if self.planning_sent != self.planning.version:
            self.planning_sent = self.planning.version
            self.server.latch(self.planning.json())

    # -- timers ----------------------------------------------------------------------

    def on_tick(self):
        self._sample()
        self.seq += 1
        self.server.publish(self.state.snapshot(self.now(), self.seq))

    def publish_diagnostics(self):
        self.diagnostics.publish([
            self.diagnostics.status('server', DiagnosticStatus.OK, f'serving {self.server.url()}', [
                ('clients', len(self.server.clients)), ('snapshots_sent', self.server.sent),
                ('requests_refused', self.server.refused), ('rate', self.params.rate)]),
            self.page_input.diagnostic_status(), self.refusals.diagnostic_status()])

    def destroy_node(self):
        self.server.stop()
        self.sampler.destroy()
        super().destroy_node()


def parse_cli(argv):
    """``--host``, ``--port``, ``--token-file`` and ``--token`` before ``--ros-args``: (parameter
    overrides, the token or '', the rest for run()). The token is kept out of the parameters."""
    ros_start = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    parser = argparse.ArgumentParser(prog='catheter_console', description=__doc__.splitlines()[0])
    parser.add_argument('--host', help='address to serve on (default 127.0.0.1)')
    parser.add_argument('--port', type=int, help='TCP port (default 8080; 0: any free port)')
    parser.add_argument('--token-file', help='file (mode 0600) whose first line is the secret every request '
                        'must carry (needed off loopback)')
    parser.add_argument('--token', default='', help='the secret itself (every user of this machine sees a '
                        'command line: prefer --token-file)')
    own, rest = parser.parse_known_args(argv[1:ros_start])
    overrides = [Parameter(name, value=value) for name, value in
                 (('host', own.host), ('port', own.port), ('token_file', own.token_file)) if value is not None]
    return overrides, own.token, argv[:1] + rest + argv[ros_start:]


def main(args=None):
    overrides, token, argv = parse_cli(list(sys.argv if args is None else args))

    def factory():
        return ConsoleNode(overrides, token=token)
    factory.__name__ = 'catheter_console'
    return run(factory, argv)


if __name__ == '__main__':
    raise SystemExit(main())
