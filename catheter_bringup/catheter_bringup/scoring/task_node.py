"""task_node: the task scene, its evaluation, and the RViz view of the catheter.

Subscribes ``catheter_state`` (the measured configuration and insertion, as
kinematics_node derives them from joint_states) and, from sim_node's physics
backend, ``backbone`` (nav_msgs/Path: the physical centreline, base to tip)
and ``contact_state`` (catheter_msgs/ContactState). At ``rate`` it:

- evaluates the scene: rings passed in order, branches entered (tip in the
  lumen past the ostium, heading within the scene's tolerance). Once a
  backbone has arrived the shape is physical: the tip is the backbone's last
  pose (heading: its z axis), and a target counts only while the catheter is
  in the lumen, not through a wall (the lumen rule of
  ``catheter_bringup.scoring.tasks``); the largest wall force and deepest
  penetration on the way to each target are kept. Without a backbone (the
  kinematic simulator, hardware) the model's tip from catheter_state decides;
- publishes ``task_progress`` (catheter_msgs/TaskProgress, latched: the last
  one is the session summary) and ``visualization``
  (visualization_msgs/MarkerArray: scene, backbone by segment, or the
  physical backbone, tip frame).

A catheter_state of kinematics_node's ``waiting`` mode (no joint_states yet,
no measured segments) is skipped: it measures nothing, and is no bad input.
It works the same on the simulator and on hardware (a virtual scene around a
real catheter). The robot description parameters are kinematics_node's, so
one parameter file configures both.
"""

import math

import numpy as np
from nav_msgs.msg import Path
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from catheter_common.catheter_state import measured_state_problem, measures_nothing_yet
from catheter_common.diagnostics import BadInputReporter, Diagnostics
from catheter_common.entry import run
from catheter_common.names import FRAME_BASE
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import STATE_QOS
from catheter_kinematics.model import pose_from_quaternion
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.msg import CatheterState, ContactState, TaskProgress
from catheter_navigation.scene_choice import SceneChoiceError, load_scene_for
from catheter_bringup.access_plan import only_targets, target_names
from catheter_bringup.scoring.markers import catheter_markers, scene_markers
from catheter_bringup.scoring.tasks import TaskTracker

PARAMETERS = {
    'scene': Param('cranial_phantom', 'Task scene: a bundled name (cranial_phantom, aaa, aaa_fevar, rings) or a path to a scene YAML file.'),
    'access': Param('', "The way the catheter comes in: one of the scene's accesses ('' = its first); the "
                        "scene is then scored in that access's catheter_base."),
    'targets': Param('', "The scene's target branches to score, comma-separated ('' = every target; the "
                         'rings are always scored): the demo runs one session per access with its own.'),
    'rate': Param(20.0, 'Evaluation and marker rate, Hz.', min=1.0, max=200.0),
    'points_per_segment': Param(12, 'Backbone points drawn per segment.', min=1, max=200),
    'diagnostics_period': Param(1.0, 'Period of the diagnostics summary, s.', min=0.1, max=60.0),
}


def physical_backbone(message):
    """(points (N, 3) m, tip pose 4x4) of a ``backbone`` Path in catheter_base.

    Raises ValueError saying why the message cannot be a centreline: it is
    in another frame, has fewer than two poses, a coordinate that is not
    finite, or a tip orientation that is no unit quaternion.
    """
    frames = {message.header.frame_id} | {p.header.frame_id for p in message.poses} - {''}
    if frames != {FRAME_BASE}:
        raise ValueError(f'frame {message.header.frame_id!r} (poses in {sorted(frames)}), not {FRAME_BASE}')
    if len(message.poses) < 2:
        raise ValueError(f'{len(message.poses)} poses: a centreline needs two at least')
    values = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
                        p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w)
                       for p in message.poses])
    if not np.all(np.isfinite(values)):
        bad = int(np.argmax(~np.all(np.isfinite(values), axis=1)))
        raise ValueError(f'pose {bad} of {len(values)} is not finite')
    try:
        tip = pose_from_quaternion(values[-1, :3], values[-1, 3:])
    except ValueError as exc:
        raise ValueError(f'tip: {exc}') from None
    return values[:, :3], tip


def contact_refusal(message):
    """Why a ``contact_state`` cannot be used (None: it can)."""
    if message.header.frame_id != FRAME_BASE:
        return f'frame {message.header.frame_id!r}, not {FRAME_BASE}'
    values = [message.max_force, message.max_penetration]
    if not all(math.isfinite(x) and x >= 0.0 for x in values):
        return f'max_force, max_penetration {values} not finite and >= 0'
    return None


