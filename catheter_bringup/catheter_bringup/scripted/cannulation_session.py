"""cannulation_session: the demo's clinician on the physics, a client of navigator_node's ``cannulate``.

Once the tracked tip shows (``tip_pose``), for each target branch of ``scene``, in the scene's order, it
sends one
``cannulate`` goal and waits for its result; once a goal succeeded it waits
(at most ``count_wait`` s) for task_node to count the target before the
next goal, so the evaluator sees the tip in. Its ``cannulation_session:
session`` diagnostic (once a second, and at once when it ends) says how the
session stands: OK while it runs, OK ``done: every target reached``, or WARN
``done; given up: ...`` naming each target whose goal failed and why; its
values hold each goal's result (``result <target>``: error code, time, path
length, largest wall force, attempts), which the demo's table shows.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient
from rclpy.node import Node

from catheter_common.diagnostics import Diagnostics
from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import STATE_QOS
from catheter_msgs.action import Cannulate
from catheter_msgs.msg import TaskProgress
from catheter_navigation.cannulation import Outcome
from catheter_navigation.vessel_map import load_scene

PARAMETERS = {
    'scene': Param('aorta', 'Task scene: a bundled name or a path to a scene YAML file; its target '
                            'branches are cannulated in order.'),
    'goal_timeout': Param(0.0, 'Timeout of each goal, s (0: the navigator\'s default).', min=0.0, max=3600.0),
    'count_wait': Param(3.0, 'Time after a goal succeeded to wait for task_node to count it, s.',
                        min=0.0, max=60.0),
}
SESSION_STATUS = 'session'   # the diagnostic status, 'cannulation_session: session'
DIAGNOSTICS_PERIOD = 1.0     # s
TICK = 0.1                   # s


def result_text(result):
    """One goal's result in a table cell's words: code, time, path, largest wall force, attempts."""
    return (f'{Outcome(result.error_code).name} {result.time:.1f} s {result.path_length * 1e3:.0f} mm '
            f'{result.max_wall_force:.2f} N {result.attempts} attempt' + ('s' if result.attempts != 1 else ''))


class CannulationSession(Node):

    def __init__(self, **kwargs):
        super().__init__('cannulation_session', **kwargs)
        p = self.params = declare_parameters(self, PARAMETERS)
        try:
            scene = load_scene(p.scene)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'scene' ({p.scene}): {exc}") from None
        self.targets = [b.name for b in scene.branches if b.target]
        self.index = 0
        self.results = {}          # target -> Cannulate.Result
        self.gave_up = {}          # target -> why
        self.reached = set()
        self.waiting_since = None  # s: a goal succeeded, waiting for task_node to count it
        self.pending = False       # a goal is sent and not yet ended
        self.finished = not self.targets
        self.client = ActionClient(self, Cannulate, 'cannulate')
        self.diagnostics = Diagnostics(self)
        self.seen_tip = False      # the first goal waits for the tracked tip (the physics takes a while to start)
        self.create_subscription(TaskProgress, 'task_progress', self.on_progress, STATE_QOS)
        self.create_subscription(PoseStamped, 'tip_pose', self.on_tip_pose, STATE_QOS)
        self.create_timer(TICK, self.on_tick)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        self.get_logger().info(f'scene {scene.name}: cannulating {self.targets}')

    def on_tip_pose(self, message):
        self.seen_tip = True

    def on_progress(self, message):
        self.reached = {name for name, done in zip(message.targets, message.reached) if done}

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def on_tick(self):
        if self.finished or self.pending:
            return
        if self.waiting_since is not None:
            target = self.targets[self.index]
            if target not in self.reached and self.now() - self.waiting_since < self.params.count_wait:
                return
            if target not in self.reached:
                self.gave_up[target] = 'the navigator entered it, but task_node did not count it'
            self.waiting_since = None
            self._next()
            return
        if not self.seen_tip or not self.client.server_is_ready():
            return
        target = self.targets[self.index]
        self.get_logger().info(f'cannulate {target}')
        self.pending = True
        sent = self.client.send_goal_async(Cannulate.Goal(target=target, timeout=self.params.goal_timeout),
                                           feedback_callback=self.on_feedback)
        sent.add_done_callback(self.on_goal_response)

    def on_feedback(self, message):
        feedback = message.feedback
        self.get_logger().debug(f'{feedback.phase} (attempt {feedback.attempt}), '
                                f'{feedback.distance_to_ostium * 1e3:.0f} mm from the ostium')

    def on_goal_response(self, future):
        handle = future.result()
        if not handle.accepted:
            self._ended(Cannulate.Result(error_code=Outcome.CANCELED, error_msg='goal rejected'))
            return
        handle.get_result_async().add_done_callback(lambda done: self._ended(done.result().result))

    def _ended(self, result):
        target = self.targets[self.index]
        self.pending = False
        self.results[target] = result
        if result.error_code == Outcome.NONE:
            self.get_logger().info(f'{target}: in ({result_text(result)})')
            self.waiting_since = self.now()
            return
        self.gave_up[target] = f'{Outcome(result.error_code).name}: {result.error_msg}'
        self.get_logger().warning(f'{target}: {self.gave_up[target]}')
        self._next()

    def _next(self):
        self.index += 1
        if self.index >= len(self.targets):
            self.finished = True
            if self.gave_up:
                self.get_logger().warning(f'done; given up: {self.gave_up}')
            else:
                self.get_logger().info('every target reached')
            self.publish_diagnostics()

    def publish_diagnostics(self):
        if not self.finished:
            level, text = DiagnosticStatus.OK, 'cannulating'
        elif self.gave_up:
            level, text = DiagnosticStatus.WARN, 'done; given up: ' + '; '.join(
                f'{target}: {why}' for target, why in self.gave_up.items())
        else:
            level, text = DiagnosticStatus.OK, 'done: every target reached'
        values = [('done', str(self.finished).lower()), ('given_up', ' '.join(self.gave_up))]
        values += [(f'result {target}', result_text(result)) for target, result in self.results.items()]
        self.diagnostics.publish([self.diagnostics.status(SESSION_STATUS, level, text, values)])


def main(args=None):
    return run(CannulationSession, args)


if __name__ == '__main__':
    raise SystemExit(main())
