"""scripted_operator: the demo's scripted clinician, steering into every target of a scene.

Plans one pose per target at start (see ``catheter_bringup.scripted.scripted_operator``), then at
``rate`` turns the measured configuration (``catheter_state``) and the
evaluator's ``task_progress`` into ``bend_velocity`` commands (bend mode,
with the stage's insertion rate), as a surgeon with one stick per segment
would. When every target is reached or given up it sends one zero command
and idles. Its ``scripted_operator: session`` diagnostic (once a second,
and at once when it ends) says how the session stands: OK while it steers,
OK ``done: every target reached``, or WARN ``done; given up: ...`` naming
each target given up and why (the demo ends on it); its values hold each
cannulate goal's result (``result <target>``: error code, time, path
length, largest wall force, attempts), which the demo's table shows.

With the physics backend (sim_node publishing ``tip_pose``), the walls decide
where the tip goes: the operator then closes its loop on the measured tip
pose: it threads rings on the tip itself, and asks navigator_node for each
branch, one ``cannulate`` goal at a time through
:class:`~catheter_navigation.cannulate_client.CannulateClient` (``goal_timeout``;
it commands nothing while a goal runs, and waits for the action server),
then waits (at most ``count_wait`` s) for task_node to count the branch. It
decides once, at start:
after the first ``catheter_state`` it waits up to ``tip_pose_wait`` s for a
tip pose; without one it steers the kinematic plan. A tip pose that is not
finite (or not a unit quaternion) is refused with a rate-limited warning and
the last good one holds.
Like a gamepad's deadman press, it starts with zero commands (they arm
kinematics_node) until catheter_state shows one in force, and if
kinematics_node holds while it commands motion (a command timeout on a
starved machine disarmed it) it sends them again (catheter_common.arming).
"""

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from catheter_common.arming import Press
from catheter_common.diagnostics import Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_kinematics.model import pose_from_quaternion
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.msg import BendVelocity, CatheterState, TaskProgress
from catheter_navigation.cannulate_client import CannulateClient
from catheter_navigation.cannulation import Outcome
from catheter_navigation.scene_choice import SceneChoiceError, load_scene_for
from catheter_bringup.access_plan import only_targets, target_names
from catheter_bringup.scripted.scripted_operator import (OperatorSettings, Phase, ScriptedOperator,
                                                     plan_session)

PARAMETERS = {
    'scene': Param('cranial_phantom', 'Task scene: a bundled name (cranial_phantom, aaa, aaa_fevar, rings) or a path to a scene YAML file.'),
    'access': Param('', "The way the catheter comes in: one of the scene's accesses ('' = its first); the "
                        "session is planned in that access's catheter_base."),
    'targets': Param('', "The scene's target branches to steer into, comma-separated ('' = every target; "
                         'the rings are always threaded): the demo runs one session per access with its own.'),
    'rate': Param(50.0, 'Command rate, Hz (as a gamepad teleop while the deadman is held).',
                  min=1.0, max=500.0),
    'max_bend_rate': Param(0.5, 'Largest commanded bending rate per component, rad/s.', min=0.01, max=5.0),
    'max_insertion_rate': Param(0.01, 'Largest commanded insertion rate, m/s.', min=1e-4, max=0.1),
    'dwell_time': Param(0.5, 'Time held at each target, s.', min=0.0, max=10.0),
    'tip_pose_wait': Param(2.0, 'Time after the first catheter_state to wait for a tip_pose (physics '
                                'backend: steer on the tip) before steering the kinematic plan, s.',
                           min=0.0, max=30.0),
    'goal_timeout': Param(0.0, 'Timeout of each cannulate goal, s (0: the navigator\'s default).',
                          min=0.0, max=3600.0),
    'count_wait': Param(3.0, 'Time after a cannulate goal succeeded to wait for task_node to count it, s.',
                        min=0.0, max=60.0),
}
SESSION_STATUS = 'session'  # the diagnostic status, 'scripted_operator: session'
DIAGNOSTICS_PERIOD = 1.0    # s


