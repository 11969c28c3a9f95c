"""navigator_node: the ``cannulate`` action (catheter_msgs/action/Cannulate), closed on the measured tip.

A thin adapter around :class:`~catheter_navigation.cannulation.Cannulator`:
it takes goals as nav2's simple action server does (a new goal preempts the
running one, which ends aborted; a cancel is accepted while a goal is
active and ends it CANCELED), feeds the logic ``catheter_state`` (measured
bends and stage) and ``tip_pose`` (the physics' tip, or a tracker remapped
there) at ``rate``, publishes the rates as ``BendVelocity`` and the goal's
feedback, and ends every goal by holding the catheter still (one zero
command). Nothing moves while no goal is active.

Supervision (``require_supervision``, default true): the commands go to
``navigation/bend_velocity``, which only the operator's teleop relays to
kinematics_node while the operator holds the deadman and the handover
button (its ``supervision`` topic says AUTONOMY); while it does not, the
goal pauses; when the operator moves the sticks or keys (OPERATOR) the goal
ends OPERATOR_TOOK_OVER. Without supervision (the demo) the commands go to
``bend_velocity`` directly, said in a WARN at start.

Bad input never moves the catheter: a tip pose that is not finite, not a
unit quaternion or a jump faster than ``max_tip_speed`` is refused (a
rate-limited WARN and diagnostic) and the last good one holds, and so is a
catheter_state with another number of measured segments than the model's or
a measurement that is not finite; a tip pose older than ``tip_pose_timeout`` pauses the goal; none within
``tip_pose_wait`` of the goal ends it NO_TIP_POSE.

The ``plan_cannulation`` service (catheter_msgs/srv/PlanCannulation) answers
the planning query: every target of the map from every access the file
allows, reachable or not, by which way in, at what predicted force and time,
the recommended access marked (:mod:`catheter_navigation.reach_verdicts`).
It moves nothing. The plans are computed once, on the first call, in a
process of their own at the lowest CPU priority (seconds on an aneurysm
map: in a thread they would hold this process' GIL that long), so that the
control timer never waits for them; later calls answer from them at once.
"""

import math
import multiprocessing
import os
from dataclasses import asdict

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from catheter_common.arming import Press
from catheter_common.catheter_state import measured_state_problem, measures_nothing_yet
from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_kinematics.model import pose_from_quaternion
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.action import Cannulate
from catheter_msgs.msg import BendVelocity, CatheterState, ContactState, ReachVerdict, Supervision
from catheter_msgs.srv import PlanCannulation
from catheter_navigation.cannulation import CannulationSettings, Cannulator, Outcome, progress
from catheter_navigation.goal_record import GoalRecord
from catheter_navigation.reach_verdicts import ReachQuery, planned_rows
from catheter_navigation.scene_choice import SceneChoiceError, access_wall_name, load_scene_for

PARAMETERS = {
    'scene': Param('cranial_phantom', 'Vessel map: a bundled scene name (cranial_phantom, aaa, aaa_fevar) or a path to a scene YAML file, '
                            'registered to catheter_base.'),
    'map': Param('', 'The old name of scene, accepted for one release with a WARN; when set, it is used.'),
    'access': Param('', "The way the catheter comes in: one of the scene's accesses ('' = its first); the "
                        "map is then in that access's catheter_base."),
    'planner': Param(True, 'true: the planner weighs its ways in with the model and backs off a rising wall '
                           'force; false: the reactive entry alone, its fixed ways in (the ablation).'),
    'rate': Param(50.0, 'Command rate, Hz.', min=1.0, max=500.0),
    'max_bend_rate': Param(0.5, 'Largest commanded bending rate per component, rad/s.', min=0.01, max=5.0),
    'max_insertion_rate': Param(0.01, 'Largest commanded insertion rate, m/s.', min=1e-4, max=0.1),
    'default_timeout': Param(120.0, 'Time a goal may take when it gives none, s.', min=1.0, max=3600.0),
    'default_max_wall_force': Param(1.0, 'Wall force above which a goal that gives none aborts, N.',
                                    min=0.01, max=100.0),
    'tip_pose_wait': Param(2.0, 'Time a goal waits for a first tip_pose and catheter_state before it ends '
                                'NO_TIP_POSE, s.', min=0.1, max=60.0),
    'tip_pose_timeout': Param(0.5, 'A tip_pose older than this is stale: the goal pauses, s.',
                              min=0.01, max=10.0),
    'max_tip_speed': Param(0.5, 'A tip_pose this much faster than the last good one (m/s) is refused as '
                                'impossible.', min=0.01, max=100.0),
    'feedback_rate': Param(10.0, 'Feedback rate of a running goal, Hz.', min=0.1, max=100.0),
    'require_supervision': Param(True, 'true: motion only through the operator teleop\'s handover '
                                       '(navigation/bend_velocity, gated by supervision); false: '
                                       'commands go to bend_velocity directly (the demo).'),
    'supervision_timeout': Param(0.5, 'A supervision message older than this counts as IDLE, s.',
                                 min=0.01, max=10.0),
}
DIAGNOSTICS_PERIOD = 1.0   # s
PLANNING_WATCH_PERIOD = 0.05   # s between looks for the planning process' answer
PLANNING_JOIN_TIMEOUT = 1.0    # s for the planning process to end once it answered
PLANNING_NICENESS = 19         # the planning process' nice value: the control processes come first