class TaskNode(Node):

    def __init__(self, **kwargs):
        super().__init__('task_node', **kwargs)
        self.model = declare_robot_model(self)
        self.params = declare_parameters(self, PARAMETERS)
        try:
            scene = load_scene_for(self.params.scene, self.params.access)
        except SceneChoiceError as exc:
            raise ConfigurationError(f"parameter '{exc.field}': {exc}") from None
        try:
            self.scene = only_targets(scene, target_names(self.params.targets))
        except ValueError as exc:
            raise ConfigurationError(f'parameter {exc}') from None
        self.tracker = TaskTracker(self.scene)
        self.state = None
        self.backbone = None       # (points m, tip pose) of the last good backbone; None: not physical
        self.contact = None        # the last good contact_state
        self.start_time = None
        self.last_progress = None
        self.progress = self.create_publisher(TaskProgress, 'task_progress', STATE_QOS)
        self.markers = self.create_publisher(MarkerArray, 'visualization', STATE_QOS)
        self.diagnostics = Diagnostics(self)
        self.state_input = BadInputReporter(self, 'catheter_state', self.diagnostics)
        self.backbone_input = BadInputReporter(self, 'backbone', self.diagnostics)
        self.contact_input = BadInputReporter(self, 'contact_state', self.diagnostics)
        inputs = (self.state_input, self.backbone_input, self.contact_input)
        self.create_timer(self.params.diagnostics_period,
                          lambda: self.diagnostics.publish([i.diagnostic_status() for i in inputs]))
        self.create_subscription(CatheterState, 'catheter_state', self.on_state, STATE_QOS)
        self.create_subscription(Path, 'backbone', self.on_backbone, STATE_QOS)
        self.create_subscription(ContactState, 'contact_state', self.on_contact, STATE_QOS)
        self.create_timer(1.0 / self.params.rate, self.on_tick)
        self.create_timer(1.0, self.publish_progress)
        self.get_logger().info(f'scene {self.scene.name}: targets {self.scene.targets}')

    def on_state(self, message):
        if measures_nothing_yet(message):
            return   # kinematics_node before the handle's first joint_states: nothing to score, nothing wrong
        problem = measured_state_problem(message, self.model.n_segments)
        if problem:
            return self.state_input.refuse(problem)
        bend = max(math.hypot(s.u, s.v) for s in message.measured)
        if bend > math.pi:   # no constant-curvature segment bends further; the model overflows
            return self.state_input.refuse(f'measured bend angle {bend:.4g} rad is beyond pi')
        self.state = message

    def on_backbone(self, message):
        try:
            backbone = physical_backbone(message)
        except ValueError as exc:
            return self.backbone_input.refuse(str(exc))
        if self.backbone is None:
            self.get_logger().info('backbone arrived: scoring the physical shape (lumen rule, wall contacts)')
        self.backbone = backbone

    def on_contact(self, message):
        reason = contact_refusal(message)
        if reason:
            return self.contact_input.refuse(reason)
        self.contact = message
        self.tracker.record_contact(message.max_force, message.max_penetration)

    def on_tick(self):
        if self.state is None and self.backbone is None:
            return
        now = self.get_clock().now()
        if self.start_time is None:
            self.start_time = now
        elapsed = (now - self.start_time).nanoseconds * 1e-9
        stamp = now.to_msg()
        if self.backbone is not None:
            new, catheter = self.evaluate_physical(elapsed, stamp)
        else:
            q = np.array([[s.u, s.v] for s in self.state.measured]).ravel()
            if not np.all(np.isfinite(q)) or not math.isfinite(self.state.insertion_measured):
                return
            insertion = self.state.insertion_measured
            tip = self.model.forward_kinematics(q, insertion)[-1]
            points = self.model.backbone_points(q, self.params.points_per_segment, insertion)
            new = self.tracker.update(elapsed, tip[:3, 3], tip[:3, 2], model_backbone=points)
            catheter = catheter_markers(points, self.params.points_per_segment, tip, stamp)
        for name in new:
            self.get_logger().info(f'reached {name} after {elapsed:.1f} s')
        self.markers.publish(MarkerArray(markers=scene_markers(self.scene, stamp, self.tracker.reached)
                                         + catheter))
        progress = (tuple(self.tracker.reached), tuple(self.tracker.inside), self.backbone is not None)
        if progress != self.last_progress:
            self.last_progress = progress
            self.publish_progress()
            if new and self.tracker.done:
                self.log_summary()

    def evaluate_physical(self, elapsed, stamp):
        """Score the physical backbone; the targets it reached and its markers.

        The backbone is drawn as one line (its poses are the physical links',
        not the model's segments); the model's second segment's line, which
        a catheter_state may have drawn before the first backbone, is deleted.
        """
        points, tip = self.backbone
        penetration = None if self.contact is None else self.contact.max_penetration
        new = self.tracker.update(elapsed, tip[:3, 3], tip[:3, 2], points, penetration)
        markers = catheter_markers(points, len(points) - 1, tip, stamp)
        for identity in range(1, self.model.n_segments):
            stale = Marker(ns='backbone', id=identity, action=Marker.DELETE)
            stale.header.frame_id = FRAME_BASE
            stale.header.stamp = stamp
            markers.append(stale)
        return new, markers

    def publish_progress(self):
        message = TaskProgress(scene=self.scene.name, done=self.tracker.done, inside=list(self.tracker.inside),
                               physical=self.backbone is not None)
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = FRAME_BASE
        for name, reached, after in self.tracker.summary_rows():
            force, penetration = self.tracker.wall_maxima(name)
            message.targets.append(name)
            message.reached.append(reached)
            message.reached_after.append(after if reached else math.nan)
            message.max_wall_force.append(force)
            message.max_penetration.append(penetration)
        self.progress.publish(message)

    def log_summary(self):
        rows = ', '.join(f'{name} at {after:.1f} s' for name, _, after in self.tracker.summary_rows())
        self.get_logger().info(f'every target of {self.scene.name} reached: {rows}')


def main(args=None):
    return run(TaskNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
