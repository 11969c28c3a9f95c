"""task_node: the task scene, its evaluation, and the RViz view of the catheter.

Subscribes ``catheter_state`` (the measured configuration and insertion, as
kinematics_node derives them from joint_states) and, at ``rate``:

- evaluates the scene: rings passed in order, branches entered (tip in the
  lumen past the ostium, heading within the scene's tolerance);
- publishes ``task_progress`` (catheter_msgs/TaskProgress, latched: the last
  one is the session summary) and ``visualization``
  (visualization_msgs/MarkerArray: scene, backbone by segment, tip frame).

It works the same on the simulator and on hardware (a virtual scene around a
real catheter). The robot description parameters are kinematics_node's, so
one parameter file configures both.
"""

import math

import numpy as np
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.names import FRAME_BASE
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import STATE_QOS
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.msg import CatheterState, TaskProgress
from catheter_sim.scenes.markers import catheter_markers, scene_markers
from catheter_sim.scenes.scene import load_scene
from catheter_sim.scenes.tasks import TaskTracker, entered_branches

PARAMETERS = {
    'scene': Param('aorta', 'Task scene: a bundled name (aorta, rings) or a path to a scene YAML file.'),
    'rate': Param(20.0, 'Evaluation and marker rate, Hz.', min=1.0, max=200.0),
    'points_per_segment': Param(12, 'Backbone points drawn per segment.', min=1, max=200),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
}


class TaskNode(Node):

    def __init__(self, **kwargs):
        super().__init__('task_node', **kwargs)
        self.model = declare_robot_model(self)
        self.params = declare_parameters(self, PARAMETERS)
        try:
            self.scene = load_scene(self.params.scene)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'scene': {exc}") from None
        self.tracker = TaskTracker(self.scene)
        self.state = None
        self.start_time = None
        self.inside = []
        self.last_progress = None
        self.progress = self.create_publisher(TaskProgress, 'task_progress', STATE_QOS)
        self.markers = self.create_publisher(MarkerArray, 'visualization', STATE_QOS)
        self.diagnostics = Diagnostics(self)
        self.state_input = BadInputReporter(self, 'catheter_state', self.diagnostics)
        self.create_timer(self.params.diagnostics_period,
                          lambda: self.diagnostics.publish([self.state_input.diagnostic_status()]))
        self.create_subscription(CatheterState, 'catheter_state', self.on_state, STATE_QOS)
        self.create_timer(1.0 / self.params.rate, self.on_tick)
        self.create_timer(1.0, self.publish_progress)
        self.get_logger().info(f'scene {self.scene.name}: targets {self.scene.targets}')

    def on_state(self, message):
        if len(message.measured) != self.model.n_segments:
            return self.state_input.refuse(f'{len(message.measured)} measured segments for '
                                           f'{self.model.n_segments}')
        values = [x for s in message.measured for x in (s.u, s.v)] + [message.insertion_measured]
        if not all(math.isfinite(x) for x in values):
            return self.state_input.refuse(f'measured u, v, insertion {values} not finite')
        bend = max(math.hypot(s.u, s.v) for s in message.measured)
        if bend > math.pi:   # no constant-curvature segment bends further; the model overflows
            return self.state_input.refuse(f'measured bend angle {bend:.4g} rad is beyond pi')
        self.state = message

    def on_tick(self):
        if self.state is None:
            return
        now = self.get_clock().now()
        if self.start_time is None:
            self.start_time = now
        q = np.array([[s.u, s.v] for s in self.state.measured]).ravel()
        if not np.all(np.isfinite(q)) or not math.isfinite(self.state.insertion_measured):
            return
        insertion = self.state.insertion_measured
        tip = self.model.forward_kinematics(q, insertion)[-1]
        elapsed = (now - self.start_time).nanoseconds * 1e-9
        new = self.tracker.update(elapsed, tip[:3, 3], tip[:3, 2])
        self.inside = entered_branches(self.scene, tip[:3, 3], tip[:3, 2])
        for name in new:
            self.get_logger().info(f'reached {name} after {elapsed:.1f} s')
        stamp = now.to_msg()
        points = self.model.backbone_points(q, self.params.points_per_segment, insertion)
        self.markers.publish(MarkerArray(markers=scene_markers(self.scene, stamp, self.tracker.reached)
                                         + catheter_markers(points, self.params.points_per_segment, tip, stamp)))
        progress = (tuple(self.tracker.reached), tuple(self.inside))
        if progress != self.last_progress:
            self.last_progress = progress
            self.publish_progress()
            if new and self.tracker.done:
                self.log_summary()

    def publish_progress(self):
        message = TaskProgress(scene=self.scene.name, done=self.tracker.done, inside=list(self.inside))
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = FRAME_BASE
        for name, reached, after in self.tracker.summary_rows():
            message.targets.append(name)
            message.reached.append(reached)
            message.reached_after.append(after if reached else math.nan)
        self.progress.publish(message)

    def log_summary(self):
        rows = ', '.join(f'{name} at {after:.1f} s' for name, _, after in self.tracker.summary_rows())
        self.get_logger().info(f'every target of {self.scene.name} reached: {rows}')


def main(args=None):
    return run(TaskNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