class _Goal:
    """A goal being run: its handle, what it asks and its record."""

    def __init__(self, handle, start_ns):
        self.handle, self.start_ns = handle, start_ns
        self.record = GoalRecord(start_ns * 1e-9)
        self.last_feedback_ns = None
        self.press = Press()       # unsupervised: the goal arms kinematics_node (kinematics_node's default timeout)
        self.press.start()


class NavigatorNode(Node):

    def __init__(self, **kwargs):
        super().__init__('navigator', **kwargs)
        model = declare_robot_model(self)
        p = self.params = declare_parameters(self, PARAMETERS)
        scene_parameter = 'scene'
        if p.map:
            self.get_logger().warning(f"parameter 'map' is renamed 'scene' (accepted for one release): "
                                      f"using map:={p.map}; set scene:={p.map} instead")
            scene_parameter, p.scene = 'map', p.map
        try:
            self.scene = load_scene_for(p.scene, p.access)
        except SceneChoiceError as exc:
            name, value = (scene_parameter, p.scene) if exc.field == 'scene' else ('access', p.access)
            raise ConfigurationError(f"parameter '{name}' ({value}): {exc}") from None
        if not [b for b in self.scene.branches if b.target]:
            raise ConfigurationError(f"parameter '{scene_parameter}' ({p.scene}): it has no target branch to "
                                     'cannulate')
        settings = CannulationSettings(max_bend_rate=p.max_bend_rate, max_insertion_rate=p.max_insertion_rate,
                                       planner=p.planner)
        self.cannulator = Cannulator(model, self.scene, settings, log=self.get_logger().warning)
        self.cannulator.plan_all()   # before any goal: a goal's callback must not wait for its plan
        targets = [b.name for b in self.scene.branches if b.target]
        self.reach_query = ReachQuery(model, p.scene, settings, targets)
        self.reach_process = None        # (process, the pipe's end it answers on) once planning
        self.reach_computed = Future()   # done once planned: the calls waiting go on
        self.reach_watch = None          # the timer that looks for the answer while it plans
        self.n_segments = model.n_segments
        self.state = None
        self.tip = None            # (4x4 pose, receipt ns, message) of the last good tip pose
        self.wall_force = 0.0      # N: the largest contact now, off the access vessel
        self.access_wall = access_wall_name(self.scene)   # the wall the shaft rests on: its contacts do not count
        self.contacts_seen = False
        self.supervision = None    # (state, receipt ns)
        self.goal = None
        self.results = {}          # id(goal handle) -> the Future of its result (what execute awaits)
        self.moving = False
        self.diagnostics = Diagnostics(self)
        self.tip_input = BadInputReporter(self, 'tip_pose', self.diagnostics)
        self.state_input = BadInputReporter(self, 'catheter_state', self.diagnostics)
        topic = 'navigation/bend_velocity' if p.require_supervision else 'bend_velocity'
        self.commands = self.create_publisher(BendVelocity, topic, COMMAND_QOS)
        self.create_subscription(CatheterState, 'catheter_state', self.on_state, STATE_QOS)
        self.create_subscription(PoseStamped, 'tip_pose', self.on_tip_pose, STATE_QOS)
        self.create_subscription(ContactState, 'contact_state', self.on_contacts, STATE_QOS)
        self.create_subscription(Supervision, 'supervision', self.on_supervision, STATE_QOS)
        self.server = ActionServer(self, Cannulate, 'cannulate', execute_callback=self.execute,
                                   goal_callback=lambda request: GoalResponse.ACCEPT,
                                   handle_accepted_callback=self.on_accepted, cancel_callback=self.on_cancel)
        # a group of its own: a call awaiting the plans holds only it, never the timer's (the default) group
        self.create_service(PlanCannulation, 'plan_cannulation', self.on_plan_cannulation,
                            callback_group=ReentrantCallbackGroup())
        self.create_timer(1.0 / p.rate, self.on_tick)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        if not p.require_supervision:
            self.get_logger().warning('require_supervision is false: goals move the catheter without the '
                                      'operator\'s handover (commands on bend_velocity)')
        self.get_logger().info(f'scene {self.scene.name}: cannulate {targets} (commands on {topic})')

    # -- inputs ----------------------------------------------------------

    def now_ns(self):
        return self.get_clock().now().nanoseconds

    def on_state(self, message):
        # a state the loop cannot steer on is refused and the last good one holds; kinematics_node's
        # waiting state (no measurements yet) is no bad input: the loop holds on it
        problem = None if measures_nothing_yet(message) else measured_state_problem(message, self.n_segments)
        if problem:
            return self.state_input.refuse(problem)
        self.state = message

    def on_tip_pose(self, message):
        p, o = message.pose.position, message.pose.orientation
        try:
            pose = pose_from_quaternion((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        except ValueError as exc:
            self.tip_input.refuse(str(exc))
            return
        now = self.now_ns()
        if self.tip is not None:
            dt = max((now - self.tip[1]) * 1e-9, 1.0 / self.params.rate)
            speed = float(np.linalg.norm(pose[:3, 3] - self.tip[0][:3, 3])) / dt
            if speed > self.params.max_tip_speed:
                self.tip_input.refuse(f'a jump of {speed:.2f} m/s (max_tip_speed {self.params.max_tip_speed})')
                return
        self.tip = (pose, now, message)

    def on_contacts(self, message):
        self.contacts_seen = True
        forces = [c.force for c in message.contacts if c.wall != self.access_wall and math.isfinite(c.force)]
        self.wall_force = max(forces, default=0.0)

    def on_supervision(self, message):
        self.supervision = (message.state, self.now_ns())

    def _supervision_state(self, now):
        if not self.params.require_supervision:
            return Supervision.AUTONOMY
        if self.supervision is None or (now - self.supervision[1]) * 1e-9 > self.params.supervision_timeout:
            return Supervision.IDLE
        return self.supervision[0]

    # -- goals -----------------------------------------------------------

    def on_accepted(self, handle):
        if self.goal is not None:
            self._finish(Outcome.CANCELED, 'preempted by a new goal', preempted=True)
        request = handle.request
        timeout = request.timeout if request.timeout > 0.0 else self.params.default_timeout
        max_force = request.max_wall_force if request.max_wall_force > 0.0 else self.params.default_max_wall_force
        self.goal = _Goal(handle, self.now_ns())
        self.results[id(handle)] = Future()
        self.get_logger().info(f'goal: cannulate {request.target!r}')
        handle.execute()
        outcome = self.cannulator.begin(self.now_ns() * 1e-9, request.target, request.depth, timeout, max_force)
        if outcome is not None:
            self._finish(outcome, self.cannulator.message)

    async def execute(self, handle):
        """The goal's result, once the timer (or a preemption) ended it."""
        result = await self.results[id(handle)]
        del self.results[id(handle)]
        return result

    def on_cancel(self, handle):
        return CancelResponse.ACCEPT if self.goal is not None and self.goal.handle is handle else CancelResponse.REJECT

    def _finish(self, outcome, message, preempted=False):
        """End the running goal: hold the catheter, fill the result, set the goal's state."""
        goal, self.goal = self.goal, None
        now = self.now_ns()
        self.cannulator.end(now * 1e-9, outcome, message)
        self._publish_zero()
        result = Cannulate.Result(error_code=int(outcome), error_msg=message,
                                  time=goal.record.elapsed(now * 1e-9), path_length=goal.record.path_length,
                                  max_wall_force=goal.record.max_force, mean_wall_force=goal.record.mean_force,
                                  attempts=min(self.cannulator.attempt + 1, max(1, len(self.cannulator.attempts))))
        if self.tip is not None and self.cannulator.branch is not None:
            where = progress(self.cannulator.branch, self.tip[0])
            result.depth_past_ostium, result.heading_error = where.depth_past_ostium, where.heading_error
        handle = goal.handle
        if outcome is Outcome.NONE:
            handle.succeed()
        elif outcome is Outcome.CANCELED and handle.is_cancel_requested and not preempted:
            handle.canceled()
        else:
            handle.abort()
        if outcome is Outcome.NONE:
            self.get_logger().info(f'goal {handle.request.target!r}: in')
        else:
            self.get_logger().warning(f'goal {handle.request.target!r}: {outcome.name} ({message})')
        self.results[id(handle)].set_result(result)

    # -- the planning query ----------------------------------------------

    async def on_plan_cannulation(self, request, response):
        """The verdicts asked for; the first call waits for the plans (a coroutine: the executor goes on)."""
        requested = list(request.targets)
        answer = self.reach_query.check(requested)   # an unknown target is answered at once
        if answer is None:
            if not self.reach_query.done:
                self._start_planning()
                await self.reach_computed
            answer = self.reach_query.answer(requested)
        response.success, response.message = answer.success, answer.message
        response.verdicts = [ReachVerdict(**asdict(row)) for row in answer.rows]
        return response

    def _start_planning(self):
        if self.reach_process is not None:
            return
        self.get_logger().info('plan_cannulation: planning every target from every access of the map')
        # spawned, not forked: a fork would copy the middleware's threads' state mid-flight
        context = multiprocessing.get_context('spawn')
        answers, sender = context.Pipe(duplex=False)
        query = self.reach_query
        process = context.Process(target=_plan_in_child, args=(sender, query.model, query.scene_file, query.settings),
                                  name='navigator_planning', daemon=True)
        process.start()
        sender.close()
        self.reach_process = (process, answers)
        self.reach_watch = self.create_timer(PLANNING_WATCH_PERIOD, self._watch_planning)

    def _watch_planning(self):
        process, answers = self.reach_process
        try:
            planned = answers.recv() if answers.poll() else None
        except (EOFError, OSError):   # it died before it answered
            planned = (None, f'the planning process ended (exit code {process.exitcode}) without an answer', math.nan)
        if planned is None:
            return
        self.reach_watch.cancel()
        answers.close()
        process.join(PLANNING_JOIN_TIMEOUT)
        query = self.reach_query
        query.take(planned)
        if query.error is not None:
            self.get_logger().error(f'plan_cannulation: {query.error}')
        else:
            reachable = sum(row.reachable for row in query.rows)
            self.get_logger().info(f'plan_cannulation: {len(query.rows)} verdicts ({reachable} in reach) '
                                   f'planned in {query.seconds:.1f} s')
        self.reach_computed.set_result(True)

    # -- the loop --------------------------------------------------------

    def on_tick(self):
        goal = self.goal
        if goal is None:
            return
        now = self.now_ns()
        elapsed = (now - goal.start_ns) * 1e-9
        handle = goal.handle
        if handle.is_cancel_requested:
            return self._finish(Outcome.CANCELED, 'canceled')
        if self.state is None or self.tip is None:
            if elapsed > self.params.tip_pose_wait:
                missing = 'tip_pose' if self.tip is None else 'catheter_state'
                return self._finish(Outcome.NO_TIP_POSE, f'no {missing} in {self.params.tip_pose_wait:.1f} s')
            return self._hold()
        wall_force = self.wall_force if self.contacts_seen else None
        if wall_force is not None:
            goal.record.add_force(wall_force)
        supervision = self._supervision_state(now)
        if supervision == Supervision.OPERATOR:
            return self._finish(Outcome.OPERATOR_TOOK_OVER, 'the operator moved the catheter')
        pose, stamp, message = self.tip
        goal.record.add_tip(pose[:3, 3])
        stale = (now - stamp) * 1e-9 > self.params.tip_pose_timeout
        if stale or supervision != Supervision.AUTONOMY or self.state.mode in (CatheterState.MODE_WAITING,
                                                                                CatheterState.MODE_ESTOP):
            if self.cannulator.over_a_limit(now * 1e-9, wall_force):   # a paused goal times out too
                return self._finish(self.cannulator.outcome, self.cannulator.message)
            self._hold()
        elif not self.params.require_supervision and self._arming(goal, now):
            self._publish_zero()
        else:
            q = np.array([[s.u, s.v] for s in self.state.measured]).ravel()
            bend, insertion_rate = self.cannulator.step(now * 1e-9, q, self.state.insertion_measured, pose,
                                                        wall_force)
            if self.cannulator.outcome is not None:
                return self._finish(self.cannulator.outcome, self.cannulator.message)
            self._publish(bend, insertion_rate)
        if goal.last_feedback_ns is None or (now - goal.last_feedback_ns) * 1e-9 >= 1.0 / self.params.feedback_rate:
            goal.last_feedback_ns = now
            self._feedback(goal, message, pose, elapsed)

    def _arming(self, goal, now):
        """Unsupervised, the navigator arms kinematics_node itself, as a deadman press does: zeros at a
        goal's start until catheter_state shows one in force, and again when kinematics_node holds while
        motion is commanded (a command timeout on a starved machine disarmed it). True while a zero is
        due instead of motion."""
        due = goal.press.zero_due(self.state, now * 1e-9, self.moving)
        if goal.press.note:
            self.get_logger().info(goal.press.note)
        return due

    def _feedback(self, goal, tip_message, pose, elapsed):
        feedback = Cannulate.Feedback(phase=self.cannulator.phase.value, attempt=self.cannulator.attempt + 1,
                                      tip=tip_message, wall_force=self.wall_force,
                                      max_wall_force=goal.record.max_force, elapsed=elapsed)
        where = progress(self.cannulator.branch, pose)
        feedback.distance_to_ostium = where.distance_to_ostium
        feedback.depth_past_ostium = where.depth_past_ostium
        feedback.heading_error = where.heading_error
        goal.handle.publish_feedback(feedback)

    def _hold(self):
        """Paused: zero rates (once moving, and again while held: the command stream stays alive)."""
        self._publish_zero()

    def _publish(self, bend, insertion_rate):
        message = BendVelocity(u_rate=[float(x) for x in bend[0::2]], v_rate=[float(x) for x in bend[1::2]],
                               insertion_rate=float(insertion_rate))
        message.header.stamp = self.get_clock().now().to_msg()
        self.commands.publish(message)
        self.moving = bool(np.any(bend) or insertion_rate)

    def _publish_zero(self):
        self._publish(np.zeros(2 * self.n_segments), 0.0)

    def publish_diagnostics(self):
        goal = self.goal
        if goal is None:
            status = self.diagnostics.status('goal', DiagnosticStatus.OK, 'idle: no goal')
        else:
            target = goal.handle.request.target
            supervision = self._supervision_state(self.now_ns())
            paused = supervision != Supervision.AUTONOMY
            status = self.diagnostics.status(
                'goal', DiagnosticStatus.OK,
                f'{target}: {self.cannulator.phase.value}' + (' (paused: no handover)' if paused else ''),
                [('target', target), ('phase', self.cannulator.phase.value),
                 ('attempt', self.cannulator.attempt + 1)])
        self.diagnostics.publish([status, self.tip_input.diagnostic_status(), self.state_input.diagnostic_status()])

    def on_exit(self):
        """A navigator that stops lets go: one zero (run() waits for its acknowledgement)."""
        if self.goal is not None:
            self._finish(Outcome.CANCELED, 'navigator_node stopped')
        elif self.moving:
            self._publish_zero()


def _plan_in_child(answers, model, scene_file, settings):
    """The planning process: the verdicts of planned_rows, sent back on the pipe ``answers``."""
    os.nice(PLANNING_NICENESS)
    answers.send(planned_rows(model, scene_file, settings))
    answers.close()


def main(args=None):
    return run(NavigatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