def result_text(result):
    """One goal's result in a table cell's words: code, time, path, largest wall force, attempts."""
    return (f'{Outcome(result.error_code).name} {result.time:.1f} s {result.path_length * 1e3:.0f} mm '
            f'{result.max_wall_force:.2f} N {result.attempts} attempt' + ('s' if result.attempts != 1 else ''))


class ScriptedOperatorNode(Node):

    def __init__(self, **kwargs):
        super().__init__('scripted_operator', **kwargs)
        model = declare_robot_model(self)
        p = self.params = declare_parameters(self, PARAMETERS)
        try:
            scene = load_scene_for(p.scene, p.access)
        except SceneChoiceError as exc:
            raise ConfigurationError(f"parameter '{exc.field}' ({getattr(p, exc.field)}): {exc}") from None
        try:
            scene = only_targets(scene, target_names(p.targets))
        except ValueError as exc:
            raise ConfigurationError(f'parameter {exc}') from None
        try:
            waypoints = plan_session(model, scene, keep_unplanned_branches=True)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'scene' ({p.scene}): {exc}") from None
        settings = OperatorSettings(max_bend_rate=p.max_bend_rate, max_insertion_rate=p.max_insertion_rate,
                                    dwell_time=p.dwell_time, count_wait=p.count_wait)
        self.operator = ScriptedOperator(waypoints, settings, back_out_between=not scene.rings,
                                         model=model, scene=scene, log=self.get_logger().warning)
        self.state = None
        self.tip_pose = None       # 4x4: the last good measured tip pose
        self.guided = None         # None: not decided yet; True: steer on the tip pose
        self.first_state = None    # ns: when the first catheter_state came
        self.reached = set()
        self.finished = False
        self.press = Press()      # arms kinematics_node (kinematics_node's default command timeout)
        self.press.start()
        self.results = {}          # target -> its cannulate goal's Cannulate.Result
        self.navigator = CannulateClient(self)
        self.waiting_for_navigator = False
        self.moving = False       # the last command published was not zero
        self.commands = self.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self.create_subscription(CatheterState, 'catheter_state', self.on_state, STATE_QOS)
        self.create_subscription(TaskProgress, 'task_progress', self.on_progress, STATE_QOS)
        self.create_subscription(PoseStamped, 'tip_pose', self.on_tip_pose, STATE_QOS)
        self.diagnostics = Diagnostics(self)
        self.create_timer(1.0 / p.rate, self.on_tick)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        self.get_logger().info(f'scene {scene.name}: planned {[w.target for w in waypoints]}')

    def on_state(self, message):
        if self.first_state is None:
            self.first_state = self.get_clock().now().nanoseconds
        self.state = message

    def on_tip_pose(self, message):
        p, o = message.pose.position, message.pose.orientation
        try:
            self.tip_pose = pose_from_quaternion((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        except ValueError as exc:
            self.get_logger().warning(f'tip_pose refused: {exc}', throttle_duration_sec=1.0)

    def on_progress(self, message):
        self.reached = {name for name, done in zip(message.targets, message.reached) if done}

    def on_tick(self):
        state = self.state
        if state is None or state.mode in (CatheterState.MODE_WAITING, CatheterState.MODE_ESTOP) \
                or self.finished:
            return
        now = self.get_clock().now()
        if self.guided is None:
            waited = (now.nanoseconds - self.first_state) * 1e-9 if self.first_state is not None else 0.0
            if self.tip_pose is not None:
                self.guided = True
                self.get_logger().info('tip_pose received: steering on the measured tip')
            elif waited >= self.params.tip_pose_wait:
                self.guided = False
                self.get_logger().info('no tip_pose: steering the kinematic plan')
            else:
                return
        if self.operator.goal is not None:   # navigator_node steers into the branch: no command of ours
            self._cannulate()
            return
        # on the tip a branch is navigator_node's from its goal to the count: it ended the goal with a
        # zero, and a command of ours would only move the catheter it holds in the branch
        navigators = self.guided and self.operator.at_a_branch
        if not navigators and self._send_zero(state, now):
            return
        q = np.array([[s.u, s.v] for s in state.measured]).ravel()
        before = self.operator.phase
        bend, insertion_rate = self.operator.step(now.nanoseconds * 1e-9, q, state.insertion_measured,
                                                  self.reached, tip_pose=self.tip_pose if self.guided else None)
        if self.operator.phase is not before:
            target = self.operator.current.target if self.operator.current else '-'
            self.get_logger().info(f'{self.operator.phase.value} ({target})')
        if self.guided and self.operator.at_a_branch:
            return   # a goal is due, or the branch its goal entered waits to be counted
        message = BendVelocity(u_rate=bend[0::2].tolist(), v_rate=bend[1::2].tolist(),
                               insertion_rate=insertion_rate)
        message.header.stamp = now.to_msg()
        self.commands.publish(message)  # the last one, when done, is all zeros
        self.moving = bool(np.any(bend) or insertion_rate)
        if self.operator.phase is Phase.DONE:
            self._finish()

    def _finish(self):
        self.finished = True
        if self.gave_up:
            self.get_logger().warning(f'done; given up: {self.gave_up}')
        else:
            self.get_logger().info('every target reached')
        self.publish_diagnostics()

    # -- branches: navigator_node's cannulate goals ----------------------

    def _cannulate(self):
        """Send the goal the operator asks for, once the action server is there."""
        if self.navigator.busy:
            return
        if not self.navigator.server_ready:
            if not self.waiting_for_navigator:
                self.get_logger().info(f'waiting for the {self.navigator.action} action server (navigator_node)')
            self.waiting_for_navigator = True
            return
        self.waiting_for_navigator = False
        target = self.operator.goal
        self.get_logger().info(f'{target}: a cannulate goal to navigator_node')
        self.navigator.send(target, timeout=self.params.goal_timeout, on_feedback=self.on_goal_feedback,
                            on_result=self.on_goal_result)

    def on_goal_feedback(self, feedback):
        self.get_logger().debug(f'{feedback.phase} (attempt {feedback.attempt}), '
                                f'{feedback.distance_to_ostium * 1e3:.0f} mm from the ostium')

    def on_goal_result(self, ended):
        self.results[ended.target] = ended.result
        if ended.succeeded:
            self.get_logger().info(f'{ended.target}: in ({result_text(ended.result)})')
        else:
            self.get_logger().warning(f'{ended.target}: {ended.outcome.name}: {ended.message}')
        self.operator.goal_ended(self.get_clock().now().nanoseconds * 1e-9, ended.outcome, ended.message)
        if self.operator.phase is Phase.DONE:   # the last target given up
            self._finish()

    @property
    def gave_up(self):
        """target -> why it was given up (only on the tip: the kinematic plan gives nothing up)."""
        return dict(self.operator.gave_up)

    def publish_diagnostics(self):
        gave_up = self.gave_up
        if not self.finished:
            level, text = DiagnosticStatus.OK, 'steering'
        elif gave_up:
            level, text = DiagnosticStatus.WARN, 'done; given up: ' + '; '.join(
                f'{target}: {why}' for target, why in gave_up.items())
        else:
            level, text = DiagnosticStatus.OK, 'done: every target reached'
        values = [('done', str(self.finished).lower()), ('given_up', ' '.join(gave_up))]
        values += [(f'result {target}', result_text(result)) for target, result in self.results.items()]
        values += [(f'given up {target}', why) for target, why in gave_up.items()]
        self.diagnostics.publish([self.diagnostics.status(SESSION_STATUS, level, text, values)])

    def on_exit(self):
        """An operator that stops lets go: one zero while moving (run() waits for its acknowledgement)."""
        if self.moving and self.state is not None:
            self._publish_zero(self.state, self.get_clock().now())

    def _send_zero(self, state, now):
        """Publish a zero instead of motion while arming kinematics_node; True if it did."""
        due = self.press.zero_due(state, now.nanoseconds * 1e-9, self.moving)
        if self.press.note:
            self.get_logger().info(self.press.note)
        if due:
            self._publish_zero(state, now)
        return due

    def _publish_zero(self, state, now):
        zero = BendVelocity(u_rate=[0.0] * len(state.measured), v_rate=[0.0] * len(state.measured))
        zero.header.stamp = now.to_msg()
        self.commands.publish(zero)
        self.moving = False


def main(args=None):
    return run(ScriptedOperatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
